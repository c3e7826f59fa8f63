//! Sleep for the objects of a world of several ([`super::Bodies`]): an object whose CVs have all
//! stayed within a small ball for a while is frozen until something disturbs it, so a settled
//! pile lies still instead of creeping and buzzing under the springs' and contacts' residue, and
//! costs nothing to step.
//!
//! The rule ([`super::Sleep`]): an object falls asleep once every CV has stayed within
//! `speed × after` lattice diagonals of where it was `after` seconds before (the clock restarts
//! whenever one strays further). Asleep, it is not stepped, its velocities are zero, and the
//! other objects meet it as immovable. It wakes when another object's sphere strikes one of its
//! own faster than `WAKE_FACTOR` (4) × its sleep speed, when an object it touched as it fell
//! asleep (what it rests on, or what rests on it) moves away from where it was then by more
//! than that radius, when a hand grab holds one of its CVs, a drag or impulse of its own is due
//! or a pin of its own lets go, or when a moving anvil or a meteor comes near its box. So a pile sleeps object by
//! object as each comes to rest, and nothing is left hanging where its support slid away.
//!
//! Invariants: every decision is made from the state alone, in object order, so sleep keeps a
//! run bit-identical whatever the thread count; an object asleep does not move at all (its
//! positions stay bit for bit); an object with muscles never sleeps (they move it by design).

use glam::DVec3;

use super::Simulation;

/// The pairs of objects (lower index first) whose spheres touched in a sub-step.
pub type Touching = Vec<(usize, usize)>;

/// A sleeping object is woken when struck this many times faster than its sleep speed.
const WAKE_FACTOR: f64 = 4.0;

/// Room around a sleeping object's box, in lattice diagonals, inside which a moving anvil or a
/// meteor wakes it.
const WAKE_MARGIN: f64 = 0.05;

/// How far `body`'s CVs may stray while it stays calm: `speed × after` lattice diagonals.
fn calm_radius(body: &Simulation) -> f64 {
    let sleep = body.config.sleep;
    sleep.speed * sleep.after * body.lattice.diagonal()
}

/// How fast another object's sphere must close on one of `body`'s to wake it.
#[must_use]
pub fn wake_speed(body: &Simulation) -> f64 {
    WAKE_FACTOR * body.config.sleep.speed * body.lattice.diagonal()
}

/// One object's sleep: how long it has been calm, and whether it sleeps.
#[derive(Debug, Clone)]
pub struct SleepState {
    /// Where the CVs were when the calm began.
    anchor: Vec<DVec3>,
    /// When the calm began.
    since: f64,
    /// Frozen.
    asleep: bool,
    /// The CVs' box while asleep (where the weights are positive, as Bézier and B-spline ones
    /// are, the mesh lies within it; `WAKE_MARGIN` gives room for the others).
    min: DVec3,
    max: DVec3,
    /// The objects it touched as it fell asleep, with their CVs then.
    touched: Vec<(usize, Vec<DVec3>)>,
}

impl SleepState {
    /// An object awake, its calm beginning at `body`'s time.
    #[must_use]
    pub fn new(body: &Simulation) -> Self {
        Self {
            anchor: body.state.x.clone(),
            since: body.time,
            asleep: false,
            min: DVec3::ZERO,
            max: DVec3::ZERO,
            touched: Vec::new(),
        }
    }

    /// Whether the object sleeps.
    #[must_use]
    pub fn asleep(&self) -> bool {
        self.asleep
    }

    /// After a sub-step of an awake object ending at `t`: restarts the calm when a CV strayed
    /// from its anchor. Returns whether the object is calm (and may sleep).
    fn observe(&mut self, body: &Simulation, t: f64) -> bool {
        let sleep = body.config.sleep;
        if sleep.speed <= 0.0 || !body.world.muscles.is_empty() {
            return false;
        }
        let radius = calm_radius(body);
        let strayed = body
            .state
            .x
            .iter()
            .zip(&self.anchor)
            .any(|(x, anchor)| x.distance_squared(*anchor) > radius * radius);
        if strayed {
            self.anchor.clone_from(&body.state.x);
            self.since = t;
            return false;
        }
        t - self.since >= sleep.after
    }

    /// Freezes the object where it lies, remembering the objects it touches (`touched`).
    fn fall_asleep(&mut self, body: &mut Simulation, touched: Vec<(usize, Vec<DVec3>)>) {
        self.asleep = true;
        self.touched = touched;
        body.state.v.fill(DVec3::ZERO);
        (self.min, self.max) = body.state.x.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), x| (lo.min(*x), hi.max(*x)),
        );
    }

    /// Wakes the object at `t`: its calm begins again where it lies.
    pub fn wake(&mut self, body: &Simulation, t: f64) {
        self.asleep = false;
        self.touched.clear();
        self.anchor.clone_from(&body.state.x);
        self.since = t;
    }

    /// Whether anything but another object's strike disturbs a sleeping object during the
    /// sub-step of `h` seconds from `t` (`bodies` are every object, this one among them).
    fn disturbed(&self, body: &Simulation, bodies: &[Simulation], t: f64, h: f64) -> bool {
        let radius = calm_radius(body);
        let moved_away = self.touched.iter().any(|(other, then)| {
            bodies[*other]
                .state
                .x
                .iter()
                .zip(then)
                .any(|(x, was)| x.distance_squared(*was) > radius * radius)
        });
        if moved_away {
            return true;
        }
        if !body.grabs.is_empty() {
            return true;
        }
        let world = &body.world;
        let impulse_due = world.impulses[body.impulses_applied..]
            .first()
            .is_some_and(|impulse| impulse.time <= t + h);
        let dragged = world
            .drags
            .iter()
            .any(|d| d.offset(t).is_some() || d.offset(t + h).is_some());
        // A pin let go of during the sub-step: what it held may fall.
        let released = world
            .pins
            .iter()
            .any(|p| p.until.is_some_and(|until| t < until && until <= t + h));
        if impulse_due || dragged || released {
            return true;
        }
        let margin = WAKE_MARGIN * body.lattice.diagonal();
        let near = |center: DVec3, reach: DVec3| {
            let reach = reach + DVec3::splat(margin);
            (center - reach).cmple(self.max).all() && self.min.cmple(center + reach).all()
        };
        let anvil_near = world.anvils.iter().any(|anvil| {
            let (center, velocity) = anvil.motion(t);
            let (_, later) = anvil.motion(t + h);
            let moving = velocity != DVec3::ZERO || later != DVec3::ZERO;
            let fall = DVec3::splat(velocity.length().max(later.length()) * h);
            moving && near(center, anvil.half_extent + fall)
        });
        let meteor_near = body
            .meteors
            .iter()
            .zip(&world.meteors)
            .any(|(state, meteor)| {
                let flying = state.active || meteor.spawn_time <= t + h;
                let (position, velocity) = if state.active {
                    (state.position, state.velocity)
                } else {
                    (meteor.start, meteor.velocity)
                };
                let reach =
                    meteor.radius + (velocity.length() + body.config.gravity.length() * h) * h;
                flying && near(position, DVec3::splat(reach))
            });
        anvil_near || meteor_near
    }
}

/// Before a sub-step of `h` seconds from `t`: wakes every sleeping object something disturbs
/// (the module doc says what does), in object order. Returns how many woke.
pub fn wake_disturbed(bodies: &[Simulation], sleep: &mut [SleepState], t: f64, h: f64) -> u64 {
    let mut woke = 0;
    for (i, body) in bodies.iter().enumerate() {
        if sleep[i].asleep && sleep[i].disturbed(body, bodies, t, h) {
            sleep[i].wake(body, t);
            woke += 1;
        }
    }
    woke
}

/// After a sub-step ending at `t`: observes every awake object's calm and puts each calm one to
/// sleep, with the objects `touching` says it touched. Returns how many fell asleep.
pub fn settle(
    bodies: &mut [Simulation],
    sleep: &mut [SleepState],
    touching: &Touching,
    t: f64,
) -> u64 {
    let mut fell = 0;
    for i in 0..bodies.len() {
        if sleep[i].asleep || !sleep[i].observe(&bodies[i], t) {
            continue;
        }
        let touched = touching
            .iter()
            .filter_map(|&(a, b)| match (a == i, b == i) {
                (true, _) => Some(b),
                (_, true) => Some(a),
                _ => None,
            })
            .map(|other| (other, bodies[other].state.x.clone()))
            .collect();
        sleep[i].fall_asleep(&mut bodies[i], touched);
        fell += 1;
    }
    fell
}

#[cfg(test)]
mod tests;
