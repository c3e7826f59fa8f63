//! The lattice file: JSON that `deform`, `analyze` and scene files read and
//! `animate --dump-lattice` writes.
//!
//! ```json
//! {"dims": [4, 4, 4],
//!  "box": {"min": [-3, 0, -6], "max": [3, 4.2, 6]},
//!  "cvs": [{"translate": [0, -1, 0], "rotate": [0, 0, 0, 1], "scale": [1, 1, 1]}]}
//! ```
//!
//! Every field is optional. `dims` defaults to 4x4x4. `box` (which must have depth on every
//! axis) defaults to the mesh bounds, grown
//! by `padding` (a fraction of the diagonal) and aligned with the mesh's principal axes when
//! `"align": "principal"`; `box.rotate` (a quaternion x, y, z, w) rotates an explicit box's frame.
//! `outside` is `clamp` (default), `extrapolate`, `lander` or `fixed`; `basis` is `bezier`
//! (default), `bspline`, `catmull-rom`, `cardinal` or `linear`, or an array of three; `strength`
//! scales every move and `outside_rule` applies Blender's "Outside" option to the CVs (see
//! [`super::basis`], [`super::lattice`]). `"preset": "lander"` starts from
//! the demo's lattice. `cvs` lists transforms in CV index order (see [`super::lattice`]); a
//! shorter list leaves the remaining CVs at rest, and every field of an entry is optional.
//! Unknown fields are errors, and every error names the field (`cvs[3].rotate`).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::lattice::{Basis, BoxFit, Lattice, LatticeBox, OutsidePolicy, min_extent};
use super::palette::{CvTransform, Palette};
use crate::{Error, Result};

/// The JSON document, as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeFile {
    /// `lander`: the demo's lattice exactly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// CVs per axis (2..16 each for Bézier, 1..64 for the local bases).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dims: Option<[usize; 3]>,
    /// An explicit box (JSON `box`).
    #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
    pub bounds: Option<BoxSpec>,
    /// Grow a fitted box by this fraction of its diagonal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub padding: Option<f64>,
    /// Fit the box to the world axes or the mesh's principal axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub align: Option<Alignment>,
    /// What vertices outside the box get.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outside: Option<OutsidePolicy>,
    /// The basis: one name for every axis, or one per axis (default `bezier`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis: Option<BasisSpec>,
    /// Scales every displacement (Blender's modifier strength; default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength: Option<f64>,
    /// Blender's "Outside" option: each inner CV's move becomes the mean of the three linear
    /// blends between the opposite outer CVs along u, v and w (translations only).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub outside_rule: bool,
    /// One transform per CV, in index order (fewer leave the rest at identity).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cvs: Vec<CvSpec>,
}

/// Built-in starting points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The demo's 4x4x4 lattice over x −3..3, y 0..4.2, z −6..6, lander outside policy.
    Lander,
}

/// `"basis": "bspline"` or `"basis": ["bspline", "linear", "bezier"]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged, try_from = "RawBasis")]
pub enum BasisSpec {
    /// The same basis on every axis.
    All(Basis),
    /// One per frame axis.
    PerAxis([Basis; 3]),
}

/// What a file may write for `basis`, before the names are checked.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawBasis {
    One(String),
    PerAxis(Vec<String>),
}

impl TryFrom<RawBasis> for BasisSpec {
    type Error = String;

    fn try_from(raw: RawBasis) -> std::result::Result<Self, String> {
        let named = |name: &str| -> std::result::Result<Basis, String> {
            [
                Basis::Bezier,
                Basis::Bspline,
                Basis::CatmullRom,
                Basis::Cardinal,
                Basis::Linear,
            ]
            .into_iter()
            .find(|b| b.name() == name)
            .ok_or_else(|| {
                format!(
                    "unknown basis `{name}`: use bezier, bspline, catmull-rom, cardinal or linear"
                )
            })
        };
        match raw {
            RawBasis::One(name) => Ok(BasisSpec::All(named(&name)?)),
            RawBasis::PerAxis(names) => match names.as_slice() {
                [x, y, z] => Ok(BasisSpec::PerAxis([named(x)?, named(y)?, named(z)?])),
                _ => Err(format!(
                    "{} names: give one basis for every axis or one per axis (three)",
                    names.len()
                )),
            },
        }
    }
}

impl BasisSpec {
    /// The basis of each axis.
    #[must_use]
    pub fn axes(self) -> [Basis; 3] {
        match self {
            BasisSpec::All(b) => [b; 3],
            BasisSpec::PerAxis(axes) => axes,
        }
    }
}

/// How a fitted box is oriented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// The world's x, y and z.
    World,
    /// The mesh's principal axes.
    Principal,
}

/// An explicit lattice box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// The minimum corner.
    pub min: [f64; 3],
    /// The maximum corner.
    pub max: [f64; 3],
    /// A rotation of the box's frame (quaternion x, y, z, w).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotate: Option<[f64; 4]>,
}

/// One CV's transform about its rest point.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CvSpec {
    /// Moves the CV.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translate: Option<[f64; 3]>,
    /// Rotates about the CV (quaternion x, y, z, w).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotate: Option<[f64; 4]>,
    /// Scales about the CV.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<[f64; 3]>,
}

impl LatticeFile {
    /// Parses JSON `text`; `source` names it in errors.
    pub fn parse(source: &str, text: &str) -> Result<Self> {
        let mut deserializer = serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
            let path = e.path().to_string();
            let field = if path == "." {
                "(document)".to_string()
            } else {
                path
            };
            Error::field(source, field, e.into_inner().to_string())
        })
    }

    /// The lattice and palette this file describes, with `points` (the mesh) giving the box when
    /// the file does not. `source` names the file in errors.
    pub fn resolve(&self, source: &str, points: &[DVec3]) -> Result<(Lattice, Palette)> {
        let lattice = self.lattice(source, points)?;
        let palette = self.palette(source, &lattice)?;
        Ok((lattice, palette))
    }

    fn lattice(&self, source: &str, points: &[DVec3]) -> Result<Lattice> {
        let named = |e: Error| match e {
            Error::Field { field, reason, .. } => Error::field(source, field, reason),
            other => other,
        };
        let mut lattice = match self.preset {
            Some(Preset::Lander) => Lattice::lander(),
            None => Lattice::lander(), // replaced below unless every field is taken from it
        };
        let outside = self.outside.unwrap_or(if self.preset.is_some() {
            lattice.outside
        } else {
            OutsidePolicy::Clamp
        });
        let dims = self.dims.unwrap_or(lattice.dims);
        let bases = self.basis.map_or([Basis::Bezier; 3], BasisSpec::axes);
        if let Some(b) = &self.bounds {
            check_bounded(source, "box.min", &b.min, MAX_TRANSLATE)?;
            check_bounded(source, "box.max", &b.max, MAX_TRANSLATE)?;
            // A fitted box widens a flat mesh's axis (see `Lattice::new`), but an explicit box
            // without depth is a mistake: it would flatten the whole mesh onto one plane.
            let (min, max) = (DVec3::from(b.min), DVec3::from(b.max));
            let extent = max - min;
            for (axis, name) in ["x", "y", "z"].iter().enumerate() {
                if extent[axis] >= 0.0 && extent[axis] < 0.5 * min_extent(extent.max_element()) {
                    return Err(Error::field(
                        source,
                        "box",
                        format!(
                            "no depth along {name} (min.{name} = {}, max.{name} = {}); \
                             give the box a size on every axis",
                            min[axis], max[axis]
                        ),
                    ));
                }
            }
            let rotation = match b.rotate {
                Some(q) => quaternion(source, "box.rotate", q)?,
                None => DQuat::IDENTITY,
            };
            lattice = Lattice::new_with_bases(
                dims,
                LatticeBox {
                    min: DVec3::from(b.min),
                    max: DVec3::from(b.max),
                    rotation,
                },
                outside,
                bases,
            )
            .map_err(named)?;
        } else if self.preset.is_some() {
            let bounds = lattice.bounds();
            lattice = Lattice::new_with_bases(dims, bounds, outside, bases).map_err(named)?;
        } else {
            let fit = BoxFit {
                padding: self.padding.unwrap_or(0.0),
                principal_axes: self.align == Some(Alignment::Principal),
            };
            lattice =
                Lattice::around_with_bases(points, dims, fit, outside, bases).map_err(named)?;
        }
        if self.bounds.is_some() && (self.padding.is_some() || self.align.is_some()) {
            return Err(Error::field(
                source,
                "padding/align",
                "only apply when `box` is not given",
            ));
        }
        if let Some(strength) = self.strength {
            lattice = lattice.with_strength(strength).map_err(named)?;
        }
        Ok(lattice)
    }

    fn palette(&self, source: &str, lattice: &Lattice) -> Result<Palette> {
        if self.cvs.len() > lattice.cv_count() {
            return Err(Error::field(
                source,
                "cvs",
                format!(
                    "{} entries for a lattice of {} CVs",
                    self.cvs.len(),
                    lattice.cv_count()
                ),
            ));
        }
        let mut palette = Palette::identity(lattice);
        for (i, (spec, slot)) in self.cvs.iter().zip(&mut palette.transforms).enumerate() {
            if let Some(t) = spec.translate {
                check_bounded(source, &format!("cvs[{i}].translate"), &t, MAX_TRANSLATE)?;
                slot.translate = DVec3::from(t);
            }
            if let Some(q) = spec.rotate {
                slot.rotate = quaternion(source, &format!("cvs[{i}].rotate"), q)?;
            }
            if let Some(s) = spec.scale {
                check_bounded(source, &format!("cvs[{i}].scale"), &s, MAX_SCALE)?;
                slot.scale = DVec3::from(s);
            }
        }
        if self.outside_rule {
            if !palette.is_translation_only() {
                return Err(Error::field(
                    source,
                    "outside_rule",
                    "recomputes inner CVs from translations; this lattice rotates or scales some",
                ));
            }
            apply_outside_rule(lattice, &mut palette);
        }
        Ok(palette)
    }

    /// The file that reproduces `lattice` and `palette` exactly (explicit box, every CV).
    #[must_use]
    pub fn describe(lattice: &Lattice, palette: &Palette) -> Self {
        let bounds = lattice.bounds();
        let rotate = (bounds.rotation != DQuat::IDENTITY).then(|| bounds.rotation.to_array());
        Self {
            preset: None,
            dims: Some(lattice.dims),
            bounds: Some(BoxSpec {
                min: bounds.min.to_array(),
                max: bounds.max.to_array(),
                rotate,
            }),
            padding: None,
            align: None,
            outside: Some(lattice.outside),
            basis: lattice
                .bases
                .iter()
                .any(|b| b.is_local())
                .then_some(BasisSpec::PerAxis(lattice.bases)),
            strength: (lattice.strength != 1.0).then_some(lattice.strength),
            outside_rule: false,
            cvs: palette
                .transforms
                .iter()
                .map(|t: &CvTransform| CvSpec {
                    translate: Some(t.translate.to_array()),
                    rotate: (t.rotate != DQuat::IDENTITY).then(|| t.rotate.to_array()),
                    scale: (t.scale != DVec3::ONE).then(|| t.scale.to_array()),
                })
                .collect(),
        }
    }

    /// Pretty JSON text.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// The largest CV translation and scale a file may give: with model coordinates up to
/// [`crate::mesh::obj_text::MAX_COORDINATE`] (1e18), deformed positions stay far inside f32's
/// range (3.4e38), so no deformer writes an infinity.
pub const MAX_TRANSLATE: f64 = 1e18;
/// The largest CV scale a lattice file may give (f32 range for the deformed positions).
pub const MAX_SCALE: f64 = 1e6;

fn check_bounded(source: &str, field: &str, values: &[f64], bound: f64) -> Result<()> {
    check_finite(source, field, values)?;
    match values.iter().find(|v| v.abs() > bound) {
        Some(v) => Err(Error::field(
            source,
            field,
            format!("{v:e} is beyond ±{bound:e} (crusher deforms and draws in f32)"),
        )),
        None => Ok(()),
    }
}

fn check_finite(source: &str, field: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::field(source, field, "values must be finite"))
    }
}

fn quaternion(source: &str, field: &str, q: [f64; 4]) -> Result<DQuat> {
    check_finite(source, field, &q)?;
    let quat = DQuat::from_array(q);
    let length = quat.length();
    if length < 1e-9 {
        return Err(Error::field(source, field, "quaternion has zero length"));
    }
    Ok(quat / length)
}

/// Blender's `outside_lattice`: every inner CV's move becomes the mean of the three linear
/// blends, along u, v and w, between the two outer CVs of its row (moves and positions agree,
/// since rest positions are linear in the indices).
fn apply_outside_rule(lattice: &Lattice, palette: &mut Palette) {
    let [nx, ny, nz] = lattice.dims;
    let moves: Vec<DVec3> = palette.transforms.iter().map(|t| t.translate).collect();
    let at = |i: usize, j: usize, k: usize| moves[lattice.index(i, j, k)];
    let lerp = |a: DVec3, b: DVec3, i: usize, n: usize| a + (b - a) * (i as f64 / (n - 1) as f64);
    for k in 1..nz.saturating_sub(1) {
        for j in 1..ny.saturating_sub(1) {
            for i in 1..nx.saturating_sub(1) {
                let along_u = lerp(at(0, j, k), at(nx - 1, j, k), i, nx);
                let along_v = lerp(at(i, 0, k), at(i, ny - 1, k), j, ny);
                let along_w = lerp(at(i, j, 0), at(i, j, nz - 1), k, nz);
                palette.transforms[lattice.index(i, j, k)].translate =
                    (along_u + along_v + along_w) / 3.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    const POINTS: [DVec3; 2] = [DVec3::new(-1.0, 0.0, -2.0), DVec3::new(1.0, 3.0, 2.0)];

    #[test]
    fn the_documented_example_parses() {
        let text = r#"{"dims": [4, 4, 4],
            "box": {"min": [-3, 0, -6], "max": [3, 4.2, 6]},
            "cvs": [{"translate": [0, -1, 0], "rotate": [0, 0, 0, 1], "scale": [1, 1, 1]}]}"#;
        let (lattice, palette) = LatticeFile::parse("t.json", text)
            .unwrap()
            .resolve("t.json", &POINTS)
            .unwrap();
        assert_eq!(lattice.dims, [4, 4, 4]);
        assert_eq!(lattice.extent, DVec3::new(6.0, 4.2, 12.0));
        assert_eq!(palette.transforms[0].translate, DVec3::new(0.0, -1.0, 0.0));
        assert!(
            palette.transforms[1..]
                .iter()
                .all(|t| *t == CvTransform::IDENTITY)
        );
    }

    #[test]
    fn empty_file_fits_the_mesh() {
        let (lattice, palette) = LatticeFile::parse("t.json", "{}")
            .unwrap()
            .resolve("t.json", &POINTS)
            .unwrap();
        assert_eq!(lattice.min, POINTS[0]);
        assert_eq!(lattice.extent, POINTS[1] - POINTS[0]);
        assert_eq!(palette, Palette::identity(&lattice));
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            (r#"{"dims": [4, 4]}"#, "dims"),
            (r#"{"dims": [4, 1, 4]}"#, "dims.y"),
            (r#"{"dimz": [4, 4, 4]}"#, "dimz"),
            (
                r#"{"cvs": [{}, {"translate": [0, "a", 0]}]}"#,
                "cvs[1].translate",
            ),
            (r#"{"cvs": [{"rotate": [0, 0, 0, 0]}]}"#, "cvs[0].rotate"),
            (r#"{"box": {"min": [0, 0, 0], "max": [1, 1]}}"#, "box.max"),
            (r#"{"box": {"min": [2, 0, 0], "max": [1, 1, 1]}}"#, "box"),
            (r#"{"box": {"min": [0, 0, 0], "max": [1, 0, 1]}}"#, "box"),
            (r#"{"outside": "wrap"}"#, "outside"),
            (r#"{"cvs": [{"scale": [1, 1, 1e999]}]}"#, "cvs[0].scale"),
            (
                r#"{"cvs": [{"translate": [1e39, 0, 0]}]}"#,
                "cvs[0].translate",
            ),
            (r#"{"cvs": [{}, {"scale": [1e30, 1, 1]}]}"#, "cvs[1].scale"),
            ("[1, 2", "line 1"),
        ];
        for (text, field) in cases {
            let error = LatticeFile::parse("bad.json", text)
                .and_then(|f| f.resolve("bad.json", &POINTS))
                .unwrap_err()
                .to_string();
            assert!(
                error.contains("bad.json") && error.contains(field),
                "{text}: {error}"
            );
        }
        let too_many = format!(r#"{{"dims": [2, 2, 2], "cvs": [{}]}}"#, ["{}"; 9].join(","));
        let error = LatticeFile::parse("bad.json", &too_many)
            .unwrap()
            .resolve("bad.json", &POINTS)
            .unwrap_err();
        assert!(error.to_string().contains("9 entries"), "{error}");
    }

    #[test]
    fn describe_round_trips() {
        let lattice = Lattice::lander();
        let mut palette = Palette::identity(&lattice);
        palette.transforms[10].translate = DVec3::new(0.1, -0.2, 0.3);
        palette.transforms[11].rotate = DQuat::from_rotation_y(0.4);
        palette.transforms[12].scale = DVec3::new(1.0, 0.5, 2.0);
        let text = LatticeFile::describe(&lattice, &palette).to_json();
        let (l2, p2) = LatticeFile::parse("x", &text)
            .unwrap()
            .resolve("x", &[])
            .unwrap();
        assert_eq!(l2.dims, lattice.dims);
        assert!(
            (l2.min - lattice.min).length() < 1e-12
                && (l2.extent - lattice.extent).length() < 1e-12
        );
        assert_eq!(l2.outside, lattice.outside);
        for (a, b) in p2.transforms.iter().zip(&palette.transforms) {
            assert!((a.translate - b.translate).length() < 1e-12);
            assert!(a.rotate.abs_diff_eq(b.rotate, 1e-12));
            assert!((a.scale - b.scale).length() < 1e-12);
        }
    }

    #[test]
    fn lander_preset_and_name() {
        let file = LatticeFile::load(Path::new("lander")).unwrap();
        let (lattice, _) = file.resolve("lander", &POINTS).unwrap();
        assert_eq!(lattice, Lattice::lander());
    }
}
