//! Toon shade tables: the article's 32-texel 1-D lookup of brightness by `max(0, n·l)`.
//!
//! A table holds 32 finite values, uploaded as a one-dimensional `R32_SFLOAT` texture sampled
//! with nearest filtering, exactly as the demo's `glTexImage1D` table. The `.shd` format is the
//! demo's: one number per line (CRLF allowed), at most 32 lines read, each value copied to one
//! texel; texels a short file leaves out keep the demo's built-in defaults.

use std::path::Path;

use crate::{Error, Result};

/// Texels in a shade table.
pub const SHADE_TEXELS: usize = 32;

/// A 32-texel brightness table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadeTable {
    /// Shade values in 0..1, texel 0 for n·l = 0.
    pub texels: [f32; SHADE_TEXELS],
}

/// Names of the built-in tables, in the order `--help` lists them.
pub const BUILTIN_NAMES: [&str; 6] = [
    "twoshad", "default", "oneshad", "flat", "gradient", "builtin",
];

impl ShadeTable {
    /// The demo's compiled-in table, used when its `.shd` file is missing:
    /// texels 0-7 = 0.4, 8-27 = 0.9, 28-31 = 1.0.
    #[must_use]
    pub fn demo_builtin() -> Self {
        Self::from_runs(&[(8, 0.4), (20, 0.9), (4, 1.0)])
    }

    /// `twoshad.shd`, the table the demo loads: 3 x 0.5, 4 x 0.9, 25 x 1.0.
    #[must_use]
    pub fn twoshad() -> Self {
        Self::from_runs(&[(3, 0.5), (4, 0.9), (25, 1.0)])
    }

    /// `default.shd` (not identical to the built-in table): 8 x 0.4, 21 x 0.9, 3 x 1.0.
    #[must_use]
    pub fn default_file() -> Self {
        Self::from_runs(&[(8, 0.4), (21, 0.9), (3, 1.0)])
    }

    /// `oneshad.shd`: 14 x 0.4, 18 x 1.0.
    #[must_use]
    pub fn oneshad() -> Self {
        Self::from_runs(&[(14, 0.4), (18, 1.0)])
    }

    /// `flat.shd`: 32 x 1.0.
    #[must_use]
    pub fn flat() -> Self {
        Self::from_runs(&[(32, 1.0)])
    }

    /// `gradient.shd`: 3 x 0.0, 0.05..=0.45 by 0.05, 8 x 0.5, 0.55..=0.95 by 0.05, 3 x 1.0.
    #[must_use]
    pub fn gradient() -> Self {
        let mut texels = [0.0f32; SHADE_TEXELS];
        let mut values = Vec::with_capacity(SHADE_TEXELS);
        values.extend([0.0; 3]);
        // i / 20 is the correctly rounded f32 of the decimal the .shd file holds.
        values.extend((1..=9).map(|i| i as f32 / 20.0));
        values.extend([0.5; 8]);
        values.extend((11..=19).map(|i| i as f32 / 20.0));
        values.extend([1.0; 3]);
        texels.copy_from_slice(&values);
        Self { texels }
    }

    /// A built-in table by name (see [`BUILTIN_NAMES`]).
    #[must_use]
    pub fn builtin(name: &str) -> Option<Self> {
        Some(match name {
            "twoshad" => Self::twoshad(),
            "default" => Self::default_file(),
            "oneshad" => Self::oneshad(),
            "flat" => Self::flat(),
            "gradient" => Self::gradient(),
            "builtin" => Self::demo_builtin(),
            _ => return None,
        })
    }

    /// A built-in name, or else a path to a `.shd` file.
    pub fn from_name_or_file(spec: &str) -> Result<Self> {
        if let Some(table) = Self::builtin(spec) {
            return Ok(table);
        }
        let path = Path::new(spec);
        if !path.exists() && !spec.contains(['/', '.']) {
            return Err(Error::Invalid(format!(
                "unknown shade table `{spec}`: use one of {} or a .shd file",
                BUILTIN_NAMES.join(", ")
            )));
        }
        Self::load(path).map_err(|e| match e {
            // A missing file may be a mistyped built-in name: list them.
            Error::Io { .. } if !path.exists() => Error::Invalid(format!(
                "{e} (the built-in shade tables are {})",
                BUILTIN_NAMES.join(", ")
            )),
            other => other,
        })
    }

    /// Loads a `.shd` file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::mesh::read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parses `.shd` text; `path` names it in errors. Blank lines are skipped, values must be
    /// finite and within 0..=1 (the texture modulates a colour).
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut table = Self::demo_builtin();
        let mut count = 0;
        for (index, line) in text.lines().enumerate() {
            let word = line.trim();
            if word.is_empty() {
                continue;
            }
            if count == SHADE_TEXELS {
                log::warn!(
                    "{}:{}: only the first {SHADE_TEXELS} values of a shade table are used",
                    path.display(),
                    index + 1
                );
                break;
            }
            let value: f32 = word
                .parse()
                .map_err(|_| Error::parse(path, index + 1, format!("`{word}` is not a number")))?;
            if !value.is_finite() || !(0.0..=1.0).contains(&value) {
                return Err(Error::parse(
                    path,
                    index + 1,
                    format!("shade value {word} is outside 0..=1"),
                ));
            }
            table.texels[count] = value;
            count += 1;
        }
        if count == 0 {
            return Err(Error::parse(path, 0, "the shade table holds no values"));
        }
        Ok(table)
    }

    /// The file text of this table in the demo's format (CRLF line endings).
    #[must_use]
    pub fn to_shd(&self) -> String {
        self.texels.iter().map(|v| format!("{v}\r\n")).collect()
    }

    /// The texel that nearest sampling picks for `n·l`, as the fragment shader computes it
    /// (clamped at both ends; see the shader for why not GL's default repeat).
    #[must_use]
    pub fn texel_index(n_dot_l: f32) -> usize {
        let s = n_dot_l.clamp(0.0, 1.0);
        ((s * SHADE_TEXELS as f32) as usize).min(SHADE_TEXELS - 1)
    }

    fn from_runs(runs: &[(usize, f32)]) -> Self {
        let mut texels = [0.0; SHADE_TEXELS];
        let mut at = 0;
        for &(count, value) in runs {
            texels[at..at + count].fill(value);
            at += count;
        }
        debug_assert_eq!(at, SHADE_TEXELS);
        Self { texels }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_match_the_demo_files() {
        let two = ShadeTable::twoshad().texels;
        assert_eq!(&two[..3], &[0.5; 3]);
        assert_eq!(&two[3..7], &[0.9; 4]);
        assert_eq!(&two[7..], &[1.0; 25]);
        let g = ShadeTable::gradient().texels;
        assert_eq!(g[3], 0.05);
        assert!((g[11] - 0.45).abs() < 1e-6);
        assert_eq!(&g[12..20], &[0.5; 8]);
        assert!((g[28] - 0.95).abs() < 1e-6);
        assert_eq!(&g[29..], &[1.0; 3]);
        assert_ne!(ShadeTable::default_file(), ShadeTable::demo_builtin());
    }

    #[test]
    fn shipped_shd_files_equal_the_builtins() {
        for name in ["twoshad", "default", "oneshad", "flat", "gradient"] {
            let path =
                Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("assets/shade/{name}.shd"));
            assert_eq!(
                ShadeTable::load(&path).unwrap(),
                ShadeTable::builtin(name).unwrap(),
                "{name}"
            );
        }
    }

    #[test]
    fn short_file_keeps_builtin_defaults() {
        let table = ShadeTable::parse(Path::new("s.shd"), "0.1\r\n0.2\r\n").unwrap();
        assert_eq!(table.texels[0], 0.1);
        assert_eq!(table.texels[1], 0.2);
        assert_eq!(table.texels[2..], ShadeTable::demo_builtin().texels[2..]);
    }

    #[test]
    fn round_trips_through_shd_text() {
        for name in BUILTIN_NAMES {
            let table = ShadeTable::builtin(name).unwrap();
            let parsed = ShadeTable::parse(Path::new("x.shd"), &table.to_shd()).unwrap();
            assert_eq!(parsed, table, "{name}");
        }
    }

    #[test]
    fn bad_values_name_the_line() {
        let err = ShadeTable::parse(Path::new("s.shd"), "0.5\nbright\n").unwrap_err();
        assert!(err.to_string().contains("s.shd:2"), "{err}");
        let err = ShadeTable::parse(Path::new("s.shd"), "inf\n").unwrap_err();
        assert!(err.to_string().contains("s.shd:1"), "{err}");
        assert!(ShadeTable::parse(Path::new("s.shd"), "\n\n").is_err());
    }

    #[test]
    fn texel_index_is_nearest_and_clamped() {
        assert_eq!(ShadeTable::texel_index(-1.0), 0);
        assert_eq!(ShadeTable::texel_index(0.0), 0);
        assert_eq!(ShadeTable::texel_index(3.5 / 32.0), 3);
        assert_eq!(ShadeTable::texel_index(1.0), 31);
    }
}
