//! Forces: the field the integrators sample at trial states (gravity, damping, springs,
//! friction, drags, hand grabs, muscles, shape matching), and plastic yield of the springs.

use glam::DVec3;

use super::integrate::{self, Forces, State};
use super::{Friction, Simulation};

impl Simulation {
    /// One integrator step of `h` seconds from the current state, pinned CVs held still.
    pub(super) fn integrate(&self, h: f64) -> State {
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

    pub(super) fn yield_springs(&mut self, h: f64) {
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
        for grab in &sim.grabs {
            out[grab.cv] -= (x[grab.cv] - grab.target) * grab.ks;
        }
        if let Some(shape) = &sim.shape {
            shape.add_forces(x, out);
        }
    }
}
