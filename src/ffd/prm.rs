//! PyGeM's FFD parameter files (`.prm`), read into crusher's lattice file.
//!
//! The format is an INI file (Python's `RawConfigParser`: `key: value` or `key = value`,
//! indented continuation lines, `#`/`;` comment lines, case-insensitive keys):
//!
//! ```text
//! [Box info]
//! n control points x: 3        (y, z likewise)
//! box length x: 45.0           along the box's own axes; negative puts the origin on the max side
//! box origin x: -20.0          the corner of point [0][0][0] and the centre of rotation
//! rotation angle x: 0          degrees; R = Rx(θx)·Ry(θy)·Rz(θz)
//! [Parameters weights]
//! parameter x: 0 0 0 0.0       rows `i j k μ`: moves along the box's x, in units of its length
//!              2 0 0 0.8
//! ```
//!
//! PyGeM deforms a point P inside its box (0 ≤ s ≤ 1 on every axis, s = diag(1/L)·Rᵀ(P − o)) to
//! P + R·Σ b_ijk(s)·(μ_ijk ⊙ L) with Bernstein b of degree n − 1, and leaves points outside
//! where they are. In crusher's terms that is a Bézier lattice with the box min..max = Rᵀo +
//! (0..L) in the frame rotated by R, CV (i, j, k) moved by R·(μ_ijk ⊙ L) in world space, and
//! the `fixed` outside rule. A negative length swaps min and max along its axis and reverses
//! the index there (b_i(s) = b_{n−1−i}(1 − s)); one control point along an axis becomes two
//! with the same move (b₀ + b₁ = 1, so the deformation is the same).

use std::collections::HashMap;

use glam::{DQuat, DVec3};

use super::file::{BoxSpec, CvSpec, LatticeFile};
use super::lattice::OutsidePolicy;
use crate::{Error, Result};

const AXES: [&str; 3] = ["x", "y", "z"];

/// The sections of an INI file: section name → key → (value, line of the key), all names
/// lower case.
type Sections = HashMap<String, HashMap<String, (String, usize)>>;

fn parse_ini(source: &str, text: &str) -> Result<Sections> {
    let mut sections: Sections = HashMap::new();
    let mut section: Option<String> = None;
    let mut key: Option<String> = None;
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') || trimmed.starts_with(';') {
            continue;
        }
        let fail = |reason: String| Error::Parse {
            path: source.into(),
            line,
            reason,
        };
        if raw.starts_with([' ', '\t']) {
            // A continuation of the last key's value.
            let (Some(section), Some(key)) = (&section, &key) else {
                return Err(fail(format!("`{trimmed}` continues no key")));
            };
            if let Some((value, _)) = sections.get_mut(section).and_then(|s| s.get_mut(key)) {
                value.push('\n');
                value.push_str(trimmed);
            }
            continue;
        }
        if let Some(name) = trimmed.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
            let name = name.trim().to_lowercase();
            sections.entry(name.clone()).or_default();
            section = Some(name);
            key = None;
            continue;
        }
        let Some(split) = trimmed.find([':', '=']) else {
            return Err(fail(format!(
                "`{trimmed}` is not `key: value` or a [section]"
            )));
        };
        let Some(current) = &section else {
            return Err(fail(format!("`{trimmed}` comes before any [section]")));
        };
        let name = trimmed[..split].trim().to_lowercase();
        let value = trimmed[split + 1..].trim().to_string();
        if let Some(entries) = sections.get_mut(current) {
            entries.insert(name.clone(), (value, line));
        }
        key = Some(name);
    }
    Ok(sections)
}

/// Reads PyGeM parameter text into the lattice file that deforms exactly as PyGeM does;
/// `source` names the file in errors (`file: `Box info.box length y`: ...`).
pub fn parse(source: &str, text: &str) -> Result<LatticeFile> {
    Parameters::parse(source, text)?.lattice_file(source)
}

/// PyGeM's FFD parameters as its `FFD` object holds them: the box and the displacements μ.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters {
    /// `n_control_points`: points per axis (1..=16).
    pub counts: [usize; 3],
    /// `box_length`: along the box's own axes; negative puts the origin on the max side.
    pub lengths: DVec3,
    /// `box_origin`: the corner of point `[0][0][0]` and the centre of rotation.
    pub origin: DVec3,
    /// `rot_angle`: degrees about x, y and z; R = Rx(θx)·Ry(θy)·Rz(θz).
    pub angles: DVec3,
    /// `array_mu_x/y/z[i][j][k]` at index i + nx·(j + ny·k): moves
    /// along the box's axes in units of its lengths.
    pub mu: Vec<DVec3>,
}

impl Parameters {
    /// Parses PyGeM parameter text; `source` names the file in errors.
    pub fn parse(source: &str, text: &str) -> Result<Self> {
        let sections = parse_ini(source, text)?;
        let get = |section: &str, key: &str| -> Result<&(String, usize)> {
            sections
                .get(&section.to_lowercase())
                .and_then(|s| s.get(key))
                .ok_or_else(|| {
                    Error::field(source, format!("{section}.{key}"), "missing from the file")
                })
        };
        let number = |section: &str, key: &str| -> Result<f64> {
            let (value, _) = get(section, key)?;
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    Error::field(
                        source,
                        format!("{section}.{key}"),
                        format!("`{value}` is not a finite number"),
                    )
                })
        };
        let mut counts = [0usize; 3];
        let mut lengths = DVec3::ZERO;
        let mut origin = DVec3::ZERO;
        let mut angles = DVec3::ZERO;
        for (a, axis) in AXES.iter().enumerate() {
            let key = format!("n control points {axis}");
            let (value, _) = get("Box info", &key)?;
            counts[a] = value.parse::<usize>().unwrap_or(0);
            check_count(source, &format!("Box info.{key}"), counts[a], value)?;
            lengths[a] = number("Box info", &format!("box length {axis}"))?;
            check_length(source, axis, lengths[a])?;
            origin[a] = number("Box info", &format!("box origin {axis}"))?;
            angles[a] = number("Box info", &format!("rotation angle {axis}"))?;
        }

        // μ per point and axis; missing rows are zero.
        let mut mu = vec![DVec3::ZERO; counts[0] * counts[1] * counts[2]];
        for (a, axis) in AXES.iter().enumerate() {
            let key = format!("parameter {axis}");
            let field = format!("Parameters weights.{key}");
            let (value, first_line) = get("Parameters weights", &key)?;
            for (row, line) in value.lines().enumerate() {
                let words: Vec<&str> = line.split_whitespace().collect();
                if words.is_empty() {
                    continue;
                }
                let bad = |reason: String| {
                    Error::field(
                        source,
                        field.clone(),
                        format!("row {} (line {}): {reason}", row + 1, first_line + row),
                    )
                };
                if words.len() != 4 {
                    return Err(bad(format!("`{line}` is not `i j k value`")));
                }
                let mut ijk = [0usize; 3];
                for (slot, (word, n)) in ijk.iter_mut().zip(words.iter().zip(counts)) {
                    *slot = word
                        .parse::<usize>()
                        .ok()
                        .filter(|i| *i < n)
                        .ok_or_else(|| bad(format!("index `{word}` is not 0 to {}", n - 1)))?;
                }
                let weight: f64 = words[3]
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| bad(format!("`{}` is not a finite number", words[3])))?;
                mu[ijk[0] + counts[0] * (ijk[1] + counts[1] * ijk[2])][a] = weight;
            }
        }
        let parameters = Self {
            counts,
            lengths,
            origin,
            angles,
            mu,
        };
        parameters.check(source)?;
        Ok(parameters)
    }

    /// Refuses what crusher cannot deform as PyGeM does, naming PyGeM's field: a count outside
    /// 1..=16 (Bézier degree 15), a zero or non-finite length, non-finite numbers, μ of the
    /// wrong size.
    pub fn check(&self, source: &str) -> Result<()> {
        for (a, axis) in AXES.iter().enumerate() {
            let n = self.counts[a];
            check_count(
                source,
                &format!("Box info.n control points {axis}"),
                n,
                &n.to_string(),
            )?;
            check_length(source, axis, self.lengths[a])?;
        }
        for (field, value) in [("box origin", self.origin), ("rotation angle", self.angles)] {
            if !value.is_finite() {
                return Err(Error::field(
                    source,
                    format!("Box info.{field}"),
                    "values must be finite",
                ));
            }
        }
        let expected = self.counts.iter().product::<usize>();
        if self.mu.len() != expected {
            return Err(Error::field(
                source,
                "Parameters weights",
                format!(
                    "{} displacements for {expected} control points",
                    self.mu.len()
                ),
            ));
        }
        if let Some(i) = self.mu.iter().position(|m| !m.is_finite()) {
            return Err(Error::field(
                source,
                "Parameters weights",
                format!("control point {i}'s displacement is not finite"),
            ));
        }
        Ok(())
    }

    /// The crusher lattice file that deforms exactly as PyGeM does with these parameters
    /// (checked first; `source` names them in errors).
    pub fn lattice_file(&self, source: &str) -> Result<LatticeFile> {
        self.check(source)?;
        let Self {
            counts,
            lengths,
            origin,
            angles,
            ref mu,
        } = *self;
        // PyGeM's angles2matrix: R = Rx(θx)·Ry(θy)·Rz(θz).
        let rotation = DQuat::from_rotation_x(angles.x.to_radians())
            * DQuat::from_rotation_y(angles.y.to_radians())
            * DQuat::from_rotation_z(angles.z.to_radians());
        let corner = rotation.inverse() * origin;
        let (min, max) = (
            corner + lengths.min(DVec3::ZERO),
            corner + lengths.max(DVec3::ZERO),
        );
        // crusher's CVs: two where PyGeM has one; indices reversed along a negative length.
        let dims = counts.map(|n| n.max(2));
        let mut cvs = vec![CvSpec::default(); dims[0] * dims[1] * dims[2]];
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let source_index = |c: usize, a: usize| -> usize {
                        let n = counts[a];
                        let c = if n == 1 { 0 } else { c };
                        if lengths[a] < 0.0 { n - 1 - c } else { c }
                    };
                    let (pi, pj, pk) = (source_index(i, 0), source_index(j, 1), source_index(k, 2));
                    let m = mu[pi + counts[0] * (pj + counts[1] * pk)];
                    let translate = rotation * (m * lengths);
                    cvs[i + dims[0] * (j + dims[1] * k)] = CvSpec {
                        translate: Some(translate.to_array()),
                        ..CvSpec::default()
                    };
                }
            }
        }
        Ok(LatticeFile {
            dims: Some(dims),
            bounds: Some(BoxSpec {
                min: min.to_array(),
                max: max.to_array(),
                rotate: (rotation != DQuat::IDENTITY).then(|| rotation.to_array()),
            }),
            outside: Some(OutsidePolicy::Fixed),
            cvs,
            ..LatticeFile::default()
        })
    }
}

/// A box length must be finite and non-zero.
fn check_length(source: &str, axis: &str, length: f64) -> Result<()> {
    if length != 0.0 && length.is_finite() {
        Ok(())
    } else {
        Err(Error::field(
            source,
            format!("Box info.box length {axis}"),
            "a box needs a non-zero length on every axis",
        ))
    }
}

/// A count of control points along an axis must be 1..=16 (a Bézier axis has at most 16).
fn check_count(source: &str, field: &str, count: usize, written: &str) -> Result<()> {
    if (1..=super::lattice::MAX_DIM).contains(&count) {
        Ok(())
    } else {
        Err(Error::field(
            source,
            field,
            format!(
                "`{written}`: use a whole number of control points from 1 to {}",
                super::lattice::MAX_DIM
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "[Box info]\nn control points x: 2\nn control points y: 2\nn control points z: 1\nbox length x: 2\nbox length y: -4\nbox length z: 1\nbox origin x: 1\nbox origin y: 0\nbox origin z: 0\nrotation angle x: 0\nrotation angle y: 0\nrotation angle z: 0\n\n[Parameters weights]\nparameter x: 1 0 0 0.5\nparameter y:\n   0 1 0 0.25\nparameter z: 0 0 0 0.0\n";

    #[test]
    fn a_small_file_maps_onto_a_fixed_bezier_lattice() {
        let file = parse("small.prm", SMALL).unwrap();
        assert_eq!(file.dims, Some([2, 2, 2]));
        let bounds = file.bounds.clone().unwrap();
        // y runs from the origin down by 4.
        assert_eq!(bounds.min, [1.0, -4.0, 0.0]);
        assert_eq!(bounds.max, [3.0, 0.0, 1.0]);
        assert_eq!(file.outside, Some(OutsidePolicy::Fixed));
        // PyGeM's point (1, 0, 0) moves 0.5 x 2 along x; with y reversed it is crusher's
        // (1, 1, k), and both k copies carry it.
        for k in 0..2 {
            assert_eq!(
                file.cvs[1 + 2 * (1 + 2 * k)].translate,
                Some([1.0, 0.0, 0.0])
            );
        }
        // PyGeM's (0, 1, 0) moves 0.25 x -4 along y: crusher's (0, 0, k).
        assert_eq!(file.cvs[0].translate, Some([0.0, -1.0, 0.0]));
    }

    #[test]
    fn errors_name_the_section_and_key() {
        let missing = SMALL.replace("box origin z: 0\n", "");
        let e = parse("s.prm", &missing).unwrap_err().to_string();
        assert!(e.contains("s.prm: `Box info.box origin z`: missing"), "{e}");
        let bad = SMALL.replace("1 0 0 0.5", "1 0 0 half");
        let e = parse("s.prm", &bad).unwrap_err().to_string();
        assert!(
            e.contains("`Parameters weights.parameter x`") && e.contains("`half`"),
            "{e}"
        );
        let out_of_range = SMALL.replace("1 0 0 0.5", "2 0 0 0.5");
        let e = parse("s.prm", &out_of_range).unwrap_err().to_string();
        assert!(e.contains("index `2` is not 0 to 1"), "{e}");
    }
}
