//! Skeletal animation: a bone hierarchy posed by keyframes, and linear-blend skin weights.
//!
//! Owns: [`Skeleton`] (bones with parents, rest transforms, inverse bind matrices, and one
//! animation system: sampled channels, from glTF animations and from a scene file's keys,
//! which become eased rotation channels as they are added), [`SkinWeights`]
//! (up to [`MAX_INFLUENCES`] bones per vertex) and their automatic fit. Poses are in [`pose`];
//! the layered deformation that puts an FFD lattice on a bone is in [`layer`].
//!
//! Conventions: each bone has a rest transform relative to its parent ([`Trs`]) and an inverse
//! bind matrix that takes rest model space into its frame. At time t its local transform is the
//! rest one with the animated parts replaced, `world(b) = world(parent) · local_b(t)`, and the
//! skinning matrix that takes a rest vertex to the posed one is `S_b = world(b) · inverse_bind_b`.
//! A scene file's bone is its head joint, unrotated: rest = T(head_b − head_parent), inverse
//! bind = T(−head_b), so S_b is the identity at rest. A glTF joint keeps the file's node
//! transform and inverse bind matrix (see `crate::gltf_io`).
//! Invariants: parents come before their children; names are unique; every matrix is finite;
//! every vertex's weights are finite, non-negative and sum to one.

pub mod layer;
pub mod pose;

pub use crate::channel::{Channel, ChannelTarget, Interpolation};
use glam::{DMat4, DQuat, DVec3, DVec4};
pub use pose::Trs;

use crate::{Error, Result};

/// The most bones one vertex follows: glTF's `JOINTS_0` and `JOINTS_1`. (DX7-class hardware
/// blended four; the pruned modes fit the bones and the lattice into their K slots.)
pub const MAX_INFLUENCES: usize = 8;

/// One bone: a segment from its head joint to its tail at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Bone {
    /// Its name in the scene file.
    pub name: String,
    /// Its parent's index (listed before it).
    pub parent: Option<usize>,
    /// The joint it rotates about, at rest, in model space.
    pub head: DVec3,
    /// Its far end at rest (where a child usually starts).
    pub tail: DVec3,
}

/// A rotation of one bone at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneKey {
    /// When (seconds).
    pub time: f64,
    /// The bone's rotation about its head, relative to its parent.
    pub rotation: DQuat,
}

/// A bone hierarchy and its keyframed animation.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// Parents before children.
    pub bones: Vec<Bone>,
    /// Per bone, its transform relative to its parent at rest.
    pub rest: Vec<Trs>,
    /// Per bone, the matrix from rest model space into its frame.
    pub inverse_binds: Vec<DMat4>,
    /// Sampled channels, applied in order: a glTF animation's, then a scene file's keys (one
    /// [`Interpolation::Eased`] rotation channel per keyed bone, made by
    /// [`Skeleton::add_key`]).
    pub channels: Vec<Channel>,
    /// Whether the animation repeats over [0, [`Skeleton::duration`]].
    pub looping: bool,
}

impl Skeleton {
    /// A scene file's skeleton: each bone rotates about its head. Checks the hierarchy and
    /// sorts nothing: `bones` must list parents before children.
    pub fn new(bones: Vec<Bone>) -> Result<Self> {
        let rest = bones
            .iter()
            .map(|b| {
                let parent_head = b
                    .parent
                    .and_then(|p| bones.get(p))
                    .map_or(DVec3::ZERO, |p| p.head);
                Trs::translate(b.head - parent_head)
            })
            .collect();
        let inverse_binds = bones
            .iter()
            .map(|b| DMat4::from_translation(-b.head))
            .collect();
        Self::with_rest(bones, rest, inverse_binds)
    }

    /// A skeleton with its own rest transforms and inverse bind matrices (a glTF skin's).
    pub fn with_rest(bones: Vec<Bone>, rest: Vec<Trs>, inverse_binds: Vec<DMat4>) -> Result<Self> {
        Self::check_bones(&bones)?;
        if rest.len() != bones.len() || inverse_binds.len() != bones.len() {
            return Err(Error::field(
                "skeleton",
                "bone",
                format!(
                    "{} bones with {} rest transforms and {} inverse bind matrices",
                    bones.len(),
                    rest.len(),
                    inverse_binds.len()
                ),
            ));
        }
        for (bone, (trs, bind)) in bones.iter().zip(rest.iter().zip(&inverse_binds)) {
            let finite = trs.translation.is_finite()
                && trs.rotation.is_finite()
                && trs.scale.is_finite()
                && bind.is_finite();
            if !finite {
                return Err(Error::field(
                    "skeleton",
                    format!("bone.{}", bone.name),
                    "its rest transform or inverse bind matrix is not finite",
                ));
            }
        }
        Ok(Self {
            bones,
            rest,
            inverse_binds,
            channels: Vec::new(),
            looping: false,
        })
    }

    fn check_bones(bones: &[Bone]) -> Result<()> {
        if bones.is_empty() {
            return Err(Error::field("skeleton", "bone", "a skeleton needs a bone"));
        }
        if bones.len() > MAX_BONES {
            return Err(Error::field(
                "skeleton",
                "bone",
                format!("{} bones; crusher takes at most {MAX_BONES}", bones.len()),
            ));
        }
        for (index, bone) in bones.iter().enumerate() {
            let field = format!("bone.{}", bone.name);
            if bones[..index].iter().any(|b| b.name == bone.name) {
                return Err(Error::field("skeleton", field, "two bones have this name"));
            }
            if let Some(parent) = bone.parent
                && parent >= index
            {
                return Err(Error::field(
                    "skeleton",
                    field,
                    "its parent must be listed before it",
                ));
            }
            if !(bone.head.is_finite() && bone.tail.is_finite()) {
                return Err(Error::field(
                    "skeleton",
                    field,
                    "head and tail must be finite",
                ));
            }
            if (bone.tail - bone.head).length() <= 1e-9 {
                return Err(Error::field(
                    "skeleton",
                    field,
                    "head and tail are the same point",
                ));
            }
        }
        Ok(())
    }

    /// Adds a sampled channel (checked).
    pub fn add_channel(&mut self, channel: Channel, field: &str) -> Result<()> {
        if channel.target == ChannelTarget::MorphWeight {
            return Err(Error::field(
                "animation",
                field,
                "morph weights are not a bone's",
            ));
        }
        if channel.index >= self.bones.len() {
            return Err(Error::field("animation", field, "targets no bone"));
        }
        channel.validate(field)?;
        self.channels.push(channel);
        Ok(())
    }

    /// The bone called `name`.
    #[must_use]
    pub fn find(&self, name: &str) -> Option<usize> {
        self.bones.iter().position(|b| b.name == name)
    }

    /// Adds a key to `bone`, keeping its keys in time order.
    pub fn add_key(&mut self, bone: usize, key: BoneKey) -> Result<()> {
        let name = &self.bones[bone].name;
        if !key.time.is_finite() || key.time < 0.0 {
            return Err(Error::field(
                "skeleton",
                format!("key.{name}.time"),
                format!("{} must be finite and not negative", key.time),
            ));
        }
        if !key.rotation.is_finite() || key.rotation.length() < 1e-9 {
            return Err(Error::field(
                "skeleton",
                format!("key.{name}.rotate"),
                "must be a finite rotation",
            ));
        }
        let is_keys = |c: &Channel| {
            c.index == bone
                && c.target == ChannelTarget::Rotation
                && c.interpolation == Interpolation::Eased
        };
        let channel = match self.channels.iter().position(is_keys) {
            Some(index) => &mut self.channels[index],
            None => {
                self.channels.push(Channel {
                    index: bone,
                    target: ChannelTarget::Rotation,
                    interpolation: Interpolation::Eased,
                    times: Vec::new(),
                    values: Vec::new(),
                });
                self.channels.last_mut().expect("just pushed")
            }
        };
        if channel.times.contains(&key.time) {
            return Err(Error::field(
                "skeleton",
                format!("key.{name}.time"),
                format!("two keys at {} s", key.time),
            ));
        }
        let at = channel.times.partition_point(|&t| t < key.time);
        channel.times.insert(at, key.time);
        channel
            .values
            .insert(at, DVec4::from(key.rotation.normalize()));
        Ok(())
    }

    /// The time the animation is sampled at for scene time `t`: `t` itself up to the end of the
    /// animation (so `deform --time` at the last key poses the last key, as other tools do),
    /// and past it wrapped into [0, duration) when the animation loops.
    #[must_use]
    pub fn animation_time(&self, t: f64) -> f64 {
        let duration = self.duration();
        if self.looping && duration > 0.0 && t > duration {
            t.rem_euclid(duration)
        } else {
            t
        }
    }

    /// Each bone's transform relative to its parent at time `t`: the rest transform with the
    /// channels' parts, in order (each held before its first key and after its last).
    #[must_use]
    pub fn local_poses(&self, t: f64) -> Vec<Trs> {
        let t = self.animation_time(t);
        let mut poses = self.rest.clone();
        for channel in &self.channels {
            pose::apply(channel, t, &mut poses[channel.index]);
        }
        poses
    }

    /// Each bone's world matrix (its frame in model space) for `poses`.
    #[must_use]
    pub fn world_matrices(&self, poses: &[Trs]) -> Vec<DMat4> {
        let mut world: Vec<DMat4> = Vec::with_capacity(self.bones.len());
        for (bone, pose) in self.bones.iter().zip(poses) {
            let local = pose.matrix();
            let matrix = match bone.parent {
                Some(p) => world[p] * local,
                None => local,
            };
            world.push(matrix);
        }
        world
    }

    /// Each bone's skinning matrix at time `t`: rest model space to posed model space.
    #[must_use]
    pub fn skinning_matrices(&self, t: f64) -> Vec<DMat4> {
        self.world_matrices(&self.local_poses(t))
            .iter()
            .zip(&self.inverse_binds)
            .map(|(world, bind)| *world * *bind)
            .collect()
    }

    /// Every skinning matrix conjugated by `placement`, a uniform scale and a translation (a
    /// model moved by it keeps its motion): the roots' rest transforms and channels are placed,
    /// the inverse binds un-placed, the heads and tails moved.
    pub fn place(&mut self, placement: DMat4) {
        let inverse = placement.inverse();
        for (bone, rest) in self.bones.iter_mut().zip(&mut self.rest) {
            bone.head = placement.transform_point3(bone.head);
            bone.tail = placement.transform_point3(bone.tail);
            if bone.parent.is_none() {
                let (scale, rotation, translation) =
                    (placement * rest.matrix()).to_scale_rotation_translation();
                *rest = Trs {
                    translation,
                    rotation,
                    scale,
                };
            }
        }
        for bind in &mut self.inverse_binds {
            *bind *= inverse;
        }
        let mut channels = std::mem::take(&mut self.channels);
        self.place_root_channels(&mut channels, placement);
        self.channels = channels;
    }

    /// Places the values of `channels` (this skeleton's) that drive a root bone, as
    /// [`Skeleton::place`] does for the rest transforms.
    pub fn place_root_channels(&self, channels: &mut [Channel], placement: DMat4) {
        let (scale, rotation, _) = placement.to_scale_rotation_translation();
        for channel in channels {
            if self
                .bones
                .get(channel.index)
                .is_none_or(|b| b.parent.is_some())
            {
                continue;
            }
            for value in &mut channel.values {
                match channel.target {
                    ChannelTarget::Translation => {
                        *value = placement.transform_point3(value.truncate()).extend(0.0);
                    }
                    ChannelTarget::Rotation => {
                        *value = glam::DVec4::from(rotation * DQuat::from_vec4(*value));
                    }
                    ChannelTarget::Scale => *value = (value.truncate() * scale).extend(0.0),
                    ChannelTarget::MorphWeight => {}
                }
            }
        }
    }

    /// The posed head and tail of every bone at time `t` (for drawing the skeleton).
    #[must_use]
    pub fn posed_segments(&self, t: f64) -> Vec<(DVec3, DVec3)> {
        self.skinning_matrices(t)
            .iter()
            .zip(&self.bones)
            .map(|(s, b)| (s.transform_point3(b.head), s.transform_point3(b.tail)))
            .collect()
    }

    /// The angle in radians of `bone`'s rotation at time `t` relative to its rest rotation.
    #[must_use]
    pub fn bend(&self, bone: usize, t: f64) -> f64 {
        let posed = self.local_poses(t)[bone].rotation;
        let q = self.rest[bone].rotation.inverse() * posed;
        2.0 * q.w.abs().clamp(0.0, 1.0).acos()
    }

    /// The time of the last key of any bone or channel (0 without keys).
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.channels.iter().map(Channel::end).fold(0.0, f64::max)
    }
}

/// The most bones a skeleton may have (its matrices share the palette with the CVs; a glTF
/// skin with more joints is refused).
pub const MAX_BONES: usize = 256;

/// The bones (at most [`MAX_INFLUENCES`]) and weights of one vertex; unused slots have weight
/// zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Influences {
    /// Up to [`MAX_INFLUENCES`] bones per vertex.
    pub bones: [u16; MAX_INFLUENCES],
    /// Their weights (summing to one).
    pub weights: [f64; MAX_INFLUENCES],
}

impl Influences {
    /// The weight of `bone` (zero when it is not among the influences).
    #[must_use]
    pub fn weight_of(&self, bone: usize) -> f64 {
        self.bones
            .iter()
            .zip(&self.weights)
            .filter(|(b, _)| **b as usize == bone)
            .map(|(_, w)| *w)
            .sum()
    }
}

/// Linear-blend skin weights: one set of influences per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct SkinWeights {
    /// One set of influences per vertex.
    pub vertices: Vec<Influences>,
}

impl SkinWeights {
    /// Weights from each vertex's distance dᵦ to every bone segment: a bone whose segment is
    /// within `blend` (model units) of the nearest one shares the vertex, with weight
    /// smoothstep(1 − (dᵦ − d_min) / blend), renormalised over the [`MAX_INFLUENCES`] largest.
    /// A vertex far from any joint follows its nearest bone alone; across a joint the two
    /// bones trade it smoothly over about `blend`. Deterministic.
    pub fn from_segments(skeleton: &Skeleton, points: &[DVec3], blend: f64) -> Result<Self> {
        if !(blend.is_finite() && blend > 0.0) {
            return Err(Error::field(
                "skeleton",
                "blend",
                format!("{blend} must be a positive distance"),
            ));
        }
        let vertices = points
            .iter()
            .map(|&p| {
                let distances: Vec<f64> = skeleton
                    .bones
                    .iter()
                    .map(|b| segment_distance(p, b.head, b.tail))
                    .collect();
                let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
                let mut candidates: Vec<(usize, f64)> = distances
                    .iter()
                    .enumerate()
                    .map(|(i, d)| {
                        let s = (1.0 - (d - nearest) / blend).clamp(0.0, 1.0);
                        (i, s * s * (3.0 - 2.0 * s))
                    })
                    .filter(|c| c.1 > 0.0)
                    .collect();
                candidates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                candidates.truncate(MAX_INFLUENCES);
                let total: f64 = candidates.iter().map(|c| c.1).sum();
                let mut influences = Influences::default();
                for (slot, (bone, w)) in candidates.iter().enumerate() {
                    influences.bones[slot] = *bone as u16;
                    influences.weights[slot] = w / total;
                }
                influences
            })
            .collect();
        Ok(Self { vertices })
    }

    /// Checks every vertex's weights: finite, not negative, bones that exist, sum one.
    pub fn validate(&self, bone_count: usize) -> Result<()> {
        for (v, influences) in self.vertices.iter().enumerate() {
            let sum: f64 = influences.weights.iter().sum();
            let good = influences
                .weights
                .iter()
                .all(|w| w.is_finite() && *w >= 0.0)
                && influences
                    .bones
                    .iter()
                    .zip(&influences.weights)
                    .all(|(b, w)| *w == 0.0 || (*b as usize) < bone_count)
                && (sum - 1.0).abs() < 1e-9;
            if !good {
                return Err(Error::Invalid(format!(
                    "skin weights of vertex {v} are not a partition of one over existing bones: {influences:?}"
                )));
            }
        }
        Ok(())
    }
}

/// The distance from `p` to the segment `a`–`b`.
#[must_use]
pub fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).length()
}

/// A rotation from Euler angles in degrees, applied X, then Y, then Z.
pub fn euler_degrees(angles: [f64; 3]) -> DQuat {
    let [x, y, z] = angles.map(f64::to_radians);
    DQuat::from_euler(glam::EulerRot::ZYX, z, y, x)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Shoulder at the origin, upper arm along +x to the elbow at 3, forearm to 6.
    pub(crate) fn arm() -> Skeleton {
        Skeleton::new(vec![
            Bone {
                name: "upper".into(),
                parent: None,
                head: DVec3::ZERO,
                tail: DVec3::new(3.0, 0.0, 0.0),
            },
            Bone {
                name: "fore".into(),
                parent: Some(0),
                head: DVec3::new(3.0, 0.0, 0.0),
                tail: DVec3::new(6.0, 0.0, 0.0),
            },
        ])
        .unwrap()
    }

    #[test]
    fn children_inherit_their_parents_transforms() {
        let mut skeleton = arm();
        // Shoulder turns 90° about z; the elbow a further 90°.
        skeleton
            .add_key(
                0,
                BoneKey {
                    time: 0.0,
                    rotation: DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
                },
            )
            .unwrap();
        skeleton
            .add_key(
                1,
                BoneKey {
                    time: 0.0,
                    rotation: DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
                },
            )
            .unwrap();
        let s = skeleton.skinning_matrices(0.0);
        // The elbow goes to (0, 3, 0); the wrist, bent back, to (−3, 3, 0).
        let elbow = s[0].transform_point3(DVec3::new(3.0, 0.0, 0.0));
        let wrist = s[1].transform_point3(DVec3::new(6.0, 0.0, 0.0));
        assert!(
            (elbow - DVec3::new(0.0, 3.0, 0.0)).length() < 1e-12,
            "{elbow}"
        );
        assert!(
            (wrist - DVec3::new(-3.0, 3.0, 0.0)).length() < 1e-12,
            "{wrist}"
        );
        // The joint is shared: the forearm's matrix takes the elbow to the same place.
        let elbow_by_child = s[1].transform_point3(DVec3::new(3.0, 0.0, 0.0));
        assert!((elbow_by_child - elbow).length() < 1e-12);
        // At rest every skinning matrix is the identity.
        let rest = arm().skinning_matrices(1.0);
        assert!(rest.iter().all(|m| m.abs_diff_eq(DMat4::IDENTITY, 1e-15)));
    }

    #[test]
    fn keys_hold_outside_and_ease_between() {
        let mut skeleton = arm();
        let bent = DQuat::from_rotation_z(1.2);
        skeleton
            .add_key(
                1,
                BoneKey {
                    time: 2.0,
                    rotation: bent,
                },
            )
            .unwrap();
        skeleton
            .add_key(
                1,
                BoneKey {
                    time: 1.0,
                    rotation: DQuat::IDENTITY,
                },
            )
            .unwrap();
        assert_eq!(
            skeleton.channels[0].times,
            [1.0, 2.0],
            "keys are one eased channel, in time order"
        );
        assert!((skeleton.bend(1, 0.0)).abs() < 1e-12);
        assert!(
            (skeleton.bend(1, 1.5) - 0.6).abs() < 1e-9,
            "halfway eases to half"
        );
        assert!((skeleton.bend(1, 3.0) - 1.2).abs() < 1e-9);
        assert!(
            skeleton
                .add_key(
                    1,
                    BoneKey {
                        time: 1.0,
                        rotation: bent
                    }
                )
                .is_err()
        );
        assert!(
            skeleton
                .add_key(
                    1,
                    BoneKey {
                        time: f64::NAN,
                        rotation: bent
                    }
                )
                .is_err()
        );
        assert_eq!(skeleton.duration(), 2.0);
    }

    #[test]
    fn a_looping_animation_reaches_its_last_key_then_wraps() {
        let mut skeleton = arm();
        for (time, angle) in [(0.0, 0.0), (2.0, 1.0)] {
            skeleton
                .add_key(
                    1,
                    BoneKey {
                        time,
                        rotation: DQuat::from_rotation_z(angle),
                    },
                )
                .unwrap();
        }
        skeleton.looping = true;
        assert_eq!(skeleton.animation_time(2.0), 2.0, "the last key itself");
        assert!((skeleton.animation_time(2.5) - 0.5).abs() < 1e-12);
        assert!((skeleton.bend(1, 2.0) - 1.0).abs() < 1e-9);
        skeleton.looping = false;
        assert_eq!(skeleton.animation_time(2.5), 2.5, "held after the end");
    }

    #[test]
    fn bad_hierarchies_are_errors() {
        let bone = |name: &str, parent| Bone {
            name: name.into(),
            parent,
            head: DVec3::ZERO,
            tail: DVec3::X,
        };
        assert!(Skeleton::new(vec![]).is_err());
        assert!(Skeleton::new(vec![bone("a", Some(0))]).is_err());
        assert!(Skeleton::new(vec![bone("a", None), bone("a", Some(0))]).is_err());
        let mut point = bone("p", None);
        point.tail = point.head;
        assert!(Skeleton::new(vec![point]).is_err());
    }

    #[test]
    fn skin_weights_sum_to_one_and_follow_the_nearest_bone() {
        let skeleton = arm();
        let points: Vec<DVec3> = (0..=60)
            .map(|i| DVec3::new(i as f64 * 0.1, 0.4, 0.2))
            .collect();
        let skin = SkinWeights::from_segments(&skeleton, &points, 0.5).unwrap();
        skin.validate(2).unwrap();
        let near_shoulder = skin.vertices[5];
        let near_wrist = skin.vertices[55];
        let at_elbow = skin.vertices[30];
        assert_eq!(near_shoulder.weight_of(0), 1.0);
        assert_eq!(near_wrist.weight_of(1), 1.0);
        assert!((at_elbow.weight_of(0) - 0.5).abs() < 1e-9, "{at_elbow:?}");
        // Across the joint the upper arm's share falls steadily.
        let shares: Vec<f64> = skin.vertices[20..=40]
            .iter()
            .map(|v| v.weight_of(0))
            .collect();
        assert!(
            shares.windows(2).all(|w| w[1] <= w[0] + 1e-12),
            "{shares:?}"
        );
        assert!(SkinWeights::from_segments(&skeleton, &points, f64::NAN).is_err());
        assert!(SkinWeights::from_segments(&skeleton, &points, 0.0).is_err());
    }
}
