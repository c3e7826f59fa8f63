//! Contacts: CVs and mesh proxy points pushed out of the planes, meteors and anvils, with
//! momentum exchanged with meteors; and the meteors' own flight.

use glam::DVec3;

use super::collide;
use super::integrate::State;
use super::{Friction, Simulation};

/// One contact of a mesh proxy point: where it is pushed and how it bounces.
struct Contact {
    /// Unit normal out of the obstacle.
    normal: DVec3,
    /// How far the proxy is inside.
    depth: f64,
    /// The obstacle's velocity (a meteor's is read again when the contact is resolved).
    surface_velocity: DVec3,
    restitution: f64,
    /// The meteor hit, which takes its share of the correction and the impulse.
    meteor: Option<usize>,
}

impl Simulation {
    pub(super) fn max_penetration(&self, state: &State) -> f64 {
        let mut worst = 0.0f64;
        for &x in &state.x {
            for plane in &self.world.planes {
                worst = worst.max(-plane.distance(x));
            }
        }
        worst
    }

    pub(super) fn resolve_planes_project(&mut self) {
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
    pub(super) fn step_meteors(&mut self, h: f64) {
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

    pub(super) fn resolve_objects(&mut self) {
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
    pub(super) fn resolve_proxies(&mut self) {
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
            let (position, _) = proxy(&self.state.x, &self.state.v);
            let mut contacts: Vec<Contact> = Vec::new();
            for plane in &self.world.planes {
                let distance = plane.distance(position);
                if distance < 0.0 {
                    contacts.push(Contact {
                        normal: plane.normal,
                        depth: -distance,
                        surface_velocity: DVec3::ZERO,
                        restitution: plane.restitution,
                        meteor: None,
                    });
                }
            }
            for (m, (state, meteor)) in self.meteors.iter().zip(&self.world.meteors).enumerate() {
                let d = position - state.position;
                if state.active && d.length() < meteor.radius {
                    let normal = d.normalize_or(DVec3::Y);
                    contacts.push(Contact {
                        normal,
                        depth: meteor.radius - d.length(),
                        surface_velocity: state.velocity,
                        restitution: e.min(meteor.restitution),
                        meteor: Some(m),
                    });
                }
            }
            for anvil in &self.world.anvils {
                let (center, velocity) = anvil.motion(self.time);
                let mut moved = position;
                if let Some(normal) =
                    collide::out_of_falling_box(&mut moved, center, anvil.half_extent)
                {
                    contacts.push(Contact {
                        normal,
                        depth: (moved - position).length(),
                        surface_velocity: velocity,
                        restitution: e.min(anvil.restitution),
                        meteor: None,
                    });
                }
            }
            for Contact {
                normal,
                depth,
                surface_velocity,
                restitution,
                meteor,
            } in contacts
            {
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
}
