//! Many lattices in one world: each object's [`Simulation`] with its own springs and constants,
//! stepped together in shared sub-steps, and the objects' shells ([`Shell`]: spheres on each
//! mesh, carried by its CVs) kept apart.
//!
//! Contact model: sphere against sphere, resolved as the meteors' contacts with mesh proxies
//! are. A correction δ at a sphere with weights wᵢ moves CV i by (wᵢ/mᵢ)·δ/W, W = Σ wⱼ²/mⱼ, which
//! moves the sphere by exactly δ; two spheres in contact share the separation in proportion to
//! their W (the lighter side moves more) and exchange an impulse along the normal with the
//! smaller restitution, and Coulomb friction on the tangential part. Spheres rather than the
//! deformed triangles because a sphere's position is one weighted sum of CVs, so the contact
//! acts on the lattice exactly where it is, and it costs the same however the lattice bends.
//!
//! Objects that lie still fall asleep ([`super::sleep`]): they are not stepped until something
//! disturbs them, an awake object meets a sleeping one as immovable unless it strikes it hard
//! enough to wake it, and two sleeping objects skip their contacts.
//!
//! Invariants: one object alone steps exactly as [`Simulation::advance_to`] does (bit for bit,
//! and never sleeps); with several, every object takes the same sub-steps (the most any of
//! them needs), each object's own step runs on its own thread (rayon) and touches only its
//! state, and contacts are found by a broad phase (boxes swept along x) and resolved in a fixed
//! order, as sleep and waking are decided, so a run is bit-identical whatever the thread count.
//! The scene's meteors are one set: each object steps its own copy (a sleeping object's copy
//! flies on), and after every sub-step the copies are merged (`share_meteors`).

use std::time::{Duration, Instant};

use glam::DVec3;
use rayon::prelude::*;

use super::Simulation;
use super::sleep::{SleepState, Touching};
use super::world::Shell;
use crate::{Error, Result};

/// The fraction of the spheres' reach they may overlap by before their positions are corrected.
const CONTACT_SLOP: f64 = 0.05;

/// What the contacts between objects cost and did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodiesStats {
    /// Pairs of objects whose boxes overlapped in a sub-step, summed over sub-steps.
    pub pairs: u64,
    /// Sphere contacts resolved.
    pub contacts: u64,
    /// Time spent finding and resolving them.
    pub contact_time: Duration,
    /// Times an object fell asleep.
    pub sleeps: u64,
    /// Times a sleeping object was woken.
    pub wakes: u64,
}

/// The objects of one world.
#[derive(Debug, Clone)]
pub struct Bodies {
    /// One simulation per object, in the scene's order.
    pub bodies: Vec<Simulation>,
    /// Simulated seconds so far.
    pub time: f64,
    /// What the contacts between objects did.
    pub stats: BodiesStats,
    /// Each object's sleep, in the objects' order.
    sleep: Vec<SleepState>,
}

/// One object's shell where the CVs have it now.
struct PlacedShell {
    centers: Vec<DVec3>,
    min: DVec3,
    max: DVec3,
}

impl Bodies {
    /// The objects `bodies`, each at rest. Refuses an empty list.
    pub fn new(bodies: Vec<Simulation>) -> Result<Self> {
        if bodies.is_empty() {
            return Err(Error::Invalid("a world needs at least one object".into()));
        }
        let sleep = bodies.iter().map(SleepState::new).collect();
        Ok(Self {
            bodies,
            time: 0.0,
            stats: BodiesStats::default(),
            sleep,
        })
    }

    /// The first object's simulation.
    #[must_use]
    pub fn first(&self) -> &Simulation {
        &self.bodies[0]
    }

    /// Whether object `index` sleeps now.
    #[must_use]
    pub fn asleep(&self, index: usize) -> bool {
        self.sleep.get(index).is_some_and(SleepState::asleep)
    }

    /// The first object's simulation, to change what acts on it.
    pub fn first_mut(&mut self) -> &mut Simulation {
        &mut self.bodies[0]
    }

    /// Advances every object to `t` in shared sub-steps, keeping their shells apart.
    pub fn advance_to(&mut self, t: f64) -> Result<()> {
        if let [only] = self.bodies.as_mut_slice() {
            only.advance_to(t)?;
            self.time = only.time;
            return Ok(());
        }
        let span = t - self.time;
        if span <= 0.0 {
            return Ok(());
        }
        super::check_span(span)?;
        let count = self
            .bodies
            .iter()
            .map(|b| b.substeps_for(span))
            .max()
            .unwrap_or(1);
        let h = span / count as f64;
        for step in 0..count {
            let start = self.time + h * step as f64;
            self.stats.wakes +=
                super::sleep::wake_disturbed(&self.bodies, &mut self.sleep, start, h);
            let results: Vec<Result<()>> = self
                .bodies
                .par_iter_mut()
                .zip(&self.sleep)
                .map(|(body, sleep)| {
                    if sleep.asleep() {
                        body.step_asleep(h);
                        Ok(())
                    } else {
                        body.step_project(h)
                    }
                })
                .collect();
            results.into_iter().collect::<Result<()>>()?;
            self.share_meteors();
            let started = Instant::now();
            let touching = self.resolve_contacts(h, start);
            // A contact may push an object into the floor: the planes are met again.
            for (body, sleep) in self.bodies.iter_mut().zip(&self.sleep) {
                if !sleep.asleep() {
                    body.resolve_planes_project();
                }
            }
            self.stats.contact_time += started.elapsed();
            for body in &self.bodies {
                body.check()?;
            }
            self.stats.sleeps +=
                super::sleep::settle(&mut self.bodies, &mut self.sleep, &touching, start + h);
        }
        self.time = t;
        for body in &mut self.bodies {
            body.time = t;
        }
        Ok(())
    }

    /// Makes the scene's meteors one set again after a sub-step. Every object holds a copy of
    /// them; each copy flew alike (the same meteors, gravity and planes: the scene checks that
    /// every object shares its gravity) and was then moved by that object's own contacts. The
    /// meteors take the flight plus every object's change, added in object order (so a meteor
    /// between two cars feels both), and every copy becomes that.
    fn share_meteors(&mut self) {
        let Some(first) = self.bodies.first() else {
            return;
        };
        let mut shared = first.meteors_flown.clone();
        for (m, state) in shared.iter_mut().enumerate() {
            let flown = *state;
            for body in &self.bodies {
                let moved = body.meteors[m];
                state.position += moved.position - flown.position;
                state.velocity += moved.velocity - flown.velocity;
            }
        }
        for body in &mut self.bodies {
            body.meteors.clone_from(&shared);
        }
    }

    /// Finds the pairs of objects whose shells' boxes overlap (sweeping the boxes along x) and
    /// resolves their sphere contacts, pair by pair in index order; a sleeping object is
    /// immovable unless struck faster than its wake speed, which wakes it (at `start`, the
    /// sub-step's beginning). Returns the pairs of objects whose spheres touched.
    fn resolve_contacts(&mut self, h: f64, start: f64) -> Touching {
        let placed: Vec<Option<PlacedShell>> = self.bodies.par_iter().map(placed_shell).collect();
        let mut order: Vec<usize> = (0..placed.len()).filter(|&i| placed[i].is_some()).collect();
        order.sort_by(|&a, &b| {
            let (pa, pb) = (placed[a].as_ref(), placed[b].as_ref());
            let key = |p: Option<&PlacedShell>| p.map_or(0.0, |p| p.min.x);
            key(pa).total_cmp(&key(pb)).then(a.cmp(&b))
        });
        let mut pairs = Vec::new();
        for (n, &a) in order.iter().enumerate() {
            let Some(sa) = &placed[a] else { continue };
            for &b in &order[n + 1..] {
                let Some(sb) = &placed[b] else { continue };
                if sb.min.x > sa.max.x {
                    break;
                }
                let both_asleep = self.sleep[a].asleep() && self.sleep[b].asleep();
                if !both_asleep && sa.min.cmple(sb.max).all() && sb.min.cmple(sa.max).all() {
                    pairs.push((a.min(b), a.max(b)));
                }
            }
        }
        pairs.sort_unstable();
        self.stats.pairs += pairs.len() as u64;
        let mut touching = Touching::default();
        for (a, b) in pairs {
            let (Some(sa), Some(sb)) = (&placed[a], &placed[b]) else {
                continue;
            };
            let reach = self.bodies[a]
                .world
                .shell
                .as_ref()
                .map_or(0.0, |s| s.radius)
                + self.bodies[b]
                    .world
                    .shell
                    .as_ref()
                    .map_or(0.0, |s| s.radius);
            // Candidates from the sub-step's start, with a margin: each contact moves the CVs,
            // so the spheres are read again when it is resolved.
            let margin = reach * 1.5;
            let near = |c: &DVec3, other: &PlacedShell| {
                c.cmpge(other.min - DVec3::splat(margin)).all()
                    && c.cmple(other.max + DVec3::splat(margin)).all()
            };
            let from_a: Vec<usize> = (0..sa.centers.len())
                .filter(|&i| near(&sa.centers[i], sb))
                .collect();
            let from_b: Vec<usize> = (0..sb.centers.len())
                .filter(|&j| near(&sb.centers[j], sa))
                .collect();
            let mut candidates = Vec::new();
            for &i in &from_a {
                for &j in &from_b {
                    if sa.centers[i].distance_squared(sb.centers[j]) < margin * margin {
                        candidates.push((i, j));
                    }
                }
            }
            let (left, right) = self.bodies.split_at_mut(b);
            let (body_a, body_b) = (&mut left[a], &mut right[0]);
            let wake_speed = [&*body_a, &*body_b].map(super::sleep::wake_speed);
            let mut touched = false;
            for (i, j) in candidates {
                let frozen = [self.sleep[a].asleep(), self.sleep[b].asleep()];
                let mut outcome = resolve_pair(body_a, i, body_b, j, reach, h, frozen, wake_speed);
                if outcome == Contact::Wakes {
                    for (side, body) in [(a, &*body_a), (b, &*body_b)] {
                        if self.sleep[side].asleep() {
                            self.sleep[side].wake(body, start);
                            self.stats.wakes += 1;
                        }
                    }
                    outcome = resolve_pair(body_a, i, body_b, j, reach, h, [false; 2], wake_speed);
                }
                if outcome == Contact::Resolved {
                    self.stats.contacts += 1;
                    touched = true;
                }
            }
            if touched {
                touching.push((a, b));
            }
        }
        touching
    }

    /// Every object's shell sphere centres where the CVs have them now (empty for an object
    /// without a shell).
    #[must_use]
    pub fn shell_centers(&self) -> Vec<Vec<DVec3>> {
        self.bodies
            .iter()
            .map(|b| placed_shell(b).map_or_else(Vec::new, |p| p.centers))
            .collect()
    }
}

/// An object's shell where its CVs have it, with its box grown by the radius.
fn placed_shell(body: &Simulation) -> Option<PlacedShell> {
    let shell = body.world.shell.as_ref()?;
    if shell.rest.is_empty() {
        return None;
    }
    let centers: Vec<DVec3> = (0..shell.rest.len())
        .map(|i| sphere_center(body, shell, i))
        .collect();
    let (min, max) = centers.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), c| (lo.min(*c), hi.max(*c)),
    );
    let r = DVec3::splat(shell.radius);
    Some(PlacedShell {
        centers,
        min: min - r,
        max: max + r,
    })
}

/// Sphere `i`'s centre: its rest point carried by the CVs' displacements.
fn sphere_center(body: &Simulation, shell: &Shell, i: usize) -> DVec3 {
    let n = body.rest.len();
    let weights = &shell.weights[i * n..(i + 1) * n];
    let mut p = shell.rest[i];
    for (k, &w) in weights.iter().enumerate() {
        p += (body.state.x[k] - body.rest[k]) * w;
    }
    p
}

/// Sphere `i`'s velocity and W = Σ wₖ²/mₖ (how freely the CVs let it move).
fn sphere_motion(body: &Simulation, shell: &Shell, i: usize) -> (DVec3, f64) {
    let n = body.rest.len();
    let weights = &shell.weights[i * n..(i + 1) * n];
    let mut v = DVec3::ZERO;
    let mut freedom = 0.0;
    for (k, &w) in weights.iter().enumerate() {
        v += body.state.v[k] * w;
        freedom += w * w * body.inverse_mass[k];
    }
    (v, freedom)
}

/// Moves sphere `i` by `delta` and changes its velocity by `dv`, through its CVs.
fn push_sphere(body: &mut Simulation, i: usize, freedom: f64, delta: DVec3, dv: DVec3) {
    let Some(shell) = body.world.shell.take() else {
        return;
    };
    let n = body.rest.len();
    for (k, &w) in shell.weights[i * n..(i + 1) * n].iter().enumerate() {
        let share = w * body.inverse_mass[k] / freedom;
        body.state.x[k] += delta * share;
        body.state.v[k] += dv * share;
    }
    body.world.shell = Some(shell);
}

/// What a sphere contact came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Contact {
    /// The spheres do not overlap (or neither side can move).
    Apart,
    /// They did, and were pushed apart.
    Resolved,
    /// A frozen (sleeping) side is struck faster than its wake speed: nothing was moved.
    Wakes,
}

/// Resolves the contact of sphere `i` of `a` with sphere `j` of `b` if they overlap (centres
/// closer than `reach`) after a sub-step of `h` seconds. A `frozen` side (asleep) does not
/// move and the other takes the whole correction, unless the spheres close faster than that
/// side's `wake_speed`.
#[allow(clippy::too_many_arguments)]
fn resolve_pair(
    a: &mut Simulation,
    i: usize,
    b: &mut Simulation,
    j: usize,
    reach: f64,
    h: f64,
    frozen: [bool; 2],
    wake_speed: [f64; 2],
) -> Contact {
    let (Some(shell_a), Some(shell_b)) = (a.world.shell.as_ref(), b.world.shell.as_ref()) else {
        return Contact::Apart;
    };
    let (pa, pb) = (sphere_center(a, shell_a, i), sphere_center(b, shell_b, j));
    let d = pa - pb;
    let distance = d.length();
    if distance >= reach {
        return Contact::Apart;
    }
    let (va, wa) = sphere_motion(a, shell_a, i);
    let (vb, wb) = sphere_motion(b, shell_b, j);
    // Coincident centres: push along y, as the meteors' contacts do.
    let normal = if distance > 1e-12 {
        d / distance
    } else {
        DVec3::Y
    };
    let relative = va - vb;
    let closing = -relative.dot(normal);
    if (frozen[0] && closing > wake_speed[0]) || (frozen[1] && closing > wake_speed[1]) {
        return Contact::Wakes;
    }
    let wa = if frozen[0] { 0.0 } else { wa };
    let wb = if frozen[1] { 0.0 } else { wb };
    let total = wa + wb;
    if total < 1e-12 {
        return Contact::Apart;
    }
    let restitution = shell_a.restitution.min(shell_b.restitution);
    let friction = shell_a.friction.min(shell_b.friction);
    // Overlap within the slop is left alone: correcting every sliver of it makes a resting
    // pile buzz (the springs throw back each push).
    let depth = (reach - distance - CONTACT_SLOP * reach).max(0.0);
    let vn = relative.dot(normal).min(0.0);
    // Velocity changes of the spheres, per unit of W (an impulse J changes sphere a's
    // velocity by J·Wa).
    let normal_impulse = -(1.0 + restitution) * vn / total;
    let tangential = relative - normal * relative.dot(normal);
    let slip = tangential.length();
    // Coulomb's bound counts the push out of the overlap too: in a resting contact that push,
    // not the velocity, carries the load (an impulse of depth/h per unit of W).
    let pressing = normal_impulse + depth / (h * total);
    let friction_impulse = if slip > 1e-12 {
        (slip / total).min(friction * pressing)
    } else {
        0.0
    };
    let mut impulse = normal * normal_impulse;
    if friction_impulse > 0.0 {
        impulse -= tangential / slip * friction_impulse;
    }
    // Static friction at the position level too: the sub-step's slip (h·v_t) is taken back
    // within the same cone, so a resting pile does not creep.
    let slip_back = if slip > 1e-12 {
        -tangential / slip * (slip * h).min(friction * depth)
    } else {
        DVec3::ZERO
    };
    let correction = normal * depth + slip_back;
    if !frozen[0] {
        push_sphere(a, i, wa, correction * (wa / total), impulse * wa);
    }
    if !frozen[1] {
        push_sphere(b, j, wb, -correction * (wb / total), -impulse * wb);
    }
    Contact::Resolved
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::ffd::{Lattice, LatticeBox, OutsidePolicy};
    use crate::sim::collide::world_planes;
    use crate::sim::{Friction, SimConfig, Topology, World};

    /// A 4×4×4 lattice (a unit cube scaled by `size`) at `center`, with a shell on its faces.
    pub(in crate::sim) fn cube(center: DVec3, size: f64, config: &SimConfig) -> Simulation {
        let half = DVec3::splat(size / 2.0);
        let lattice = Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(center - half, center + half),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        let mut rest = Vec::new();
        let steps = 6;
        for a in 0..=steps {
            for b in 0..=steps {
                let (u, v) = (a as f64 / steps as f64, b as f64 / steps as f64);
                for face in 0..6 {
                    let axis = face / 2;
                    let mut p = [u, v, v];
                    p[axis] = (face % 2) as f64;
                    p[(axis + 1) % 3] = u;
                    p[(axis + 2) % 3] = v;
                    rest.push(center - half + DVec3::from(p) * size);
                }
            }
        }
        let mut weights = vec![0.0; rest.len() * 64];
        for (p, w) in rest.iter().zip(weights.chunks_exact_mut(64)) {
            lattice.weights(*p, w);
        }
        let world = World {
            planes: world_planes(40.0, 0.0, 0.6),
            shell: Some(Shell {
                rest,
                weights,
                radius: size / steps as f64 * 0.75,
                restitution: 0.0,
                friction: 0.5,
            }),
            ..World::default()
        };
        Simulation::new(&lattice, config.clone(), world).unwrap()
    }

    pub(in crate::sim) fn config() -> SimConfig {
        SimConfig {
            topology: Topology::Full,
            ks: 150.0,
            kd: 1.5,
            mass: 0.3,
            gravity: DVec3::new(0.0, -16.0, 0.0),
            damping: 0.8,
            friction: Friction::Contact,
            shape_matching: 8.0,
            max_step: 0.005,
            ..SimConfig::default()
        }
    }

    pub(in crate::sim) fn lowest(sim: &Simulation) -> f64 {
        sim.positions()
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min)
    }

    pub(in crate::sim) fn highest(sim: &Simulation) -> f64 {
        sim.positions()
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    pub(in crate::sim) fn stack() -> Bodies {
        let floor = -20.0;
        Bodies::new(vec![
            cube(DVec3::new(0.0, floor + 1.0, 0.0), 2.0, &config()),
            cube(DVec3::new(0.3, floor + 4.0, 0.2), 2.0, &config()),
        ])
        .unwrap()
    }

    #[test]
    fn one_object_steps_as_its_simulation_does() {
        let alone = cube(DVec3::new(0.0, 0.0, 0.0), 2.0, &config());
        let mut single = alone.clone();
        let mut bodies = Bodies::new(vec![alone]).unwrap();
        for frame in 1..=30 {
            let t = frame as f64 / 30.0;
            single.advance_to(t).unwrap();
            bodies.advance_to(t).unwrap();
        }
        assert_eq!(single.positions(), bodies.first().positions());
    }

    #[test]
    fn a_cube_dropped_on_a_cube_comes_to_rest_on_it_with_their_shells_apart() {
        let mut bodies = stack();
        let positions = |b: &Bodies| -> Vec<DVec3> {
            b.bodies
                .iter()
                .flat_map(|s| s.positions().to_vec())
                .collect()
        };
        let mut before = positions(&bodies);
        let mut fastest = 0.0f64;
        for frame in 1..=150 {
            bodies.advance_to(frame as f64 / 30.0).unwrap();
            let now = positions(&bodies);
            if frame > 120 {
                // How fast the CVs really move (their velocity just after a contact is not
                // motion: it is what the next step's forces take back).
                let moved = now.iter().zip(&before).map(|(a, b)| a.distance(*b));
                fastest = fastest.max(moved.fold(0.0, f64::max) * 30.0);
            }
            before = now;
        }
        let (bottom, top) = (&bodies.bodies[0], &bodies.bodies[1]);
        // The top cube rests on the bottom one: its lowest CV above the bottom's highest by
        // about the spheres' reach (the CVs are the boxes' corners; the spheres on the faces).
        let gap = lowest(top) - highest(bottom);
        assert!(gap > 0.0 && gap < 0.6, "gap {gap}");
        // Settled: the CVs of 2-unit cubes move less than 2% of a unit per second.
        assert!(fastest < 0.02, "still moving at {fastest} per second");
        assert!(bodies.stats.contacts > 0 && bodies.stats.pairs > 0);
        // No shell sphere of one is inside a sphere of the other by more than 10% of the reach.
        let centers = bodies.shell_centers();
        let reach = 2.0 * (2.0 / 6.0 * 0.75);
        let closest = centers[0]
            .iter()
            .flat_map(|a| centers[1].iter().map(move |b| a.distance(*b)))
            .fold(f64::INFINITY, f64::min);
        assert!(closest > 0.9 * reach, "closest {closest} of reach {reach}");
    }

    #[test]
    fn stepping_is_the_same_on_any_number_of_threads() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut bodies = stack();
                for frame in 1..=40 {
                    bodies.advance_to(frame as f64 / 30.0).unwrap();
                }
                bodies
                    .bodies
                    .iter()
                    .flat_map(|b| b.positions().to_vec())
                    .collect::<Vec<_>>()
            })
        };
        assert_eq!(run(1), run(2));
        assert_eq!(run(1), run(4));
    }
}
