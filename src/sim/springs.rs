//! Damped springs between control vertices, and the lattice topologies that place them.
//!
//! With d = p₁ − p₂, the force on p₁ is −[Ks(|d| − rest) + Kd (v₁ − v₂)·d/|d|]·d/|d| and p₂ gets
//! the opposite (the demo's formula). Topologies: `lander`, the demo's exact 504 springs (its
//! SetupWorld loop replayed, 36 YZ-face diagonals doubled); `structural`, the grid edges; and
//! `full`, edges, face diagonals, body diagonals and bend springs (every second CV along an axis).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::ffd::Lattice;
use crate::ffd::lattice::lander_cv_to_index;
use crate::{Error, Result};

/// One damped spring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// One end (a CV index).
    pub a: usize,
    /// The other end.
    pub b: usize,
    /// Rest length now (plasticity and muscles change it).
    pub rest: f64,
    /// Rest length at creation.
    pub original_rest: f64,
    /// Stiffness.
    pub ks: f64,
    /// Damping along the spring.
    pub kd: f64,
}

impl Spring {
    /// The force on `a` (b gets the negation).
    #[inline]
    #[must_use]
    pub fn force(&self, xa: DVec3, xb: DVec3, va: DVec3, vb: DVec3) -> DVec3 {
        let d = xa - xb;
        let length = d.length();
        if length < 1e-12 {
            return DVec3::ZERO;
        }
        let direction = d / length;
        let magnitude = self.ks * (length - self.rest) + self.kd * (va - vb).dot(direction);
        -direction * magnitude
    }

    /// Elastic energy ½ Ks (|d| − rest)².
    #[must_use]
    pub fn energy(&self, xa: DVec3, xb: DVec3) -> f64 {
        let stretch = (xa - xb).length() - self.rest;
        0.5 * self.ks * stretch * stretch
    }
}

/// Which springs join the CVs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Topology {
    /// The demo's 504 springs (4x4x4 lattices only).
    Lander,
    /// Grid edges only.
    Structural,
    /// Edges, face and body diagonals, and bend springs.
    #[default]
    Full,
}

/// Builds the springs of `topology` between the CVs at `positions` (rest lengths measured
/// there), each with `ks` and `kd`.
pub fn build(
    lattice: &Lattice,
    topology: Topology,
    positions: &[DVec3],
    ks: f64,
    kd: f64,
) -> Result<Vec<Spring>> {
    let pairs = match topology {
        Topology::Lander => lander_pairs(lattice)?,
        Topology::Structural => structural_pairs(lattice),
        Topology::Full => full_pairs(lattice),
    };
    Ok(pairs
        .into_iter()
        .map(|(a, b)| {
            let rest = (positions[a] - positions[b]).length();
            Spring {
                a,
                b,
                rest,
                original_rest: rest,
                ks,
                kd,
            }
        })
        .collect())
}

/// The demo's SetupWorld loop, in its own CV numbering d = px + 4·pz + 16·py, then mapped to
/// crusher's indices. Rule 10 repeats rule 7 exactly, as the demo does.
fn lander_pairs(lattice: &Lattice) -> Result<Vec<(usize, usize)>> {
    if lattice.dims != [4, 4, 4] {
        return Err(Error::field(
            "simulation",
            "springs",
            format!(
                "the lander topology needs a 4x4x4 lattice, not {:?}",
                lattice.dims
            ),
        ));
    }
    let mut pairs = Vec::with_capacity(504);
    for d in 0..64i64 {
        let (px, pz, py) = (d % 4, (d % 16) / 4, d / 16);
        let rules: [(bool, i64); 14] = [
            (px < 3, 1),
            (pz < 3, 4),
            (py < 3, 16),
            (px < 3 && py < 3, 17),
            (px > 0 && py < 3, 15),
            (py < 3 && pz < 3, 20),
            (py < 3 && pz > 0, 12),
            (px < 3 && pz < 3, 5),
            (px > 0 && pz < 3, 3),
            (py < 3 && pz > 0, 12),
            (px < 3 && py < 3 && pz < 3, 21),
            (px > 0 && py < 3 && pz < 3, 19),
            (px < 3 && py > 0 && pz < 3, -11),
            (px > 0 && py > 0 && pz < 3, -13),
        ];
        for (condition, offset) in rules {
            if condition {
                pairs.push((
                    lander_cv_to_index(d as usize),
                    lander_cv_to_index((d + offset) as usize),
                ));
            }
        }
    }
    Ok(pairs)
}

fn structural_pairs(lattice: &Lattice) -> Vec<(usize, usize)> {
    lattice.edges()
}

fn full_pairs(lattice: &Lattice) -> Vec<(usize, usize)> {
    let [nx, ny, nz] = lattice.dims.map(|d| d as i64);
    let index = |i: i64, j: i64, k: i64| lattice.index(i as usize, j as usize, k as usize);
    let inside = |i: i64, j: i64, k: i64| {
        (0..nx).contains(&i) && (0..ny).contains(&j) && (0..nz).contains(&k)
    };
    // Offsets, each listed once (the pair's mirror is the same spring): edges, face diagonals,
    // body diagonals, bends.
    let mut offsets: Vec<(i64, i64, i64)> = vec![(1, 0, 0), (0, 1, 0), (0, 0, 1)];
    offsets.extend([
        (1, 1, 0),
        (1, -1, 0),
        (1, 0, 1),
        (1, 0, -1),
        (0, 1, 1),
        (0, 1, -1),
    ]);
    offsets.extend([(1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)]);
    offsets.extend([(2, 0, 0), (0, 2, 0), (0, 0, 2)]);
    let mut pairs = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                for &(di, dj, dk) in &offsets {
                    if inside(i + di, j + dj, k + dk) {
                        pairs.push((index(i, j, k), index(i + di, j + dj, k + dk)));
                    }
                }
            }
        }
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn lander_topology_has_504_springs_over_468_pairs() {
        let lattice = Lattice::lander();
        let positions = lattice.rest_positions();
        let springs = build(&lattice, Topology::Lander, &positions, 80.0, 0.9).unwrap();
        assert_eq!(springs.len(), 504);
        let distinct: HashSet<(usize, usize)> = springs
            .iter()
            .map(|s| (s.a.min(s.b), s.a.max(s.b)))
            .collect();
        assert_eq!(distinct.len(), 468);
        // Rest lengths by kind, as the scene notes list them.
        let count = |length: f64| {
            springs
                .iter()
                .filter(|s| (s.rest - length).abs() < 1e-3)
                .count()
        };
        assert_eq!(count(2.0), 48);
        assert_eq!(count(1.4), 48);
        assert_eq!(count(4.0), 48);
        assert_eq!(count(2.4413), 72);
        assert_eq!(count(4.4721), 72);
        assert_eq!(count(4.2379), 108);
        assert_eq!(count(4.6861), 108);
        // 7 to 28 springs per CV.
        let mut per_cv = [0usize; 64];
        for s in &springs {
            per_cv[s.a] += 1;
            per_cv[s.b] += 1;
        }
        assert_eq!(*per_cv.iter().min().unwrap(), 7);
        assert_eq!(*per_cv.iter().max().unwrap(), 28);
    }

    #[test]
    fn full_and_structural_counts() {
        let lattice = Lattice::lander();
        let positions = lattice.rest_positions();
        let structural = build(&lattice, Topology::Structural, &positions, 1.0, 0.0).unwrap();
        assert_eq!(structural.len(), 144);
        let full = build(&lattice, Topology::Full, &positions, 1.0, 0.0).unwrap();
        // 144 edges + 216 face diagonals + 108 body diagonals + 96 bends.
        assert_eq!(full.len(), 144 + 216 + 108 + 96);
        let distinct: HashSet<(usize, usize)> =
            full.iter().map(|s| (s.a.min(s.b), s.a.max(s.b))).collect();
        assert_eq!(distinct.len(), full.len());
        assert!(
            build(
                &Lattice::new([3, 4, 4], Lattice::lander().bounds(), Default::default()).unwrap(),
                Topology::Lander,
                &positions,
                1.0,
                0.0
            )
            .is_err()
        );
    }

    #[test]
    fn spring_force_follows_the_demo_formula() {
        let s = Spring {
            a: 0,
            b: 1,
            rest: 1.0,
            original_rest: 1.0,
            ks: 80.0,
            kd: 0.9,
        };
        // Stretched to 2 along x, separating at 1 unit/s: -(80*1 + 0.9*1) on a.
        let f = s.force(
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::ZERO,
            DVec3::X,
            DVec3::ZERO,
        );
        assert!((f - DVec3::new(-80.9, 0.0, 0.0)).length() < 1e-12);
    }
}
