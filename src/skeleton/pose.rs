//! Bone poses: a bone's local transform (translation, rotation, scale), [`Trs`], and how a
//! sampled channel (`crate::channel`) sets its part of one.

use glam::{DMat4, DQuat, DVec3};

use crate::channel::{Channel, ChannelTarget};

/// A bone's transform relative to its parent: scale, then rotate, then translate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trs {
    /// Where its origin is in the parent's frame.
    pub translation: DVec3,
    /// Its rotation (unit quaternion).
    pub rotation: DQuat,
    /// Its scale along its own axes.
    pub scale: DVec3,
}

impl Trs {
    /// A pure translation.
    #[must_use]
    pub fn translate(translation: DVec3) -> Self {
        Self {
            translation,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        }
    }

    /// T · R · S.
    #[must_use]
    pub fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// Sets the part of `trs` that `channel` (a bone's) drives to its value at `t`.
pub fn apply(channel: &Channel, t: f64, trs: &mut Trs) {
    let v = channel.sample(t);
    match channel.target {
        ChannelTarget::Translation => trs.translation = v.truncate(),
        ChannelTarget::Rotation => trs.rotation = DQuat::from_vec4(v),
        ChannelTarget::Scale => trs.scale = v.truncate(),
        ChannelTarget::MorphWeight => {}
    }
}
