//! The simulation's constants as the scene file gives them ([`SimConfig`]), and their checks.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::integrate::Integrator;
use super::springs::Topology;
use crate::{Error, Result};

/// Friction models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Friction {
    /// No friction.
    None,
    /// The demo's: applied to every CV on every step, touching the floor or not (kinetic
    /// N·0.05 above |vₜ|² = 0.03, else static N·0.2·|vₜ|²/0.03, along −vₜ).
    Lander,
    /// Coulomb friction at contacts, with each surface's coefficient.
    #[default]
    Contact,
}

/// How contacts are resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CollisionMode {
    /// Move penetrating CVs back onto the surface and reflect their velocity.
    #[default]
    Project,
    /// The demo's: halve the step while any CV is more than 0.001 inside a plane, then turn
    /// contacts (within 0.001, moving in) into vₜ − Kr·vₙ, up to 500 passes.
    Lander,
}

/// Rest lengths that yield: past `yield_strain`, a spring's rest length creeps towards its
/// current length at `creep` per second, so dents stay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plasticity {
    /// The strain past which springs yield.
    pub yield_strain: f64,
    /// How fast rest lengths follow (per second).
    pub creep: f64,
}

/// When an object of a world of several falls asleep (see [`super::sleep`]): once every CV has
/// stayed within `speed × after` lattice diagonals of where it was `after` seconds before. A
/// lone object never sleeps: it steps exactly as a scene of one always has.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sleep {
    /// Lattice diagonals per second the CVs must stay below (0: never sleeps).
    pub speed: f64,
    /// Seconds they must stay below it.
    pub after: f64,
}

impl Default for Sleep {
    /// 2% of the diagonal per second for a second: under 0.3 units/s for the built-in cars.
    fn default() -> Self {
        Self {
            speed: 0.02,
            after: 1.0,
        }
    }
}

/// The shortest sub-step is 1 / this many seconds; a stiffer lattice is refused.
pub const MAX_STEPS_PER_SECOND: f64 = 1e6;
/// The most fixed sub-steps per frame a scene may ask for.
pub const MAX_SUBSTEPS_PER_FRAME: usize = 100_000;
/// The longest single `advance_to` span (a day of simulated time).
pub const MAX_ADVANCE_SECONDS: f64 = 86_400.0;

/// The simulation's constants, as a scene file's `[simulation]` gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// How the state advances.
    pub integrator: Integrator,
    /// Which CVs are joined by springs.
    pub topology: Topology,
    /// Spring stiffness.
    pub ks: f64,
    /// Spring damping.
    pub kd: f64,
    /// Mass of every CV.
    pub mass: f64,
    /// Acceleration of every CV.
    pub gravity: DVec3,
    /// Global damping: force −damping·v on every CV.
    pub damping: f64,
    /// Friction at contacts or on every CV.
    pub friction: Friction,
    /// How contacts with planes are resolved.
    pub collision: CollisionMode,
    /// Shape-matching stiffness per cell (0 = off).
    pub shape_matching: f64,
    /// Springs yield past a strain, so dents stay.
    pub plasticity: Option<Plasticity>,
    /// The longest sub-step.
    pub max_step: f64,
    /// A fixed sub-step count per frame instead of automatic sub-stepping.
    pub substeps: Option<usize>,
    /// When an object among several sleeps.
    pub sleep: Sleep,
}

impl SimConfig {
    /// Checks every number, naming the config's field (source `simulation`; a scene file
    /// calls it `simulation.FIELD`).
    pub fn validate(&self) -> Result<()> {
        check_positive("mass", self.mass)?;
        check_positive("max_step", self.max_step)?;
        for (name, value) in [
            ("ks", self.ks),
            ("kd", self.kd),
            ("damping", self.damping),
            ("shape_matching", self.shape_matching),
        ] {
            if !value.is_finite() || value < 0.0 {
                return Err(Error::field(
                    "simulation",
                    name,
                    format!("{value} must be finite and not negative"),
                ));
            }
        }
        if !self.gravity.is_finite() {
            return Err(Error::field("simulation", "gravity", "must be finite"));
        }
        if let Some(p) = self.plasticity
            && !(p.yield_strain.is_finite()
                && p.yield_strain >= 0.0
                && p.creep.is_finite()
                && p.creep >= 0.0)
        {
            return Err(Error::field(
                "simulation",
                "plasticity",
                "yield_strain and creep must be finite and not negative",
            ));
        }
        let sleep = self.sleep;
        if !(sleep.speed.is_finite() && sleep.speed >= 0.0 && sleep.after.is_finite())
            || sleep.after <= 0.0
        {
            return Err(Error::field(
                "simulation",
                "sleep",
                "speed must be finite and not negative, after finite and positive",
            ));
        }
        if self.substeps == Some(0) {
            return Err(Error::field("simulation", "substeps", "must be at least 1"));
        }
        if self.substeps.is_some_and(|n| n > MAX_SUBSTEPS_PER_FRAME) {
            return Err(Error::field(
                "simulation",
                "substeps",
                format!("must be at most {MAX_SUBSTEPS_PER_FRAME}"),
            ));
        }
        if 1.0 / self.max_step > MAX_STEPS_PER_SECOND {
            return Err(Error::field(
                "simulation",
                "max_step",
                format!(
                    "{} s is shorter than the shortest step crusher takes ({} s)",
                    self.max_step,
                    1.0 / MAX_STEPS_PER_SECOND
                ),
            ));
        }
        Ok(())
    }
}

impl Default for SimConfig {
    /// The demo's constants with a stable integrator.
    fn default() -> Self {
        Self {
            integrator: Integrator::SymplecticEuler,
            topology: Topology::Full,
            ks: 80.0,
            kd: 0.9,
            mass: 0.34,
            gravity: DVec3::new(0.0, -16.0, 0.0),
            damping: 0.5,
            friction: Friction::Contact,
            collision: CollisionMode::Project,
            shape_matching: 0.0,
            plasticity: None,
            max_step: 0.01,
            substeps: None,
            sleep: Sleep::default(),
        }
    }
}

pub(super) fn check_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::field(
            "simulation",
            field,
            format!("{value} must be a positive number"),
        ))
    }
}
