//! Integrators and the stability bound that drives automatic sub-stepping.
//!
//! All integrators advance (x, v) by h given a force function F(t, x, v) and inverse masses:
//! - explicit Euler (the demo's default): v' = v + h·F/m, x' = x + h·v;
//! - midpoint (the demo's, switched off there): the derivative at the half step;
//! - symplectic (semi-implicit) Euler: v' = v + h·F/m, x' = x + h·v';
//! - velocity Verlet: x' = x + h·v + ½h²·a, v' = v + ½h·(a + a');
//! - classical RK4.
//!
//! **Stability estimate.** The fastest mode of the linearised lattice is found by power
//! iteration on M⁻¹K (K: spring stiffness at rest plus shape-matching stiffness), giving ω_max,
//! with damping rate c from M⁻¹C on the same mode plus global damping. One step of each
//! integrator on the damped oscillator ẍ = −ω²x − cẋ is a 2x2 matrix; the bound is the largest h
//! (found by bisection) whose matrix has spectral radius ≤ 1. Sub-steps are then sized to 0.9 of
//! that bound. Explicit Euler and midpoint have no bound without damping (they always grow an
//! undamped oscillation); their estimate is then zero and the scene is refused.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// An integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// The demo's default: first order, unstable without damping.
    ExplicitEuler,
    /// Second order, explicit.
    Midpoint,
    /// First order, symplectic: velocities first, then positions.
    #[default]
    SymplecticEuler,
    /// Velocity Verlet, second order and symplectic.
    Verlet,
    /// Classic fourth-order Runge-Kutta.
    Rk4,
}

impl Integrator {
    /// Every integrator, in the order `--help` lists them.
    pub const ALL: [Integrator; 5] = [
        Integrator::ExplicitEuler,
        Integrator::Midpoint,
        Integrator::SymplecticEuler,
        Integrator::Verlet,
        Integrator::Rk4,
    ];

    /// The scene-file name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Integrator::ExplicitEuler => "explicit-euler",
            Integrator::Midpoint => "midpoint",
            Integrator::SymplecticEuler => "symplectic-euler",
            Integrator::Verlet => "verlet",
            Integrator::Rk4 => "rk4",
        }
    }
}

/// Positions and velocities of every particle.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Positions.
    pub x: Vec<DVec3>,
    /// Velocities.
    pub v: Vec<DVec3>,
}

/// Computes forces at time t for state (x, v) into `out` (zeroed by the caller).
pub trait Forces {
    /// Writes the force on each CV at time `t` and state (`x`, `v`) into `out`.
    fn forces(&self, t: f64, x: &[DVec3], v: &[DVec3], out: &mut [DVec3]);
}

fn accelerations(
    forces: &impl Forces,
    t: f64,
    x: &[DVec3],
    v: &[DVec3],
    inverse_mass: &[f64],
) -> Vec<DVec3> {
    let mut f = vec![DVec3::ZERO; x.len()];
    forces.forces(t, x, v, &mut f);
    for (a, w) in f.iter_mut().zip(inverse_mass) {
        *a *= *w;
    }
    f
}

/// One step of `integrator` from `state` at time `t` by `h`.
pub fn step(
    integrator: Integrator,
    forces: &impl Forces,
    inverse_mass: &[f64],
    state: &State,
    t: f64,
    h: f64,
) -> State {
    let State { x, v } = state;
    let n = x.len();
    let axpy = |base: &[DVec3], scale: f64, delta: &[DVec3]| -> Vec<DVec3> {
        base.iter()
            .zip(delta)
            .map(|(b, d)| *b + *d * scale)
            .collect()
    };
    match integrator {
        Integrator::ExplicitEuler => {
            let a = accelerations(forces, t, x, v, inverse_mass);
            State {
                x: axpy(x, h, v),
                v: axpy(v, h, &a),
            }
        }
        Integrator::Midpoint => {
            let a0 = accelerations(forces, t, x, v, inverse_mass);
            let xm = axpy(x, 0.5 * h, v);
            let vm = axpy(v, 0.5 * h, &a0);
            let am = accelerations(forces, t + 0.5 * h, &xm, &vm, inverse_mass);
            State {
                x: axpy(x, h, &vm),
                v: axpy(v, h, &am),
            }
        }
        Integrator::SymplecticEuler => {
            let a = accelerations(forces, t, x, v, inverse_mass);
            let v1 = axpy(v, h, &a);
            State {
                x: axpy(x, h, &v1),
                v: v1,
            }
        }
        Integrator::Verlet => {
            let a0 = accelerations(forces, t, x, v, inverse_mass);
            let x1: Vec<DVec3> = (0..n)
                .map(|i| x[i] + v[i] * h + a0[i] * (0.5 * h * h))
                .collect();
            // Velocity-dependent forces (damping) use the predicted velocity.
            let v_predicted = axpy(v, h, &a0);
            let a1 = accelerations(forces, t + h, &x1, &v_predicted, inverse_mass);
            let v1 = (0..n).map(|i| v[i] + (a0[i] + a1[i]) * (0.5 * h)).collect();
            State { x: x1, v: v1 }
        }
        Integrator::Rk4 => {
            let k1x = v.clone();
            let k1v = accelerations(forces, t, x, v, inverse_mass);
            let x2 = axpy(x, 0.5 * h, &k1x);
            let v2 = axpy(v, 0.5 * h, &k1v);
            let k2v = accelerations(forces, t + 0.5 * h, &x2, &v2, inverse_mass);
            let x3 = axpy(x, 0.5 * h, &v2);
            let v3 = axpy(v, 0.5 * h, &k2v);
            let k3v = accelerations(forces, t + 0.5 * h, &x3, &v3, inverse_mass);
            let x4 = axpy(x, h, &v3);
            let v4 = axpy(v, h, &k3v);
            let k4v = accelerations(forces, t + h, &x4, &v4, inverse_mass);
            let x1 = (0..n)
                .map(|i| x[i] + (k1x[i] + (v2[i] + v3[i]) * 2.0 + v4[i]) * (h / 6.0))
                .collect();
            let v1 = (0..n)
                .map(|i| v[i] + (k1v[i] + (k2v[i] + k3v[i]) * 2.0 + k4v[i]) * (h / 6.0))
                .collect();
            State { x: x1, v: v1 }
        }
    }
}

/// The 2x2 one-step matrix of `integrator` on ẍ = −ω²x − cẋ with step h.
fn oscillator_matrix(integrator: Integrator, omega: f64, c: f64, h: f64) -> [[f64; 2]; 2] {
    struct Oscillator {
        omega2: f64,
        c: f64,
    }
    impl Forces for Oscillator {
        fn forces(&self, _t: f64, x: &[DVec3], v: &[DVec3], out: &mut [DVec3]) {
            out[0] = -x[0] * self.omega2 - v[0] * self.c;
        }
    }
    let oscillator = Oscillator {
        omega2: omega * omega,
        c,
    };
    let mut m = [[0.0; 2]; 2];
    for (column, (x0, v0)) in [(1.0, 0.0), (0.0, 1.0)].into_iter().enumerate() {
        let state = State {
            x: vec![DVec3::new(x0, 0.0, 0.0)],
            v: vec![DVec3::new(v0, 0.0, 0.0)],
        };
        let next = step(integrator, &oscillator, &[1.0], &state, 0.0, h);
        m[0][column] = next.x[0].x;
        m[1][column] = next.v[0].x;
    }
    m
}

fn spectral_radius(m: [[f64; 2]; 2]) -> f64 {
    let trace = m[0][0] + m[1][1];
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let discriminant = trace * trace / 4.0 - det;
    if discriminant >= 0.0 {
        let root = discriminant.sqrt();
        (trace / 2.0 + root).abs().max((trace / 2.0 - root).abs())
    } else {
        det.abs().sqrt()
    }
}

/// The largest stable step of `integrator` for a mode of angular frequency `omega` and
/// damping rate `c` (0 when no step is stable).
#[must_use]
pub fn stable_step(integrator: Integrator, omega: f64, c: f64) -> f64 {
    if omega <= 0.0 {
        return f64::INFINITY;
    }
    // The tolerance only absorbs rounding: symplectic Euler's undamped radius is exactly one.
    let stable =
        |h: f64| spectral_radius(oscillator_matrix(integrator, omega, c, h)) <= 1.0 + 1e-14;
    // Search from a tiny step: if even that grows, the scheme is unstable for this mode.
    let mut lo = 1e-6 / omega;
    if !stable(lo) {
        return 0.0;
    }
    let mut hi = lo;
    while stable(hi) && hi < 1e3 / omega {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_bounds() {
        // Undamped: symplectic Euler and Verlet are stable to h = 2/ω, RK4 to about 2.83/ω,
        // explicit Euler and midpoint never.
        let omega = 10.0;
        assert!((stable_step(Integrator::SymplecticEuler, omega, 0.0) - 0.2).abs() < 1e-6);
        assert!((stable_step(Integrator::Verlet, omega, 0.0) - 0.2).abs() < 1e-6);
        let rk4 = stable_step(Integrator::Rk4, omega, 0.0) * omega;
        assert!((rk4 - 2.828).abs() < 0.01, "{rk4}");
        assert_eq!(stable_step(Integrator::ExplicitEuler, omega, 0.0), 0.0);
        // Damped explicit Euler: h < c / ω².
        let euler = stable_step(Integrator::ExplicitEuler, omega, 4.0);
        assert!((euler - 0.04).abs() < 1e-6, "{euler}");
        assert!(stable_step(Integrator::Midpoint, omega, 4.0) > 0.0);
    }
}
