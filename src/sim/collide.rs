//! What CVs collide with: planes (floor and walls), moving spheres (meteors) and a falling box
//! (the anvil). Moving objects are kinematic: their motion is a function of time, so the
//! simulation stays deterministic and the objects can be drawn at any frame.
//!
//! A plane holds the points with n·p + d ≥ 0 (the demo's convention). Response ("project"):
//! a penetrating CV is moved back onto the surface; if it moves into the surface, the normal part
//! of its velocity (relative to the object) is reflected with restitution and the tangential part
//! is reduced by Coulomb friction μ·|Δvₙ|.

use glam::DVec3;

/// A half-space boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal pointing into the allowed side.
    pub normal: DVec3,
    /// Offset along the normal: the plane is n·x + offset = 0.
    pub offset: f64,
    /// Bounciness of the normal velocity (0..1).
    pub restitution: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

impl Plane {
    /// Signed distance: negative inside the wall.
    #[must_use]
    pub fn distance(&self, p: DVec3) -> f64 {
        self.normal.dot(p) + self.offset
    }
}

/// The demo's world: a floor and four walls (no ceiling), `size` across, centred at the origin.
#[must_use]
pub fn world_planes(size: f64, restitution: f64, friction: f64) -> Vec<Plane> {
    let d = size / 2.0;
    [DVec3::Y, -DVec3::X, DVec3::X, -DVec3::Z, DVec3::Z]
        .into_iter()
        .map(|normal| Plane {
            normal,
            offset: d,
            restitution,
            friction,
        })
        .collect()
}

/// A rigid sphere thrown at `spawn_time` from `start` with `velocity`: it falls under gravity,
/// bounces off the planes, and trades momentum with the CVs (and mesh proxies) it hits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Meteor {
    /// When it appears.
    pub spawn_time: f64,
    /// Where it appears.
    pub start: DVec3,
    /// Its velocity then.
    pub velocity: DVec3,
    /// Its radius.
    pub radius: f64,
    /// Its mass.
    pub mass: f64,
    /// Its bounciness against CVs.
    pub restitution: f64,
}

impl Meteor {
    /// A positive radius and mass, and finite motion.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.radius > 0.0 && self.mass > 0.0 && self.start.is_finite() && self.velocity.is_finite()
    }
}

/// A meteor in flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeteorState {
    /// Where it is.
    pub position: DVec3,
    /// How fast it moves.
    pub velocity: DVec3,
    /// Whether it has been thrown yet.
    pub active: bool,
}

/// An axis-aligned box dropped at `drop_time` from `start` (its centre), falling with `gravity`
/// until its bottom reaches `stop_bottom`, where it stays: the anvil.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anvil {
    /// When it starts to fall.
    pub drop_time: f64,
    /// Its centre before the drop.
    pub start: DVec3,
    /// Half its size on each axis.
    pub half_extent: DVec3,
    /// The acceleration of its fall.
    pub gravity: f64,
    /// The height its bottom stops at.
    pub stop_bottom: f64,
    /// Its bounciness against CVs.
    pub restitution: f64,
}

impl Anvil {
    /// Centre and velocity at `t` (held at the start before the drop).
    #[must_use]
    pub fn motion(&self, t: f64) -> (DVec3, DVec3) {
        let fall = (self.start.y - self.half_extent.y - self.stop_bottom).max(0.0);
        let duration = (2.0 * fall / self.gravity.abs().max(1e-12)).sqrt();
        let s = (t - self.drop_time).clamp(0.0, duration);
        let drop = 0.5 * self.gravity.abs() * s * s;
        let moving = t > self.drop_time && t - self.drop_time < duration;
        let velocity = if moving {
            DVec3::new(0.0, -self.gravity.abs() * s, 0.0)
        } else {
            DVec3::ZERO
        };
        (self.start - DVec3::Y * drop, velocity)
    }
}

/// Reflects velocity `v` of a CV touching a surface of normal `n` moving with `surface_velocity`.
#[must_use]
pub fn respond(
    v: DVec3,
    n: DVec3,
    surface_velocity: DVec3,
    restitution: f64,
    friction: f64,
) -> DVec3 {
    let relative = v - surface_velocity;
    let vn = relative.dot(n);
    if vn >= 0.0 {
        return v;
    }
    let tangential = relative - n * vn;
    let impulse = -(1.0 + restitution) * vn;
    let speed = tangential.length();
    let kept = if speed > 1e-12 {
        (1.0 - friction * impulse / speed).max(0.0)
    } else {
        0.0
    };
    surface_velocity + tangential * kept - n * (restitution * vn)
}

/// Pushes `x` out of a sphere (centre `c`, radius `r`); returns the outward normal if it was in.
pub fn out_of_sphere(x: &mut DVec3, c: DVec3, r: f64) -> Option<DVec3> {
    let d = *x - c;
    let distance = d.length();
    if distance >= r {
        return None;
    }
    let n = if distance > 1e-12 {
        d / distance
    } else {
        DVec3::Y
    };
    *x = c + n * r;
    Some(n)
}

/// Pushes `x` out of a box that is coming down on it: through the bottom face when `x` is in
/// the box's lower half (what a falling anvil engulfs, it presses down), else through the
/// nearest face. Returns that face's normal.
pub fn out_of_falling_box(x: &mut DVec3, center: DVec3, half: DVec3) -> Option<DVec3> {
    let local = *x - center;
    let depth = half - local.abs();
    if depth.min_element() <= 0.0 {
        return None;
    }
    if local.y < 0.0 {
        x.y = center.y - half.y;
        return Some(DVec3::NEG_Y);
    }
    out_of_box(x, center, half)
}

/// Pushes `x` out of an axis-aligned box through its nearest face; returns that face's normal.
pub fn out_of_box(x: &mut DVec3, center: DVec3, half: DVec3) -> Option<DVec3> {
    let local = *x - center;
    let depth = half - local.abs();
    if depth.min_element() <= 0.0 {
        return None;
    }
    let axis = if depth.x <= depth.y && depth.x <= depth.z {
        0
    } else if depth.y <= depth.z {
        1
    } else {
        2
    };
    let sign = if local[axis] >= 0.0 { 1.0 } else { -1.0 };
    let mut n = DVec3::ZERO;
    n[axis] = sign;
    x[axis] = center[axis] + sign * half[axis];
    Some(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_planes_match_the_demo() {
        let planes = world_planes(15.0, 0.6, 0.0);
        assert_eq!(planes.len(), 5);
        assert_eq!(planes[0].distance(DVec3::new(0.0, -7.5, 0.0)), 0.0);
        assert!(planes.iter().all(|p| p.distance(DVec3::ZERO) > 0.0));
        assert!(planes[1].distance(DVec3::new(8.0, 0.0, 0.0)) < 0.0);
    }

    #[test]
    fn restitution_and_friction() {
        let v = respond(DVec3::new(1.0, -2.0, 0.0), DVec3::Y, DVec3::ZERO, 0.5, 0.0);
        assert!((v - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-12);
        let stuck = respond(DVec3::new(0.1, -2.0, 0.0), DVec3::Y, DVec3::ZERO, 0.0, 1.0);
        assert!(stuck.x.abs() < 1e-12);
    }

    #[test]
    fn anvil_stops_and_boxes_push_out() {
        let anvil = Anvil {
            drop_time: 0.5,
            start: DVec3::new(0.0, 10.0, 0.0),
            half_extent: DVec3::ONE,
            gravity: 16.0,
            stop_bottom: 2.0,
            restitution: 0.0,
        };
        assert_eq!(anvil.motion(0.0).0, anvil.start);
        assert!((anvil.motion(50.0).0.y - 3.0).abs() < 1e-9);
        let mut x = DVec3::new(0.1, 0.3, 0.0);
        let n = out_of_box(&mut x, DVec3::ZERO, DVec3::ONE).unwrap();
        assert_eq!(n, DVec3::Y);
        assert_eq!(x.y, 1.0);
        // Near a side but low in a falling box: pressed out through the bottom.
        let mut x = DVec3::new(0.9, -0.2, 0.0);
        assert_eq!(
            out_of_falling_box(&mut x, DVec3::ZERO, DVec3::ONE),
            Some(DVec3::NEG_Y)
        );
        assert_eq!(x.y, -1.0);
    }
}
