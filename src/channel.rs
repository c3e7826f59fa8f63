//! Sampled channels: keys at times with glTF 2.0's three interpolations (and the eased one of
//! scene-file keys), one animated property each. Below both `skeleton` (bone translations,
//! rotations and scales) and `mesh::morph` (morph weights), which sample them alike.
//!
//! Invariants: a channel's times strictly increase and are finite; it holds one value per key
//! (three for `CUBICSPLINE`: in-tangent, value, out-tangent, as glTF stores them); rotations
//! are quaternions (x, y, z, w). Before the first key a channel holds the first value, after
//! the last the last (glTF's rule).

use glam::{DQuat, DVec4};

use crate::{Error, Result};

/// What a channel drives: a part of a bone's transform, or a morph weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelTarget {
    /// Its translation.
    Translation,
    /// Its rotation.
    Rotation,
    /// Its scale.
    Scale,
    /// A morph target's weight (the value's x; `index` is then the weight's slot, see
    /// `crate::mesh::morph`). Never part of a skeleton's channels.
    MorphWeight,
}

/// How a channel interpolates between its keys (glTF's `sampler.interpolation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// The earlier key's value until the next key.
    Step,
    /// Straight lines; rotations by spherical interpolation along the shorter arc.
    Linear,
    /// Cubic Hermite splines with the file's tangents (rotations normalised after).
    CubicSpline,
    /// Straight lines (rotations by spherical interpolation) after easing in and out
    /// (smoothstep), as an animator's default tangents do: a scene file's skeleton keys. Its
    /// rotations are unit as given and as interpolated, and are left as they are.
    Eased,
}

/// One animated property: of a bone, or a morph weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// What it drives: a bone of the skeleton (translation, rotation, scale), or the slot of
    /// a morph weight ([`ChannelTarget::MorphWeight`]).
    pub index: usize,
    /// What it drives.
    pub target: ChannelTarget,
    /// How it interpolates.
    pub interpolation: Interpolation,
    /// Key times in seconds, strictly increasing.
    pub times: Vec<f64>,
    /// One value per key, three per key for [`Interpolation::CubicSpline`]; vectors use x, y, z
    /// and rotations x, y, z, w.
    pub values: Vec<DVec4>,
}

impl Channel {
    /// Checks the channel's invariants; `field` names it in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        let per_key = match self.interpolation {
            Interpolation::CubicSpline => 3,
            _ => 1,
        };
        if self.times.is_empty() {
            return Err(Error::field("animation", field, "a channel needs a key"));
        }
        if self.values.len() != self.times.len() * per_key {
            return Err(Error::field(
                "animation",
                field,
                format!(
                    "{} keys need {} values, found {}",
                    self.times.len(),
                    self.times.len() * per_key,
                    self.values.len()
                ),
            ));
        }
        if self.times.iter().any(|t| !t.is_finite()) || self.times.windows(2).any(|w| w[1] <= w[0])
        {
            return Err(Error::field(
                "animation",
                field,
                "key times must be finite and strictly increase",
            ));
        }
        if self.values.iter().any(|v| !v.is_finite()) {
            return Err(Error::field("animation", field, "a value is not finite"));
        }
        Ok(())
    }

    /// The value at `t` (seconds).
    #[must_use]
    pub fn sample(&self, t: f64) -> DVec4 {
        let rotation = self.target == ChannelTarget::Rotation;
        let value = |key: usize| match self.interpolation {
            Interpolation::CubicSpline => self.values[3 * key + 1],
            _ => self.values[key],
        };
        let last = self.times.len() - 1;
        let after = self.times.partition_point(|&k| k <= t);
        let sampled = if after == 0 {
            value(0)
        } else if after > last {
            value(last)
        } else {
            let (a, b) = (after - 1, after);
            let span = self.times[b] - self.times[a];
            let s = (t - self.times[a]) / span;
            match self.interpolation {
                Interpolation::Step => value(a),
                Interpolation::Linear if rotation => {
                    let (qa, qb) = (DQuat::from_vec4(value(a)), DQuat::from_vec4(value(b)));
                    DVec4::from(qa.slerp(qb, s))
                }
                Interpolation::Linear => value(a).lerp(value(b), s),
                Interpolation::Eased => {
                    let s = s * s * (3.0 - 2.0 * s);
                    if rotation {
                        let (qa, qb) = (DQuat::from_vec4(value(a)), DQuat::from_vec4(value(b)));
                        DVec4::from(qa.slerp(qb, s))
                    } else {
                        value(a).lerp(value(b), s)
                    }
                }
                Interpolation::CubicSpline => {
                    let out_tangent = self.values[3 * a + 2] * span;
                    let in_tangent = self.values[3 * b] * span;
                    let (s2, s3) = (s * s, s * s * s);
                    value(a) * (2.0 * s3 - 3.0 * s2 + 1.0)
                        + out_tangent * (s3 - 2.0 * s2 + s)
                        + value(b) * (-2.0 * s3 + 3.0 * s2)
                        + in_tangent * (s3 - s2)
                }
            }
        };
        if rotation && self.interpolation != Interpolation::Eased {
            sampled.normalize_or(DVec4::W)
        } else {
            sampled
        }
    }

    /// The time of the last key.
    #[must_use]
    pub fn end(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(interpolation: Interpolation, target: ChannelTarget, values: Vec<DVec4>) -> Channel {
        Channel {
            index: 0,
            target,
            interpolation,
            times: vec![1.0, 3.0],
            values,
        }
    }

    #[test]
    fn step_linear_and_cubic_follow_the_gltf_formulas() {
        let (a, b) = (
            DVec4::new(0.0, 2.0, 0.0, 0.0),
            DVec4::new(4.0, 2.0, -2.0, 0.0),
        );
        let step = channel(Interpolation::Step, ChannelTarget::Translation, vec![a, b]);
        assert_eq!(step.sample(2.9), a);
        assert_eq!(step.sample(3.0), b);
        assert_eq!(step.sample(0.0), a, "held before the first key");
        let linear = channel(Interpolation::Linear, ChannelTarget::Scale, vec![a, b]);
        assert_eq!(linear.sample(1.5), DVec4::new(1.0, 2.0, -0.5, 0.0));
        assert_eq!(linear.sample(9.0), b, "held after the last key");
        // Hermite with zero tangents is smoothstep; with the chord's tangents it is linear.
        let zero = DVec4::ZERO;
        let flat = channel(
            Interpolation::CubicSpline,
            ChannelTarget::Translation,
            vec![zero, a, zero, zero, b, zero],
        );
        let s: f64 = 0.25;
        let smooth = s * s * (3.0 - 2.0 * s);
        assert!((flat.sample(1.5) - a.lerp(b, smooth)).length() < 1e-12);
        let slope = (b - a) / 2.0;
        let straight = channel(
            Interpolation::CubicSpline,
            ChannelTarget::Translation,
            vec![slope, a, slope, slope, b, slope],
        );
        assert!((straight.sample(1.5) - a.lerp(b, 0.25)).length() < 1e-12);
    }

    #[test]
    fn rotations_slerp_and_stay_unit() {
        let qa = DVec4::from(DQuat::IDENTITY);
        let qb = DVec4::from(DQuat::from_rotation_z(1.0));
        let linear = channel(Interpolation::Linear, ChannelTarget::Rotation, vec![qa, qb]);
        let half = DQuat::from_vec4(linear.sample(2.0));
        assert!(
            half.abs_diff_eq(DQuat::from_rotation_z(0.5), 1e-12),
            "{half}"
        );
        let cubic = channel(
            Interpolation::CubicSpline,
            ChannelTarget::Rotation,
            vec![DVec4::ZERO, qa, DVec4::ZERO, DVec4::ZERO, qb, DVec4::ZERO],
        );
        assert!((cubic.sample(2.2).length() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_channels_are_refused() {
        let a = DVec4::ZERO;
        let mut c = channel(Interpolation::Linear, ChannelTarget::Scale, vec![a]);
        assert!(c.validate("c").is_err(), "too few values");
        c.values.push(a);
        c.validate("c").unwrap();
        c.times = vec![1.0, 1.0];
        assert!(c.validate("c").is_err(), "times must increase");
        c.times = vec![1.0, f64::NAN];
        assert!(c.validate("c").is_err());
    }
}
