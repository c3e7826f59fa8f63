//! The mass-spring lattice: CVs as point masses joined by damped springs, with gravity, global
//! damping, friction, collisions, scripted interaction, optional shape matching (volume),
//! plasticity and active springs (muscles). Domain code, in f64, single-threaded and with a
//! fixed order of operations, so a run is bit-identical every time.
//!
//! Time advances in sub-steps no longer than 0.9 of the estimated stability bound (see
//! [`integrate`]) and no longer than `max_step`. A non-finite or runaway state is reported as
//! [`Error::Diverged`] and never reaches the palette.

//!
//! - [`config`]: the simulation's constants ([`SimConfig`]) and their checks;
//! - [`world`]: what the lattice meets and what is done to it (planes, drags, impulses, pins,
//!   meteors, anvils, muscles, proxies);
//! - this module: the running [`Simulation`] and its step loop;
//! - [`bodies`]: many simulations in one world, stepped together, and the contacts between
//!   their shells; [`sleep`]: objects among several frozen once they lie still;
//! - [`contacts`]: collisions of CVs and mesh proxies with planes, meteors and anvils;
//! - [`forces`]: the force field the integrators sample, and plastic yield;
//! - [`stability`]: the largest stable sub-step of the linearised lattice;
//! - [`integrate`], [`springs`], [`shape`], [`collide`]: integrators, spring topologies, shape
//!   matching and contact geometry.

pub mod bodies;
pub mod collide;
pub mod config;
pub mod contacts;
pub mod forces;
pub mod integrate;
pub mod shape;
pub mod sleep;
pub mod springs;
pub mod stability;
pub mod world;

use glam::DVec3;

use crate::ffd::{Lattice, Palette};
use crate::{Error, Result};
pub use bodies::{Bodies, BodiesStats};
pub use collide::{Anvil, Meteor, MeteorState, Plane};
pub use config::{
    CollisionMode, Friction, MAX_ADVANCE_SECONDS, MAX_STEPS_PER_SECOND, MAX_SUBSTEPS_PER_FRAME,
    Plasticity, SimConfig, Sleep,
};
pub use integrate::{Integrator, State};
pub use springs::{Spring, Topology};
pub use world::{Drag, Impulse, Muscle, MuscleDrive, Pin, Proxies, Shell, World};

/// Refuses a positive `span` that is not finite or longer than one advance may be.
fn check_span(span: f64) -> Result<()> {
    if !span.is_finite() || span > MAX_ADVANCE_SECONDS {
        return Err(Error::Invalid(format!(
            "cannot advance the simulation by {span} s at once (at most {MAX_ADVANCE_SECONDS} s)"
        )));
    }
    Ok(())
}

/// Counters of what happened, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimStats {
    /// Sub-steps taken.
    pub steps: u64,
    /// Contacts resolved.
    pub contacts: u64,
    /// Steps the demo's collision mode halved.
    pub halvings: u64,
}

/// The running simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The lattice whose CVs are simulated.
    pub lattice: Lattice,
    /// The constants.
    pub config: SimConfig,
    /// What the lattice meets.
    pub world: World,
    /// Positions and velocities of the CVs.
    pub state: State,
    /// Simulated seconds so far.
    pub time: f64,
    /// What happened.
    pub stats: SimStats,
    pub(super) rest: Vec<DVec3>,
    pub(super) inverse_mass: Vec<f64>,
    pub(super) springs: Vec<Spring>,
    /// For each muscle, the indices of its springs in `springs`.
    pub(super) muscle_springs: Vec<Vec<usize>>,
    pub(super) shape: Option<shape::ShapeMatching>,
    pub(super) meteors: Vec<MeteorState>,
    /// The meteors after this step's flight, before this object's contacts moved them: what
    /// [`Bodies`] adds every object's contacts to (a scene's meteors are shared by all).
    pub(super) meteors_flown: Vec<MeteorState>,
    pub(super) impulses_applied: usize,
    pub(super) stable_step: f64,
    /// CVs pulled by hand (the viewer's mouse drags), in the force field until released.
    pub(super) grabs: Vec<Grab>,
}

/// A CV pulled by hand toward a target by a zero-rest, undamped spring (Lander's mouse drag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grab {
    /// The CV pulled.
    pub cv: usize,
    /// Where it is pulled to.
    pub target: DVec3,
    /// The spring's stiffness.
    pub ks: f64,
}

impl Simulation {
    /// A lattice at rest, ready to run. The config and world are checked here with neutral
    /// errors (a scene file checks its own sections first, naming their fields, and then
    /// builds one of these to check what only the running lattice knows, like its stiffness).
    pub fn new(lattice: &Lattice, config: SimConfig, mut world: World) -> Result<Self> {
        config.validate()?;
        let rest = lattice.rest_positions();
        let n = rest.len();
        let check_cvs = |what: String, cvs: &[usize]| -> Result<()> {
            match cvs.iter().find(|&&c| c >= n) {
                Some(c) => Err(Error::Invalid(format!(
                    "{what}: CV {c} does not exist (the lattice has {n})"
                ))),
                None => Ok(()),
            }
        };
        for (i, drag) in world.drags.iter().enumerate() {
            check_cvs(format!("drag {i}"), &drag.cvs)?;
        }
        for (i, impulse) in world.impulses.iter().enumerate() {
            check_cvs(format!("impulse {i}"), &impulse.cvs)?;
        }
        for (i, pin) in world.pins.iter().enumerate() {
            check_cvs(format!("pin {i}"), &pin.cvs)?;
        }
        for (i, meteor) in world.meteors.iter().enumerate() {
            if !meteor.is_valid() {
                return Err(Error::Invalid(format!(
                    "meteor {i} needs a positive radius and mass and finite motion"
                )));
            }
        }
        let mut springs = springs::build(lattice, config.topology, &rest, config.ks, config.kd)?;
        let mut muscle_springs = Vec::new();
        for (m, muscle) in world.muscles.iter().enumerate() {
            let drive_ok = match &muscle.drive {
                MuscleDrive::Sine { frequency, phase } => {
                    frequency.is_finite() && *frequency >= 0.0 && phase.is_finite()
                }
                MuscleDrive::Keys(keys) => {
                    keys.windows(2).all(|w| w[1].0 > w[0].0)
                        && keys
                            .iter()
                            .all(|k| k.0.is_finite() && (-1.0..=1.0).contains(&k.1))
                }
            };
            if !(muscle.has_valid_strength() && drive_ok) {
                return Err(Error::Invalid(format!(
                    "muscle {m}: amplitude must be within -1..1 (exclusive), ks and kd finite and not negative, and the drive finite"
                )));
            }
            let mut indices = Vec::new();
            for &(a, b) in &muscle.pairs {
                check_cvs(format!("muscle {m}"), &[a, b])?;
                let rest_length = (rest[a] - rest[b]).length();
                springs.push(Spring {
                    a,
                    b,
                    rest: rest_length,
                    original_rest: rest_length,
                    ks: muscle.ks,
                    kd: muscle.kd,
                });
                indices.push(springs.len() - 1);
            }
            muscle_springs.push(indices);
        }
        world.impulses.sort_by(|a, b| a.time.total_cmp(&b.time));
        let shape = (config.shape_matching > 0.0)
            .then(|| shape::ShapeMatching::new(lattice, &rest, config.shape_matching));
        let mut simulation = Self {
            lattice: *lattice,
            state: State {
                x: rest.clone(),
                v: vec![DVec3::ZERO; n],
            },
            inverse_mass: vec![1.0 / config.mass; n],
            time: 0.0,
            stats: SimStats::default(),
            rest,
            springs,
            muscle_springs,
            shape,
            meteors: world
                .meteors
                .iter()
                .map(|m| MeteorState {
                    position: m.start,
                    velocity: m.velocity,
                    active: false,
                })
                .collect(),
            meteors_flown: Vec::new(),
            impulses_applied: 0,
            stable_step: 0.0,
            grabs: Vec::new(),
            config,
            world,
        };
        simulation.stable_step = simulation.estimate_stable_step();
        if simulation.stable_step <= 0.0 && simulation.config.substeps.is_none() {
            return Err(Error::Diverged(format!(
                "{} is unstable for this lattice at any step without more damping; use symplectic-euler, verlet or rk4",
                simulation.config.integrator.name()
            )));
        }
        // A lattice so stiff for its mass that it would need millions of sub-steps per second
        // would look frozen while the run never ends: refuse it instead.
        if simulation.config.substeps.is_none()
            && 1.0 / (0.9 * simulation.stable_step) > MAX_STEPS_PER_SECOND
        {
            return Err(Error::field(
                "simulation",
                "ks",
                format!(
                    "the lattice is too stiff for its mass: its stable step is {:.2e} s, more than {MAX_STEPS_PER_SECOND:.0} sub-steps per simulated second; lower ks, kd or shape_matching, or raise mass",
                    simulation.stable_step
                ),
            ));
        }
        Ok(simulation)
    }

    /// Replaces the CVs pulled by hand (an empty slice lets go of all). The grab springs are
    /// soft next to the lattice's own (the demo's 8.8 against 50), so the stable step holds.
    pub fn set_grabs(&mut self, grabs: &[Grab]) -> Result<()> {
        let n = self.state.x.len();
        if let Some(grab) = grabs
            .iter()
            .find(|g| g.cv >= n || !g.target.is_finite() || !(g.ks.is_finite() && g.ks >= 0.0))
        {
            return Err(Error::Invalid(format!(
                "grab of CV {}: the lattice has CVs 0 to {}, and the target and ks must be finite",
                grab.cv,
                n - 1
            )));
        }
        self.grabs = grabs.to_vec();
        Ok(())
    }

    /// The CVs pulled by hand now.
    #[must_use]
    pub fn grabs(&self) -> &[Grab] {
        &self.grabs
    }

    /// The springs (muscles last).
    #[must_use]
    pub fn springs(&self) -> &[Spring] {
        &self.springs
    }

    /// CV positions now.
    #[must_use]
    pub fn positions(&self) -> &[DVec3] {
        &self.state.x
    }

    /// The translation-only palette that puts the lattice's CVs where the simulation has them.
    pub fn palette(&self) -> Result<Palette> {
        Palette::from_positions(&self.lattice, &self.state.x)
    }

    /// Every meteor's state (inactive ones have not been thrown yet).
    #[must_use]
    pub fn meteors(&self) -> &[MeteorState] {
        &self.meteors
    }

    /// The largest stable sub-step estimated for this lattice and integrator.
    #[must_use]
    pub fn stable_step(&self) -> f64 {
        self.stable_step
    }

    /// Kinetic plus elastic energy (gravity excluded).
    #[must_use]
    pub fn energy(&self) -> f64 {
        let kinetic: f64 = self
            .state
            .v
            .iter()
            .zip(&self.inverse_mass)
            .filter(|(_, w)| **w > 0.0)
            .map(|(v, w)| 0.5 * v.length_squared() / w)
            .sum();
        let elastic: f64 = self
            .springs
            .iter()
            .map(|s| s.energy(self.state.x[s.a], self.state.x[s.b]))
            .sum();
        kinetic + elastic
    }

    /// Total momentum Σ m·v.
    #[must_use]
    pub fn momentum(&self) -> DVec3 {
        self.state
            .v
            .iter()
            .zip(&self.inverse_mass)
            .filter(|(_, w)| **w > 0.0)
            .fold(DVec3::ZERO, |s, (v, w)| s + *v / *w)
    }

    /// Advances to time `t` in sub-steps.
    pub fn advance_to(&mut self, t: f64) -> Result<()> {
        let span = t - self.time;
        if span <= 0.0 {
            return Ok(());
        }
        check_span(span)?;
        let count = self.substeps_for(span);
        let h = span / count as f64;
        for i in 0..count {
            let target = if i + 1 == count { t } else { self.time + h };
            match self.config.collision {
                CollisionMode::Project => self.step_project(target - self.time)?,
                CollisionMode::Lander => self.step_lander(target)?,
            }
        }
        self.time = t;
        Ok(())
    }

    /// The sub-steps this lattice needs to advance by `span` seconds.
    pub(super) fn substeps_for(&self, span: f64) -> usize {
        match self.config.substeps {
            Some(n) => n.max(1),
            None => {
                let by_stability = (span / (0.9 * self.stable_step)).ceil();
                let by_limit = (span / self.config.max_step).ceil();
                by_stability.max(by_limit).max(1.0) as usize
            }
        }
    }

    fn begin_step(&mut self) {
        // Impulses whose time has come.
        while self.impulses_applied < self.world.impulses.len()
            && self.world.impulses[self.impulses_applied].time <= self.time
        {
            let impulse = self.world.impulses[self.impulses_applied].clone();
            let all: Vec<usize>;
            let cvs = if impulse.cvs.is_empty() {
                all = (0..self.state.v.len()).collect();
                &all
            } else {
                &impulse.cvs
            };
            for &c in cvs {
                self.state.v[c] += impulse.velocity;
            }
            self.impulses_applied += 1;
        }
        self.activate_meteors();
        // Drags remember where their CVs were when they started.
        for drag in &mut self.world.drags {
            if drag.anchors.is_none() && drag.keys.first().is_some_and(|k| k.0 <= self.time) {
                drag.anchors = Some(drag.cvs.iter().map(|&c| self.state.x[c]).collect());
            }
        }
        // Muscles set their rest lengths for this step.
        for (muscle, indices) in self.world.muscles.iter().zip(&self.muscle_springs) {
            let factor = 1.0 + muscle.amplitude * muscle.drive.at(self.time);
            for &s in indices {
                self.springs[s].rest = self.springs[s].original_rest * factor;
            }
        }
        if let Some(shape) = self.shape.as_mut() {
            shape.update_rotations(&self.state.x);
        }
    }

    /// Meteors whose time has come start to fly.
    fn activate_meteors(&mut self) {
        for (state, meteor) in self.meteors.iter_mut().zip(&self.world.meteors) {
            if !state.active && meteor.spawn_time <= self.time {
                state.active = true;
            }
        }
    }

    /// A sub-step of `h` seconds of an object asleep among several ([`sleep`]): nothing of its
    /// own moves, while its copy of the scene's meteors flies on, so that the set every object
    /// shares stays whole.
    pub(super) fn step_asleep(&mut self, h: f64) {
        self.activate_meteors();
        self.step_meteors(h);
        self.meteors_flown.clone_from(&self.meteors);
        self.time += h;
    }

    fn pinned(&self, t: f64) -> Vec<usize> {
        self.world
            .pins
            .iter()
            .filter(|p| t >= p.from && p.until.is_none_or(|u| t < u))
            .flat_map(|p| p.cvs.iter().copied())
            .collect()
    }

    pub(super) fn step_project(&mut self, h: f64) -> Result<()> {
        self.begin_step();
        self.state = self.integrate(h);
        self.step_meteors(h);
        self.meteors_flown.clone_from(&self.meteors);
        self.time += h;
        self.resolve_objects();
        self.resolve_planes_project();
        self.resolve_proxies();
        self.yield_springs(h);
        self.stats.steps += 1;
        self.check()
    }

    /// The demo's step: halve while deep in a plane, then resolve contacts.
    fn step_lander(&mut self, target: f64) -> Result<()> {
        while self.time < target {
            self.begin_step();
            let mut h = target - self.time;
            let mut next = self.integrate(h);
            while self.max_penetration(&next) > 0.001 && h > 1e-7 {
                h *= 0.5;
                self.stats.halvings += 1;
                next = self.integrate(h);
            }
            self.state = next;
            self.step_meteors(h);
            self.time = if h == target - self.time {
                target
            } else {
                self.time + h
            };
            let kr = self.world.planes.first().map_or(0.6, |p| p.restitution);
            for _ in 0..500 {
                let mut any = false;
                for i in 0..self.state.x.len() {
                    for plane in &self.world.planes {
                        let distance = plane.distance(self.state.x[i]);
                        let vn = plane.normal.dot(self.state.v[i]);
                        if distance < 0.001 && vn < 0.0 {
                            let tangential = self.state.v[i] - plane.normal * vn;
                            self.state.v[i] = tangential - plane.normal * (kr * vn);
                            self.stats.contacts += 1;
                            any = true;
                        }
                    }
                }
                if !any {
                    break;
                }
            }
            // A step halved to its floor may leave a sliver inside: move it out.
            self.resolve_planes_project();
            self.resolve_objects();
            self.yield_springs(h);
            self.stats.steps += 1;
            self.check()?;
        }
        Ok(())
    }

    pub(super) fn check(&self) -> Result<()> {
        let limit = 1e4 * self.lattice.diagonal().max(1.0);
        for (i, (x, v)) in self.state.x.iter().zip(&self.state.v).enumerate() {
            if !x.is_finite() || !v.is_finite() || v.length() > limit {
                return Err(Error::Diverged(format!(
                    "CV {i} at t = {:.4} s after {} steps ({}, sub-step bound {:.3e} s): position {x}, velocity {v}",
                    self.time,
                    self.stats.steps,
                    self.config.integrator.name(),
                    self.stable_step
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
