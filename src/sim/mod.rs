//! The mass-spring lattice: CVs as point masses joined by damped springs, with gravity, global
//! damping, friction, collisions, scripted interaction, optional shape matching (volume),
//! plasticity and active springs (muscles). Domain code, in f64, single-threaded and with a
//! fixed order of operations, so a run is bit-identical every time.
//!
//! Time advances in sub-steps no longer than 0.9 of the estimated stability bound (see
//! [`integrate`]) and no longer than `max_step`. A non-finite or runaway state is reported as
//! [`Error::Diverged`] and never reaches the palette.

pub mod collide;
pub mod integrate;
pub mod shape;
pub mod springs;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::ffd::{Lattice, Palette};
use crate::{Error, Result};
pub use collide::{Anvil, Meteor, MeteorState, Plane};
use integrate::Forces;
pub use integrate::{Integrator, State};
pub use springs::{Spring, Topology};

/// Friction models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Friction {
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
    pub yield_strain: f64,
    pub creep: f64,
}

/// Everything about the simulation that is not scripted.
/// The shortest sub-step is 1 / this many seconds; a stiffer lattice is refused.
pub const MAX_STEPS_PER_SECOND: f64 = 1e6;
/// The most fixed sub-steps per frame a scene may ask for.
pub const MAX_SUBSTEPS_PER_FRAME: usize = 100_000;
/// The longest single `advance_to` span (a day of simulated time).
pub const MAX_ADVANCE_SECONDS: f64 = 86_400.0;

#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    pub integrator: Integrator,
    pub topology: Topology,
    pub ks: f64,
    pub kd: f64,
    /// Mass of every CV.
    pub mass: f64,
    pub gravity: DVec3,
    /// Global damping: force −damping·v on every CV.
    pub damping: f64,
    pub friction: Friction,
    pub collision: CollisionMode,
    /// Shape-matching stiffness per cell (0 = off).
    pub shape_matching: f64,
    pub plasticity: Option<Plasticity>,
    /// The longest sub-step.
    pub max_step: f64,
    /// A fixed sub-step count per frame instead of automatic sub-stepping.
    pub substeps: Option<usize>,
}

impl SimConfig {
    /// Checks every number, naming the scene field.
    pub fn validate(&self) -> Result<()> {
        check_positive("simulation.mass", self.mass)?;
        check_positive("simulation.max_step", self.max_step)?;
        for (name, value) in [
            ("simulation.ks", self.ks),
            ("simulation.kd", self.kd),
            ("simulation.damping", self.damping),
            ("simulation.shape_matching", self.shape_matching),
        ] {
            if !value.is_finite() || value < 0.0 {
                return Err(Error::field(
                    "scene",
                    name,
                    format!("{value} must be finite and not negative"),
                ));
            }
        }
        if !self.gravity.is_finite() {
            return Err(Error::field(
                "scene",
                "simulation.gravity",
                "must be finite",
            ));
        }
        if let Some(p) = self.plasticity
            && !(p.yield_strain.is_finite()
                && p.yield_strain >= 0.0
                && p.creep.is_finite()
                && p.creep >= 0.0)
        {
            return Err(Error::field(
                "scene",
                "simulation.plasticity",
                "yield_strain and creep must be finite and not negative",
            ));
        }
        if self.substeps == Some(0) {
            return Err(Error::field(
                "scene",
                "simulation.substeps",
                "must be at least 1",
            ));
        }
        if self.substeps.is_some_and(|n| n > MAX_SUBSTEPS_PER_FRAME) {
            return Err(Error::field(
                "scene",
                "simulation.substeps",
                format!("must be at most {MAX_SUBSTEPS_PER_FRAME}"),
            ));
        }
        if 1.0 / self.max_step > MAX_STEPS_PER_SECOND {
            return Err(Error::field(
                "scene",
                "simulation.max_step",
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
        }
    }
}

/// Some CVs pulled by zero-length springs towards targets that move along a path, as the demo's
/// mouse drag does (offsets from each CV's position when the drag starts, linear between keys).
#[derive(Debug, Clone, PartialEq)]
pub struct Drag {
    pub cvs: Vec<usize>,
    pub ks: f64,
    /// (time, offset) keys, increasing in time.
    pub keys: Vec<(f64, DVec3)>,
    anchors: Option<Vec<DVec3>>,
}

impl Drag {
    pub fn new(cvs: Vec<usize>, ks: f64, keys: Vec<(f64, DVec3)>) -> Self {
        Self {
            cvs,
            ks,
            keys,
            anchors: None,
        }
    }

    fn offset(&self, t: f64) -> Option<DVec3> {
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
    pub time: f64,
    pub cvs: Vec<usize>,
    pub velocity: DVec3,
}

/// CVs held in place from `from` until `until` (forever when `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Pin {
    pub cvs: Vec<usize>,
    pub from: f64,
    pub until: Option<f64>,
}

/// Active springs: their rest length is rest·(1 + amplitude·drive(t)).
#[derive(Debug, Clone, PartialEq)]
pub struct Muscle {
    pub pairs: Vec<(usize, usize)>,
    pub amplitude: f64,
    pub drive: MuscleDrive,
    pub ks: f64,
    pub kd: f64,
}

/// What a muscle's activation follows over time.
#[derive(Debug, Clone, PartialEq)]
pub enum MuscleDrive {
    /// sin(2π·frequency·t + phase).
    Sine { frequency: f64, phase: f64 },
    /// Piecewise linear between (time, activation) keys in time order, held outside them
    /// (a skeleton's bend sampled over the animation, say).
    Keys(Vec<(f64, f64)>),
}

impl MuscleDrive {
    /// The activation at time `t`.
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
    pub rest: Vec<DVec3>,
    /// `cv_count` weights per proxy.
    pub weights: Vec<f64>,
}

/// Everything scripted or placed in the world.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct World {
    pub planes: Vec<Plane>,
    pub meteors: Vec<Meteor>,
    pub anvils: Vec<Anvil>,
    pub drags: Vec<Drag>,
    pub impulses: Vec<Impulse>,
    pub pins: Vec<Pin>,
    pub muscles: Vec<Muscle>,
    pub proxies: Option<Proxies>,
    /// Restitution of CV contacts with meteors and the anvil.
    pub object_restitution: f64,
}

/// Counters of what happened, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimStats {
    pub steps: u64,
    pub contacts: u64,
    /// Steps the demo's collision mode halved.
    pub halvings: u64,
}

/// The running simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub lattice: Lattice,
    pub config: SimConfig,
    pub world: World,
    pub state: State,
    pub time: f64,
    pub stats: SimStats,
    rest: Vec<DVec3>,
    inverse_mass: Vec<f64>,
    springs: Vec<Spring>,
    /// For each muscle, the indices of its springs in `springs`.
    muscle_springs: Vec<Vec<usize>>,
    shape: Option<shape::ShapeMatching>,
    meteors: Vec<MeteorState>,
    impulses_applied: usize,
    stable_step: f64,
}

impl Simulation {
    /// A lattice at rest, ready to run.
    pub fn new(lattice: &Lattice, config: SimConfig, mut world: World) -> Result<Self> {
        config.validate()?;
        let rest = lattice.rest_positions();
        let n = rest.len();
        let check_cvs = |what: &str, cvs: &[usize]| -> Result<()> {
            match cvs.iter().find(|&&c| c >= n) {
                Some(c) => Err(Error::field(
                    "scene",
                    what,
                    format!("CV {c} does not exist (the lattice has {n})"),
                )),
                None => Ok(()),
            }
        };
        for drag in &world.drags {
            check_cvs("events.drag.cvs", &drag.cvs)?;
        }
        for impulse in &world.impulses {
            check_cvs("events.impulse.cvs", &impulse.cvs)?;
        }
        for pin in &world.pins {
            check_cvs("events.pin.cvs", &pin.cvs)?;
        }
        for meteor in &world.meteors {
            if !(meteor.radius > 0.0
                && meteor.mass > 0.0
                && meteor.start.is_finite()
                && meteor.velocity.is_finite())
            {
                return Err(Error::field(
                    "scene",
                    "events.meteor",
                    "needs a positive radius and mass and finite motion",
                ));
            }
        }
        let mut springs = springs::build(lattice, config.topology, &rest, config.ks, config.kd)?;
        let mut muscle_springs = Vec::new();
        for muscle in &world.muscles {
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
            // |amplitude| < 1 keeps every rest length positive for activations in -1..=1.
            let finite_non_negative = |value: f64| value.is_finite() && value >= 0.0;
            let valid = muscle.amplitude.is_finite()
                && muscle.amplitude.abs() < 1.0
                && finite_non_negative(muscle.ks)
                && finite_non_negative(muscle.kd)
                && drive_ok;
            if !valid {
                return Err(Error::field(
                    "scene",
                    "muscle",
                    "amplitude must be within -1..1 (exclusive), ks and kd finite and not negative, and the drive finite",
                ));
            }
            let mut indices = Vec::new();
            for &(a, b) in &muscle.pairs {
                check_cvs("muscles.pairs", &[a, b])?;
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
            impulses_applied: 0,
            stable_step: 0.0,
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
                "scene",
                "simulation.ks",
                format!(
                    "the lattice is too stiff for its mass: its stable step is {:.2e} s, more than {MAX_STEPS_PER_SECOND:.0} sub-steps per simulated second; lower ks, kd or shape_matching, or raise mass",
                    simulation.stable_step
                ),
            ));
        }
        Ok(simulation)
    }

    /// The springs (muscles last).
    pub fn springs(&self) -> &[Spring] {
        &self.springs
    }

    /// CV positions now.
    pub fn positions(&self) -> &[DVec3] {
        &self.state.x
    }

    /// The translation-only palette that puts the lattice's CVs where the simulation has them.
    pub fn palette(&self) -> Result<Palette> {
        Palette::from_positions(&self.lattice, &self.state.x)
    }

    /// Every meteor's state (inactive ones have not been thrown yet).
    pub fn meteors(&self) -> &[MeteorState] {
        &self.meteors
    }

    /// The largest stable sub-step estimated for this lattice and integrator.
    pub fn stable_step(&self) -> f64 {
        self.stable_step
    }

    /// Kinetic plus elastic energy (gravity excluded).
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
        if !span.is_finite() || span > MAX_ADVANCE_SECONDS {
            return Err(Error::Invalid(format!(
                "cannot advance the simulation by {span} s at once (at most {MAX_ADVANCE_SECONDS} s)"
            )));
        }
        let count = match self.config.substeps {
            Some(n) => n.max(1),
            None => {
                let by_stability = (span / (0.9 * self.stable_step)).ceil();
                let by_limit = (span / self.config.max_step).ceil();
                by_stability.max(by_limit).max(1.0) as usize
            }
        };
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
        for (state, meteor) in self.meteors.iter_mut().zip(&self.world.meteors) {
            if !state.active && meteor.spawn_time <= self.time {
                state.active = true;
            }
        }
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

    fn pinned(&self, t: f64) -> Vec<usize> {
        self.world
            .pins
            .iter()
            .filter(|p| t >= p.from && p.until.is_none_or(|u| t < u))
            .flat_map(|p| p.cvs.iter().copied())
            .collect()
    }

    fn integrate(&self, h: f64) -> State {
        let pinned = self.pinned(self.time);
        let mut inverse_mass = self.inverse_mass.clone();
        for &c in &pinned {
            inverse_mass[c] = 0.0;
        }
        let mut next = integrate::step(
            self.config.integrator,
            &ForceField { sim: self },
            &inverse_mass,
            &self.state,
            self.time,
            h,
        );
        for &c in &pinned {
            next.x[c] = self.state.x[c];
            next.v[c] = DVec3::ZERO;
        }
        next
    }

    fn step_project(&mut self, h: f64) -> Result<()> {
        self.begin_step();
        self.state = self.integrate(h);
        self.step_meteors(h);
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

    fn max_penetration(&self, state: &State) -> f64 {
        let mut worst = 0.0f64;
        for &x in &state.x {
            for plane in &self.world.planes {
                worst = worst.max(-plane.distance(x));
            }
        }
        worst
    }

    fn resolve_planes_project(&mut self) {
        let contact_friction = self.config.friction == Friction::Contact;
        for i in 0..self.state.x.len() {
            for plane in &self.world.planes {
                let distance = plane.distance(self.state.x[i]);
                if distance < 0.0 {
                    self.state.x[i] -= plane.normal * distance;
                    let friction = if contact_friction {
                        plane.friction
                    } else {
                        0.0
                    };
                    self.state.v[i] = collide::respond(
                        self.state.v[i],
                        plane.normal,
                        DVec3::ZERO,
                        plane.restitution,
                        friction,
                    );
                    self.stats.contacts += 1;
                }
            }
        }
    }

    /// Meteors fly under gravity, bounce off the planes and off each other.
    fn step_meteors(&mut self, h: f64) {
        let gravity = self.config.gravity;
        for (state, meteor) in self.meteors.iter_mut().zip(&self.world.meteors) {
            if !state.active {
                continue;
            }
            state.velocity += gravity * h;
            state.position += state.velocity * h;
            for plane in &self.world.planes {
                let distance = plane.distance(state.position) - meteor.radius;
                if distance < 0.0 {
                    state.position -= plane.normal * distance;
                    state.velocity = collide::respond(
                        state.velocity,
                        plane.normal,
                        DVec3::ZERO,
                        meteor.restitution,
                        plane.friction,
                    );
                }
            }
        }
        let count = self.meteors.len();
        for a in 0..count {
            for b in a + 1..count {
                let (ma, mb) = (&self.world.meteors[a], &self.world.meteors[b]);
                if !(self.meteors[a].active && self.meteors[b].active) {
                    continue;
                }
                let d = self.meteors[b].position - self.meteors[a].position;
                let distance = d.length();
                let reach = ma.radius + mb.radius;
                if distance >= reach {
                    continue;
                }
                let n = if distance > 1e-12 {
                    d / distance
                } else {
                    DVec3::Y
                };
                let (wa, wb) = (1.0 / ma.mass, 1.0 / mb.mass);
                let depth = reach - distance;
                self.meteors[a].position -= n * (depth * wa / (wa + wb));
                self.meteors[b].position += n * (depth * wb / (wa + wb));
                let vn = (self.meteors[b].velocity - self.meteors[a].velocity).dot(n);
                if vn < 0.0 {
                    let impulse = -(1.0 + ma.restitution.min(mb.restitution)) * vn / (wa + wb);
                    self.meteors[a].velocity -= n * (impulse * wa);
                    self.meteors[b].velocity += n * (impulse * wb);
                }
            }
        }
    }

    fn resolve_objects(&mut self) {
        let e = self.world.object_restitution;
        for (state, meteor) in self.meteors.iter_mut().zip(&self.world.meteors) {
            if !state.active {
                continue;
            }
            let meteor_inverse_mass = 1.0 / meteor.mass;
            for i in 0..self.state.x.len() {
                let w = self.inverse_mass[i];
                let d = self.state.x[i] - state.position;
                let distance = d.length();
                if distance >= meteor.radius || w == 0.0 {
                    continue;
                }
                let n = if distance > 1e-12 {
                    d / distance
                } else {
                    DVec3::Y
                };
                // Separate in proportion to the inverse masses, then exchange momentum.
                let depth = meteor.radius - distance;
                let total = w + meteor_inverse_mass;
                self.state.x[i] += n * (depth * w / total);
                state.position -= n * (depth * meteor_inverse_mass / total);
                let vn = (self.state.v[i] - state.velocity).dot(n);
                if vn < 0.0 {
                    let impulse = -(1.0 + e.min(meteor.restitution)) * vn / total;
                    self.state.v[i] += n * (impulse * w);
                    state.velocity -= n * (impulse * meteor_inverse_mass);
                }
                self.stats.contacts += 1;
            }
        }
        for anvil in &self.world.anvils {
            let (center, velocity) = anvil.motion(self.time);
            for i in 0..self.state.x.len() {
                if let Some(n) =
                    collide::out_of_falling_box(&mut self.state.x[i], center, anvil.half_extent)
                {
                    self.state.v[i] = collide::respond(
                        self.state.v[i],
                        n,
                        velocity,
                        e.min(anvil.restitution),
                        0.0,
                    );
                    self.stats.contacts += 1;
                }
            }
        }
    }

    /// Pushes mesh proxy points out of the planes, meteors and anvils by moving the CVs that
    /// carry them: a correction δ at a proxy with weights wᵢ moves CV i by (wᵢ/mᵢ)·δ/W, with
    /// W = Σ wⱼ²/mⱼ, which moves the proxy by exactly δ (impulses likewise). Meteors take their
    /// share of both in proportion to their inverse mass.
    fn resolve_proxies(&mut self) {
        let Some(proxies) = self.world.proxies.take() else {
            return;
        };
        let n = self.rest.len();
        let e = self.world.object_restitution;
        for (p, weights) in proxies.rest.iter().zip(proxies.weights.chunks_exact(n)) {
            let stiffness: f64 = weights
                .iter()
                .zip(&self.inverse_mass)
                .map(|(w, m)| w * w * m)
                .sum();
            if stiffness < 1e-12 {
                continue;
            }
            let proxy = |x: &[DVec3], v: &[DVec3]| {
                let mut position = *p;
                let mut velocity = DVec3::ZERO;
                for (i, &w) in weights.iter().enumerate() {
                    position += (x[i] - self.rest[i]) * w;
                    velocity += v[i] * w;
                }
                (position, velocity)
            };
            // Each contact: (normal, depth, surface velocity, restitution, the meteor's index).
            let (position, _) = proxy(&self.state.x, &self.state.v);
            let mut contacts: Vec<(DVec3, f64, DVec3, f64, Option<usize>)> = Vec::new();
            for plane in &self.world.planes {
                let distance = plane.distance(position);
                if distance < 0.0 {
                    contacts.push((
                        plane.normal,
                        -distance,
                        DVec3::ZERO,
                        plane.restitution,
                        None,
                    ));
                }
            }
            for (m, (state, meteor)) in self.meteors.iter().zip(&self.world.meteors).enumerate() {
                let d = position - state.position;
                if state.active && d.length() < meteor.radius {
                    let normal = d.normalize_or(DVec3::Y);
                    contacts.push((
                        normal,
                        meteor.radius - d.length(),
                        state.velocity,
                        e.min(meteor.restitution),
                        Some(m),
                    ));
                }
            }
            for anvil in &self.world.anvils {
                let (center, velocity) = anvil.motion(self.time);
                let mut moved = position;
                if let Some(normal) =
                    collide::out_of_falling_box(&mut moved, center, anvil.half_extent)
                {
                    contacts.push((
                        normal,
                        (moved - position).length(),
                        velocity,
                        e.min(anvil.restitution),
                        None,
                    ));
                }
            }
            for (normal, depth, surface_velocity, restitution, meteor) in contacts {
                let meteor_inverse_mass = meteor.map_or(0.0, |m| 1.0 / self.world.meteors[m].mass);
                let share = stiffness / (stiffness + meteor_inverse_mass);
                let (_, velocity) = proxy(&self.state.x, &self.state.v);
                let surface_velocity =
                    meteor.map_or(surface_velocity, |m| self.meteors[m].velocity);
                let vn = (velocity - surface_velocity).dot(normal).min(0.0);
                let impulse = -(1.0 + restitution) * vn / (stiffness + meteor_inverse_mass);
                for (i, &w) in weights.iter().enumerate() {
                    let k = w * self.inverse_mass[i];
                    self.state.x[i] += normal * (depth * share * k / stiffness);
                    self.state.v[i] += normal * (impulse * k);
                }
                if let Some(m) = meteor {
                    self.meteors[m].position -= normal * (depth * (1.0 - share));
                    self.meteors[m].velocity -= normal * (impulse * meteor_inverse_mass);
                }
                self.stats.contacts += 1;
            }
        }
        self.world.proxies = Some(proxies);
    }

    fn yield_springs(&mut self, h: f64) {
        let Some(plasticity) = self.config.plasticity else {
            return;
        };
        let creep = (plasticity.creep * h).clamp(0.0, 1.0);
        for spring in &mut self.springs {
            let length = (self.state.x[spring.a] - self.state.x[spring.b]).length();
            let strain = (length - spring.rest) / spring.rest.max(1e-12);
            if strain.abs() > plasticity.yield_strain {
                let target = length - strain.signum() * plasticity.yield_strain * spring.rest;
                spring.rest += (target - spring.rest) * creep;
                spring.rest = spring
                    .rest
                    .clamp(0.2 * spring.original_rest, 5.0 * spring.original_rest);
            }
        }
    }

    fn check(&self) -> Result<()> {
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

    /// The stability bound of the fastest linearised mode (see [`integrate`]).
    fn estimate_stable_step(&self) -> f64 {
        let n = self.rest.len();
        let mass = self.config.mass;
        let shape_cells = self
            .shape
            .as_ref()
            .map(|s| s.cells().to_vec())
            .unwrap_or_default();
        let stiffness = |v: &[DVec3], out: &mut [DVec3], use_damping: bool| {
            out.iter_mut().for_each(|o| *o = DVec3::ZERO);
            for s in &self.springs {
                let d = (self.rest[s.a] - self.rest[s.b]).normalize_or_zero();
                let k = if use_damping { s.kd } else { s.ks };
                let f = d * (k * d.dot(v[s.a] - v[s.b]));
                out[s.a] += f;
                out[s.b] -= f;
            }
            if !use_damping {
                for cell in &shape_cells {
                    let mean = cell.iter().fold(DVec3::ZERO, |a, &c| a + v[c]) / 8.0;
                    for &c in cell {
                        out[c] += (v[c] - mean) * self.config.shape_matching;
                    }
                }
                for drag in &self.world.drags {
                    for &c in &drag.cvs {
                        out[c] += v[c] * drag.ks;
                    }
                }
            }
        };
        // Power iteration from a fixed, non-symmetric start.
        let mut v: Vec<DVec3> = (0..n)
            .map(|i| {
                DVec3::new(
                    (i as f64 * 0.7).sin(),
                    (i as f64 * 1.3).cos(),
                    (i as f64 * 2.1).sin() + 0.1,
                )
            })
            .collect();
        let mut kv = vec![DVec3::ZERO; n];
        let mut lambda = 0.0;
        for _ in 0..200 {
            stiffness(&v, &mut kv, false);
            let norm = kv.iter().map(|x| x.length_squared()).sum::<f64>().sqrt();
            if norm < 1e-300 {
                break;
            }
            let vv: f64 = v.iter().map(|x| x.length_squared()).sum();
            lambda = v.iter().zip(&kv).map(|(a, b)| a.dot(*b)).sum::<f64>() / vv;
            for (x, y) in v.iter_mut().zip(&kv) {
                *x = *y / norm;
            }
        }
        let omega = (lambda / mass).max(0.0).sqrt();
        stiffness(&v, &mut kv, true);
        let vv: f64 = v.iter().map(|x| x.length_squared()).sum();
        let spring_damping =
            v.iter().zip(&kv).map(|(a, b)| a.dot(*b)).sum::<f64>() / vv.max(1e-300);
        let c = (spring_damping + self.config.damping) / mass;
        integrate::stable_step(self.config.integrator, omega, c)
    }
}

fn check_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::field(
            "scene",
            field,
            format!("{value} must be a positive number"),
        ))
    }
}

/// The forces of the simulation at a trial state.
struct ForceField<'a> {
    sim: &'a Simulation,
}

impl Forces for ForceField<'_> {
    fn forces(&self, t: f64, x: &[DVec3], v: &[DVec3], out: &mut [DVec3]) {
        let sim = self.sim;
        let config = &sim.config;
        let mass = config.mass;
        for (f, vi) in out.iter_mut().zip(v) {
            *f = config.gravity * mass - *vi * config.damping;
        }
        for s in &sim.springs {
            let f = s.force(x[s.a], x[s.b], v[s.a], v[s.b]);
            out[s.a] += f;
            out[s.b] -= f;
        }
        if config.friction == Friction::Lander {
            let normal_force = mass * config.gravity.y;
            for (f, vi) in out.iter_mut().zip(v) {
                let tangential = DVec3::new(vi.x, 0.0, vi.z);
                let speed2 = tangential.length_squared();
                if speed2 < 1e-24 {
                    continue;
                }
                let direction = tangential / speed2.sqrt();
                *f += if speed2 > 0.03 {
                    direction * (normal_force * 0.05)
                } else {
                    direction * (normal_force * 0.2 * (speed2 / 0.03))
                };
            }
        }
        for drag in &sim.world.drags {
            let (Some(offset), Some(anchors)) = (drag.offset(t), drag.anchors.as_ref()) else {
                continue;
            };
            for (&c, anchor) in drag.cvs.iter().zip(anchors) {
                out[c] -= (x[c] - (*anchor + offset)) * drag.ks;
            }
        }
        if let Some(shape) = &sim.shape {
            shape.add_forces(x, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free_config(integrator: Integrator) -> SimConfig {
        SimConfig {
            integrator,
            gravity: DVec3::ZERO,
            damping: 0.0,
            friction: Friction::None,
            ..SimConfig::default()
        }
    }

    fn kicked(config: SimConfig) -> Simulation {
        let lattice = Lattice::lander();
        let world = World {
            impulses: vec![Impulse {
                time: 0.0,
                cvs: vec![0, 5, 21, 63],
                velocity: DVec3::new(3.0, -2.0, 1.0),
            }],
            ..World::default()
        };
        Simulation::new(&lattice, config, world).unwrap()
    }

    #[test]
    fn momentum_is_conserved_without_external_forces() {
        for integrator in [
            Integrator::SymplecticEuler,
            Integrator::Verlet,
            Integrator::Rk4,
        ] {
            let mut sim = kicked(SimConfig {
                kd: 0.0,
                ..free_config(integrator)
            });
            sim.advance_to(1e-9).unwrap();
            let before = sim.momentum();
            sim.advance_to(2.0).unwrap();
            let after = sim.momentum();
            assert!(
                (before - after).length() < 1e-9 * before.length().max(1.0),
                "{integrator:?}: {before} -> {after}"
            );
        }
    }

    #[test]
    fn energy_decays_with_damping() {
        let mut sim = kicked(SimConfig {
            shape_matching: 0.0,
            ..free_config(Integrator::SymplecticEuler)
        });
        sim.advance_to(1e-9).unwrap();
        let start = sim.energy();
        let mut previous = start;
        for frame in 1..=20 {
            sim.advance_to(frame as f64 * 0.25).unwrap();
            let energy = sim.energy();
            assert!(
                energy <= previous * 1.05 + 1e-9,
                "energy rose at frame {frame}: {previous} -> {energy}"
            );
            previous = energy;
        }
        assert!(previous < 0.2 * start, "energy {start} -> {previous}");
    }

    #[test]
    fn stable_below_the_bound_and_divergence_detected_above_it() {
        for integrator in [
            Integrator::SymplecticEuler,
            Integrator::Verlet,
            Integrator::Rk4,
            Integrator::ExplicitEuler,
            Integrator::Midpoint,
        ] {
            let probe = kicked(SimConfig {
                integrator,
                ..SimConfig::default()
            });
            let bound = probe.stable_step();
            assert!(bound > 0.0, "{integrator:?}");
            let run = |factor: f64| {
                let mut sim = kicked(SimConfig {
                    integrator,
                    gravity: DVec3::ZERO,
                    substeps: Some(1),
                    ..SimConfig::default()
                });
                let h = bound * factor;
                (1..=3000).try_for_each(|i| sim.advance_to(i as f64 * h))
            };
            assert!(
                run(0.9).is_ok(),
                "{integrator:?} diverged at 0.9x its bound {bound}"
            );
            let error = run(1.6).expect_err("beyond the bound the run must diverge");
            assert!(matches!(error, Error::Diverged(_)), "{error}");
        }
    }

    #[test]
    fn absurd_stiffness_and_time_spans_are_refused_not_run() {
        let lattice = Lattice::lander();
        let stiff = SimConfig {
            ks: 1e15,
            ..SimConfig::default()
        };
        let Err(error) = Simulation::new(&lattice, stiff, World::default()) else {
            panic!("a lattice needing billions of sub-steps is refused");
        };
        assert!(error.to_string().contains("simulation.ks"), "{error}");
        let tiny_step = SimConfig {
            max_step: 1e-12,
            ..SimConfig::default()
        };
        let error = tiny_step
            .validate()
            .expect_err("a 1e-12 s max_step is refused");
        assert!(error.to_string().contains("simulation.max_step"), "{error}");
        let many = SimConfig {
            substeps: Some(usize::MAX),
            ..SimConfig::default()
        };
        assert!(many.validate().is_err());
        let mut sim = kicked(SimConfig::default());
        assert!(sim.advance_to(1e12).is_err());
        assert!(sim.advance_to(f64::NAN).is_err());
        assert!(sim.advance_to(f64::INFINITY).is_err());
    }

    #[test]
    fn no_cv_below_the_floor_after_contacts() {
        let lattice = Lattice::lander();
        for collision in [CollisionMode::Project, CollisionMode::Lander] {
            let config = SimConfig {
                collision,
                integrator: Integrator::SymplecticEuler,
                ..SimConfig::default()
            };
            let world = World {
                planes: collide::world_planes(15.0, 0.6, 0.3),
                ..World::default()
            };
            let mut sim = Simulation::new(&lattice, config, world).unwrap();
            let mut lowest = f64::INFINITY;
            for frame in 1..=120 {
                sim.advance_to(frame as f64 / 30.0).unwrap();
                for x in sim.positions() {
                    lowest = lowest.min(x.y);
                    assert!(
                        x.y >= -7.5 - 1e-9,
                        "{collision:?}: CV below the floor at {x}"
                    );
                }
            }
            assert!(
                lowest < -7.4,
                "{collision:?}: the lattice reached the floor ({lowest})"
            );
            assert!(sim.stats.contacts > 0);
        }
    }

    #[test]
    fn runs_are_bit_identical() {
        let run = || {
            let lattice = Lattice::lander();
            let world = World {
                planes: collide::world_planes(15.0, 0.6, 0.3),
                ..World::default()
            };
            let mut sim = Simulation::new(
                &lattice,
                SimConfig {
                    shape_matching: 20.0,
                    ..SimConfig::default()
                },
                world,
            )
            .unwrap();
            sim.advance_to(3.0).unwrap();
            sim.state.clone()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn shape_matching_keeps_a_dropped_lattice_from_collapsing() {
        let lattice = Lattice::lander();
        // Mean signed cell volume relative to rest: a sheared or flattened cell loses it.
        let volume_ratio = |shape_matching: f64| {
            let config = SimConfig {
                topology: Topology::Structural,
                shape_matching,
                ..SimConfig::default()
            };
            let world = World {
                planes: collide::world_planes(15.0, 0.2, 0.5),
                impulses: vec![Impulse {
                    time: 0.0,
                    cvs: Vec::new(),
                    velocity: DVec3::new(4.0, 0.0, 2.0),
                }],
                ..World::default()
            };
            let mut sim = Simulation::new(&lattice, config, world).unwrap();
            sim.advance_to(4.0).unwrap();
            let x = sim.positions();
            let cell_volume = |x: &[DVec3], i: usize, j: usize, k: usize| {
                let p = |di, dj, dk| x[lattice.index(i + di, j + dj, k + dk)];
                (p(1, 0, 0) - p(0, 0, 0))
                    .dot((p(0, 1, 0) - p(0, 0, 0)).cross(p(0, 0, 1) - p(0, 0, 0)))
            };
            let rest = lattice.rest_positions();
            let mut ratio = 0.0;
            for k in 0..3 {
                for j in 0..3 {
                    for i in 0..3 {
                        ratio += cell_volume(x, i, j, k) / cell_volume(&rest, i, j, k);
                    }
                }
            }
            ratio / 27.0
        };
        let collapsed = volume_ratio(0.0);
        let kept = volume_ratio(60.0);
        assert!(
            kept > 0.8,
            "with shape matching the box keeps {kept:.2} of its volume"
        );
        assert!(
            kept > collapsed + 0.1,
            "shape matching helps: {collapsed:.2} -> {kept:.2}"
        );
    }

    #[test]
    fn plasticity_keeps_a_dent() {
        let lattice = Lattice::lander();
        let dent = |plasticity: Option<Plasticity>| {
            let top: Vec<usize> = (0..64).filter(|&i| lattice.ijk(i)[1] == 3).collect();
            let bottom: Vec<usize> = (0..64).filter(|&i| lattice.ijk(i)[1] == 0).collect();
            // Press the top layer down against a pinned bottom, then let go at 1 s.
            let world = World {
                drags: vec![Drag::new(
                    top.clone(),
                    60.0,
                    vec![
                        (0.0, DVec3::ZERO),
                        (0.5, DVec3::new(0.0, -1.5, 0.0)),
                        (1.0, DVec3::new(0.0, -1.5, 0.0)),
                    ],
                )],
                pins: vec![Pin {
                    cvs: bottom,
                    from: 0.0,
                    until: None,
                }],
                ..World::default()
            };
            let config = SimConfig {
                gravity: DVec3::ZERO,
                plasticity,
                ..SimConfig::default()
            };
            let mut sim = Simulation::new(&lattice, config, world).unwrap();
            sim.advance_to(4.0).unwrap();
            let mean_top =
                top.iter().map(|&i| sim.positions()[i].y).sum::<f64>() / top.len() as f64;
            let mean_bottom = (0..64)
                .filter(|&i| lattice.ijk(i)[1] == 0)
                .map(|i| sim.positions()[i].y)
                .sum::<f64>()
                / 16.0;
            mean_top - mean_bottom
        };
        let elastic = dent(None);
        let plastic = dent(Some(Plasticity {
            yield_strain: 0.05,
            creep: 5.0,
        }));
        assert!(
            (elastic - 4.2).abs() < 0.3,
            "an elastic lattice springs back: height {elastic}"
        );
        assert!(
            plastic < elastic - 0.4,
            "a plastic one keeps its dent: {plastic} vs {elastic}"
        );
    }

    #[test]
    fn muscles_move_the_lattice() {
        let lattice = Lattice::lander();
        let world = World {
            muscles: vec![Muscle {
                pairs: vec![(lattice.index(0, 1, 1), lattice.index(3, 1, 1))],
                amplitude: 0.3,
                drive: MuscleDrive::Sine {
                    frequency: 1.0,
                    phase: 0.0,
                },
                ks: 200.0,
                kd: 1.0,
            }],
            ..World::default()
        };
        let config = SimConfig {
            gravity: DVec3::ZERO,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(&lattice, config, world).unwrap();
        sim.advance_to(0.25).unwrap();
        let width =
            sim.positions()[lattice.index(3, 1, 1)].x - sim.positions()[lattice.index(0, 1, 1)].x;
        assert!(width > 6.2, "the muscle lengthened: {width}");
    }
}
