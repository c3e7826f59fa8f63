//! The stability estimate: the fastest mode of the linearised lattice (power iteration on
//! M⁻¹K) and the largest sub-step whose one-step matrix keeps that mode bounded.

use glam::DVec3;

use super::{Simulation, integrate};

impl Simulation {
    /// The stability bound of the fastest linearised mode (see [`integrate`]).
    pub(super) fn estimate_stable_step(&self) -> f64 {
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
