//! The matrix palette: one affine transform per control vertex, about its rest point.
//!
//! CV i with translation t, rotation R (a unit quaternion) and scale S maps a point x to
//! Mᵢ·x with Mᵢ = T(p₀ᵢ + t)·R·S·T(−p₀ᵢ), where p₀ᵢ is its rest position: it rotates and scales
//! space about the CV and carries it along. A deformed vertex is x + Σ wᵢ·(Mᵢ·x − x), which
//! equals Σ wᵢ·Mᵢ·x when the weights sum to one, and is the classic FFD x + Σ wᵢ·tᵢ when every
//! CV only translates. Invariant: every transform is finite (checked by [`Palette::validate`]).

use glam::{DMat3, DMat4, DQuat, DVec3, Mat4, Vec4};

use super::lattice::Lattice;
use crate::{Error, Result};

/// One CV's transform about its rest point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CvTransform {
    /// Added to the rest point.
    pub translate: DVec3,
    /// Rotation about the rest point.
    pub rotate: DQuat,
    /// Scale about the rest point (before the rotation).
    pub scale: DVec3,
}

impl Default for CvTransform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl CvTransform {
    /// No change.
    pub const IDENTITY: Self = Self {
        translate: DVec3::ZERO,
        rotate: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };

    /// A pure translation.
    #[must_use]
    pub fn translation(translate: DVec3) -> Self {
        Self {
            translate,
            ..Self::IDENTITY
        }
    }

    /// Whether this transform only translates.
    #[must_use]
    pub fn is_translation_only(&self) -> bool {
        self.rotate == DQuat::IDENTITY && self.scale == DVec3::ONE
    }

    /// The linear part R·S.
    #[must_use]
    pub fn linear(&self) -> DMat3 {
        DMat3::from_quat(self.rotate) * DMat3::from_diagonal(self.scale)
    }
}

/// The transforms of every CV of a lattice, in CV index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Palette {
    /// One per CV, in index order.
    pub transforms: Vec<CvTransform>,
}

/// One CV's affine map as its linear part A and translation b: M·x = A·x + b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// The linear part A.
    pub linear: DMat3,
    /// The translation b.
    pub translation: DVec3,
}

impl Affine {
    /// A·x + b.
    #[must_use]
    pub fn apply(&self, x: DVec3) -> DVec3 {
        self.linear * x + self.translation
    }
}

impl Palette {
    /// The rest palette (every CV at rest).
    #[must_use]
    pub fn identity(lattice: &Lattice) -> Self {
        Self {
            transforms: vec![CvTransform::IDENTITY; lattice.cv_count()],
        }
    }

    /// A translation-only palette that moves each CV to `positions` (in CV order).
    pub fn from_positions(lattice: &Lattice, positions: &[DVec3]) -> Result<Self> {
        if positions.len() != lattice.cv_count() {
            return Err(Error::Invalid(format!(
                "{} CV positions for a lattice of {} CVs",
                positions.len(),
                lattice.cv_count()
            )));
        }
        let palette = Self {
            transforms: positions
                .iter()
                .enumerate()
                .map(|(i, &p)| CvTransform::translation(p - lattice.rest_position(i)))
                .collect(),
        };
        palette.validate()?;
        Ok(palette)
    }

    /// Checks that there is one transform per CV of `lattice`.
    pub fn check_fits(&self, lattice: &Lattice) -> Result<()> {
        if self.transforms.len() == lattice.cv_count() {
            return Ok(());
        }
        Err(Error::Invalid(format!(
            "a palette of {} transforms for a lattice of {} CVs",
            self.transforms.len(),
            lattice.cv_count()
        )))
    }

    /// Checks that every transform is finite and every rotation is a unit quaternion.
    pub fn validate(&self) -> Result<()> {
        for (i, t) in self.transforms.iter().enumerate() {
            if !t.translate.is_finite() {
                return Err(Error::field(
                    "palette",
                    format!("cvs[{i}].translate"),
                    "is not finite",
                ));
            }
            if !t.rotate.is_finite() || (t.rotate.length() - 1.0).abs() > 1e-6 {
                return Err(Error::field(
                    "palette",
                    format!("cvs[{i}].rotate"),
                    "is not a finite unit quaternion",
                ));
            }
            if !t.scale.is_finite() {
                return Err(Error::field(
                    "palette",
                    format!("cvs[{i}].scale"),
                    "is not finite",
                ));
            }
        }
        Ok(())
    }

    /// Whether every CV only translates (the displacement palette suffices).
    pub fn is_translation_only(&self) -> bool {
        self.transforms.iter().all(CvTransform::is_translation_only)
    }

    /// Current CV positions (rest position plus translation), in CV order.
    #[must_use]
    pub fn positions(&self, lattice: &Lattice) -> Vec<DVec3> {
        self.transforms
            .iter()
            .enumerate()
            .map(|(i, t)| lattice.rest_position(i) + t.translate)
            .collect()
    }

    /// Each CV's affine map, M = T(p₀ + t)·R·S·T(−p₀).
    #[must_use]
    pub fn affines(&self, lattice: &Lattice) -> Vec<Affine> {
        self.transforms
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let rest = lattice.rest_position(i);
                let linear = t.linear();
                Affine {
                    linear,
                    translation: rest + t.translate - linear * rest,
                }
            })
            .collect()
    }

    /// Each CV's matrix in f64.
    #[must_use]
    pub fn matrices(&self, lattice: &Lattice) -> Vec<DMat4> {
        self.affines(lattice)
            .iter()
            .map(|a| {
                DMat4::from_cols(
                    a.linear.x_axis.extend(0.0),
                    a.linear.y_axis.extend(0.0),
                    a.linear.z_axis.extend(0.0),
                    a.translation.extend(1.0),
                )
            })
            .collect()
    }

    /// Each CV's matrix in f32, column-major: the std140 `mat4` palette the GPU reads.
    pub fn matrices_f32(&self, lattice: &Lattice) -> Vec<Mat4> {
        self.matrices(lattice).iter().map(DMat4::as_mat4).collect()
    }

    /// Each CV's translation as a `vec4` (w = 0): the displacement palette.
    #[must_use]
    pub fn displacements_f32(&self) -> Vec<Vec4> {
        self.transforms
            .iter()
            .map(|t| t.translate.as_vec3().extend(0.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::lattice::{LatticeBox, OutsidePolicy};

    #[test]
    fn matrices_rotate_and_scale_about_the_rest_point() {
        let lattice = Lattice::new(
            [2, 2, 2],
            LatticeBox::aligned(DVec3::ZERO, DVec3::ONE),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        let mut palette = Palette::identity(&lattice);
        palette.transforms[7] = CvTransform {
            translate: DVec3::new(0.0, 1.0, 0.0),
            rotate: DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
            scale: DVec3::splat(2.0),
        };
        let m = palette.matrices(&lattice)[7];
        let rest = lattice.rest_position(7);
        assert_eq!(rest, DVec3::ONE);
        // The rest point goes where it is translated.
        assert!((m.transform_point3(rest) - DVec3::new(1.0, 2.0, 1.0)).length() < 1e-12);
        // A point one unit along +x from it ends up two units along +y (rotated, scaled).
        let moved = m.transform_point3(rest + DVec3::X);
        assert!(
            (moved - DVec3::new(1.0, 4.0, 1.0)).length() < 1e-12,
            "{moved}"
        );
        assert!(!palette.is_translation_only());
        assert!(Palette::identity(&lattice).is_translation_only());
    }

    #[test]
    fn non_finite_transforms_are_rejected() {
        let lattice = Lattice::lander();
        let mut palette = Palette::identity(&lattice);
        palette.transforms[5].translate.x = f64::NAN;
        let e = palette.validate().unwrap_err().to_string();
        assert!(e.contains("cvs[5].translate"), "{e}");
        let mut positions = lattice.rest_positions();
        positions[2] = DVec3::splat(f64::INFINITY);
        assert!(Palette::from_positions(&lattice, &positions).is_err());
    }
}
