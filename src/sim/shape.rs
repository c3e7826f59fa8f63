//! Per-cell shape matching (Müller et al., "Meshless Deformations Based on Shape Matching",
//! 2005): each lattice cell's eight CVs are pulled towards their rest shape, rotated by the
//! cell's best-fit rotation and centred on its current centroid. This keeps cells from
//! collapsing or inverting, the volume problem the article names, while letting the lattice
//! rotate freely. The pull sums to zero over a cell, so momentum is conserved.
//!
//! The rotation is extracted with Müller et al.'s robust iteration ("A Robust Method to Extract
//! the Rotational Part of Deformations", 2016), warm-started from the previous step, so it is
//! deterministic and never fails on degenerate cells.

use glam::{DMat3, DQuat, DVec3};

use crate::ffd::Lattice;

/// The cells of a lattice and their current rotations.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeMatching {
    /// How strongly each cell is pulled back to its rest shape.
    pub stiffness: f64,
    /// Eight CV indices per cell.
    cells: Vec<[usize; 8]>,
    /// Each cell's rest offsets from its rest centroid.
    rest_offsets: Vec<[DVec3; 8]>,
    rotations: Vec<DQuat>,
}

impl ShapeMatching {
    /// Cells of `lattice` around its `rest` positions, pulled with `stiffness`.
    #[must_use]
    pub fn new(lattice: &Lattice, rest: &[DVec3], stiffness: f64) -> Self {
        let [nx, ny, nz] = lattice.dims;
        let mut cells = Vec::new();
        let mut rest_offsets = Vec::new();
        for k in 0..nz - 1 {
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    let mut cell = [0usize; 8];
                    for (corner, slot) in cell.iter_mut().enumerate() {
                        *slot = lattice.index(
                            i + (corner & 1),
                            j + ((corner >> 1) & 1),
                            k + ((corner >> 2) & 1),
                        );
                    }
                    let centroid = cell.iter().fold(DVec3::ZERO, |s, &c| s + rest[c]) / 8.0;
                    rest_offsets.push(cell.map(|c| rest[c] - centroid));
                    cells.push(cell);
                }
            }
        }
        let rotations = vec![DQuat::IDENTITY; cells.len()];
        Self {
            stiffness,
            cells,
            rest_offsets,
            rotations,
        }
    }

    /// Re-fits every cell's rotation to positions `x` (once per step, before the forces).
    pub fn update_rotations(&mut self, x: &[DVec3]) {
        for ((cell, offsets), rotation) in self
            .cells
            .iter()
            .zip(&self.rest_offsets)
            .zip(&mut self.rotations)
        {
            let centroid = cell.iter().fold(DVec3::ZERO, |s, &c| s + x[c]) / 8.0;
            let mut a = DMat3::ZERO;
            for (&c, q) in cell.iter().zip(offsets) {
                let p = x[c] - centroid;
                a += DMat3::from_cols(p * q.x, p * q.y, p * q.z);
            }
            *rotation = extract_rotation(a, *rotation, 20);
        }
    }

    /// Adds the pull towards each cell's goal shape to `forces`.
    pub fn add_forces(&self, x: &[DVec3], forces: &mut [DVec3]) {
        for ((cell, offsets), rotation) in self
            .cells
            .iter()
            .zip(&self.rest_offsets)
            .zip(&self.rotations)
        {
            let centroid = cell.iter().fold(DVec3::ZERO, |s, &c| s + x[c]) / 8.0;
            for (&c, q) in cell.iter().zip(offsets) {
                let goal = centroid + *rotation * *q;
                forces[c] += (goal - x[c]) * self.stiffness;
            }
        }
    }

    /// How many cells each CV belongs to (for the stability estimate).
    #[must_use]
    pub fn cells_per_cv(&self, count: usize) -> Vec<usize> {
        let mut per = vec![0; count];
        for cell in &self.cells {
            for &c in cell {
                per[c] += 1;
            }
        }
        per
    }

    /// The cells, eight CV indices each.
    #[must_use]
    pub fn cells(&self) -> &[[usize; 8]] {
        &self.cells
    }
}

/// The rotation closest to `a`, iterated from `q`.
#[must_use]
pub fn extract_rotation(a: DMat3, mut q: DQuat, iterations: usize) -> DQuat {
    for _ in 0..iterations {
        let r = DMat3::from_quat(q);
        let numerator =
            r.x_axis.cross(a.x_axis) + r.y_axis.cross(a.y_axis) + r.z_axis.cross(a.z_axis);
        let denominator =
            (r.x_axis.dot(a.x_axis) + r.y_axis.dot(a.y_axis) + r.z_axis.dot(a.z_axis)).abs() + 1e-9;
        let omega = numerator / denominator;
        let angle = omega.length();
        if angle < 1e-12 {
            break;
        }
        q = (DQuat::from_axis_angle(omega / angle, angle) * q).normalize();
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_rotation_from_a_rotated_and_scaled_matrix() {
        let truth = DQuat::from_euler(glam::EulerRot::XYZ, 0.4, -0.9, 1.3);
        let a = DMat3::from_quat(truth) * DMat3::from_diagonal(DVec3::new(1.5, 0.7, 1.1));
        let q = extract_rotation(a, DQuat::IDENTITY, 50);
        assert!(
            q.abs_diff_eq(truth, 1e-6) || q.abs_diff_eq(-truth, 1e-6),
            "{q} vs {truth}"
        );
        // A degenerate (flattened) matrix gives a finite rotation.
        let flat = DMat3::from_cols(DVec3::X, DVec3::ZERO, DVec3::Z);
        assert!(extract_rotation(flat, DQuat::IDENTITY, 20).is_finite());
    }

    #[test]
    fn a_rigidly_moved_lattice_feels_no_pull() {
        let lattice = Lattice::lander();
        let rest = lattice.rest_positions();
        let motion = DQuat::from_rotation_y(0.7);
        let moved: Vec<DVec3> = rest
            .iter()
            .map(|&p| motion * p + DVec3::new(1.0, 2.0, 3.0))
            .collect();
        let mut shape = ShapeMatching::new(&lattice, &rest, 50.0);
        shape.update_rotations(&moved);
        let mut forces = vec![DVec3::ZERO; 64];
        shape.add_forces(&moved, &mut forces);
        assert!(forces.iter().all(|f| f.length() < 1e-6));
        // A squashed lattice is pushed back apart, with zero net force.
        let squashed: Vec<DVec3> = rest
            .iter()
            .map(|&p| DVec3::new(p.x, p.y * 0.3, p.z))
            .collect();
        shape.update_rotations(&squashed);
        let mut forces = vec![DVec3::ZERO; 64];
        shape.add_forces(&squashed, &mut forces);
        let net = forces.iter().fold(DVec3::ZERO, |s, f| s + *f);
        assert!(net.length() < 1e-9);
        assert!(forces.iter().any(|f| f.length() > 1.0));
    }
}
