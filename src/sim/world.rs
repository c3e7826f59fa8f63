//! The world a lattice lives in and what is done to it: planes (floor and walls), drags,
//! impulses, pins, meteors, anvils, muscles and mesh proxy points.

use glam::DVec3;

use super::collide::{Anvil, Meteor, Plane};

/// Some CVs pulled by zero-length springs towards targets that move along a path, as the demo's
/// mouse drag does (offsets from each CV's position when the drag starts, linear between keys).
#[derive(Debug, Clone, PartialEq)]
pub struct Drag {
    /// The dragged CVs.
    pub cvs: Vec<usize>,
    /// The drag springs' stiffness (zero rest length).
    pub ks: f64,
    /// (time, offset) keys, increasing in time.
    pub keys: Vec<(f64, DVec3)>,
    pub(super) anchors: Option<Vec<DVec3>>,
}

impl Drag {
    /// A drag of `cvs` by springs of stiffness `ks` towards their positions when it starts
    /// plus the keyed offset.
    #[must_use]
    pub fn new(cvs: Vec<usize>, ks: f64, keys: Vec<(f64, DVec3)>) -> Self {
        Self {
            cvs,
            ks,
            keys,
            anchors: None,
        }
    }

    pub(super) fn offset(&self, t: f64) -> Option<DVec3> {
        let (first, last) = (self.keys.first()?, self.keys.last()?);
        if t < first.0 || t > last.0 {
            return None;
        }
        let at = self
            .keys
            .partition_point(|k| k.0 <= t)
            .clamp(1, self.keys.len());
        let (a, b) = (self.keys[at - 1], self.keys[at.min(self.keys.len() - 1)]);
        let span = b.0 - a.0;
        let s = if span > 0.0 {
            ((t - a.0) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        Some(a.1 + (b.1 - a.1) * s)
    }
}

/// A velocity change applied to some CVs (all when `cvs` is empty) at `time`.
#[derive(Debug, Clone, PartialEq)]
pub struct Impulse {
    /// When.
    pub time: f64,
    /// Which CVs (all when empty).
    pub cvs: Vec<usize>,
    /// The velocity added.
    pub velocity: DVec3,
}

/// CVs held in place from `from` until `until` (forever when `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Pin {
    /// Which CVs.
    pub cvs: Vec<usize>,
    /// From when.
    pub from: f64,
    /// Until when (for ever when `None`).
    pub until: Option<f64>,
}

/// Active springs: their rest length is rest·(1 + amplitude·drive(t)).
#[derive(Debug, Clone, PartialEq)]
pub struct Muscle {
    /// The CV pairs joined by the muscle's springs.
    pub pairs: Vec<(usize, usize)>,
    /// How far rest lengths change: rest·(1 + amplitude·activation).
    pub amplitude: f64,
    /// What drives the activation.
    pub drive: MuscleDrive,
    /// The springs' stiffness.
    pub ks: f64,
    /// The springs' damping.
    pub kd: f64,
}

/// What a muscle's activation follows over time.
#[derive(Debug, Clone, PartialEq)]
pub enum MuscleDrive {
    /// sin(2π·frequency·t + phase).
    Sine {
        /// Cycles per second.
        frequency: f64,
        /// Phase in radians.
        phase: f64,
    },
    /// Piecewise linear between (time, activation) keys in time order, held outside them
    /// (a skeleton's bend sampled over the animation, say).
    Keys(Vec<(f64, f64)>),
}

impl Muscle {
    /// |amplitude| < 1 (which keeps every rest length positive for activations in −1..=1), and
    /// ks and kd finite and not negative.
    #[must_use]
    pub fn has_valid_strength(&self) -> bool {
        let finite_non_negative = |value: f64| value.is_finite() && value >= 0.0;
        self.amplitude.is_finite()
            && self.amplitude.abs() < 1.0
            && finite_non_negative(self.ks)
            && finite_non_negative(self.kd)
    }
}

impl MuscleDrive {
    /// The activation at time `t`.
    #[must_use]
    pub fn at(&self, t: f64) -> f64 {
        match self {
            MuscleDrive::Sine { frequency, phase } => {
                (std::f64::consts::TAU * frequency * t + phase).sin()
            }
            MuscleDrive::Keys(keys) => {
                let after = keys.partition_point(|k| k.0 <= t);
                match (after, keys.len()) {
                    (_, 0) => 0.0,
                    (0, _) => keys[0].1,
                    (a, n) if a == n => keys[n - 1].1,
                    (a, _) => {
                        let (t0, v0) = keys[a - 1];
                        let (t1, v1) = keys[a];
                        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
                    }
                }
            }
        }
    }
}

/// Points on the mesh that collide with the planes and push back onto the CVs through their
/// FFD weights (the demo's wish list): each proxy's weights and rest position.
#[derive(Debug, Clone, PartialEq)]
pub struct Proxies {
    /// Each proxy's rest position.
    pub rest: Vec<DVec3>,
    /// `cv_count` weights per proxy.
    pub weights: Vec<f64>,
}

/// Points on the mesh, each the centre of a sphere, that collide with the other objects' shells
/// in a scene of many objects (see [`super::bodies`]); carried by the CVs through their FFD
/// weights, as [`Proxies`] are.
#[derive(Debug, Clone, PartialEq)]
pub struct Shell {
    /// Each sphere's centre at rest.
    pub rest: Vec<DVec3>,
    /// `cv_count` weights per sphere.
    pub weights: Vec<f64>,
    /// Every sphere's radius.
    pub radius: f64,
    /// Restitution of the contacts between shells (the smaller of the two objects' is used).
    pub restitution: f64,
    /// Coulomb friction of those contacts (the smaller of the two).
    pub friction: f64,
}

/// Everything scripted or placed in the world.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct World {
    /// Floor, walls and extra planes.
    pub planes: Vec<Plane>,
    /// Rocks.
    pub meteors: Vec<Meteor>,
    /// Falling anvils.
    pub anvils: Vec<Anvil>,
    /// Mouse-style drags.
    pub drags: Vec<Drag>,
    /// Velocity kicks.
    pub impulses: Vec<Impulse>,
    /// Held CVs.
    pub pins: Vec<Pin>,
    /// Active springs.
    pub muscles: Vec<Muscle>,
    /// Mesh points that collide too.
    pub proxies: Option<Proxies>,
    /// The spheres other objects collide with (a scene of many objects).
    pub shell: Option<Shell>,
    /// Restitution of CV contacts with meteors and the anvil.
    pub object_restitution: f64,
}
