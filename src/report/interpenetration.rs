//! How far the objects of a scene pass through each other: the share of each object's vertices
//! that lie inside another object's deformed surface.
//!
//! Inside is decided by the generalised winding number (the solid angle the other surface
//! subtends at the point, over 4π, > ½), which stays meaningful for meshes that are not quite
//! closed (the built-in cars have open seams), where a ray's crossing parity would not. Only
//! the vertices inside the other object's bounding box are tested. Each object is measured on
//! its own thread; the result does not depend on the thread count.

use glam::DVec3;
use rayon::prelude::*;

/// One object's deformed surface: its vertex positions and triangles.
pub struct Surface<'a> {
    /// The object's name, for the report.
    pub name: &'a str,
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Three indices per triangle.
    pub indices: &'a [u32],
}

/// One object's figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Interpenetration {
    /// The object's name.
    pub name: String,
    /// Its vertices inside another object's surface.
    pub inside: usize,
    /// Its vertices.
    pub vertices: usize,
}

impl Interpenetration {
    /// `inside` as a share of `vertices`.
    #[must_use]
    pub fn share(&self) -> f64 {
        self.inside as f64 / self.vertices.max(1) as f64
    }
}

/// For each surface, how many of its vertices lie inside any other surface.
#[must_use]
pub fn measure(surfaces: &[Surface]) -> Vec<Interpenetration> {
    let boxes: Vec<(DVec3, DVec3)> = surfaces.iter().map(|s| bounds(&s.positions)).collect();
    surfaces
        .par_iter()
        .enumerate()
        .map(|(a, surface)| {
            let inside = surface
                .positions
                .iter()
                .filter(|&&p| {
                    surfaces.iter().enumerate().any(|(b, other)| {
                        b != a
                            && p.cmpge(boxes[b].0).all()
                            && p.cmple(boxes[b].1).all()
                            && winding_number(other, p) > 0.5
                    })
                })
                .count();
            Interpenetration {
                name: surface.name.to_string(),
                inside,
                vertices: surface.positions.len(),
            }
        })
        .collect()
}

/// The share of all vertices inside another surface, over every object.
#[must_use]
pub fn overall_share(figures: &[Interpenetration]) -> f64 {
    let inside: usize = figures.iter().map(|f| f.inside).sum();
    let vertices: usize = figures.iter().map(|f| f.vertices).sum();
    inside as f64 / vertices.max(1) as f64
}

fn bounds(points: &[DVec3]) -> (DVec3, DVec3) {
    points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// The winding number of `surface` about `p`: Σ of each triangle's signed solid angle at `p`
/// (Van Oosterom and Strackee's formula) over 4π; about 1 inside a closed, outward-wound
/// surface, 0 outside.
fn winding_number(surface: &Surface, p: DVec3) -> f64 {
    let mut total = 0.0;
    for triangle in surface.indices.chunks_exact(3) {
        let corner = |k: usize| surface.positions[triangle[k] as usize] - p;
        let (a, b, c) = (corner(0), corner(1), corner(2));
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let numerator = a.dot(b.cross(c));
        let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        total += 2.0 * numerator.atan2(denominator);
    }
    total / (4.0 * std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    fn sphere_at(center: DVec3, radius: f32) -> (Vec<DVec3>, Vec<u32>) {
        let mesh = generate::ellipsoid(
            &crate::mesh::Bounds {
                min: glam::Vec3::splat(-radius),
                max: glam::Vec3::splat(radius),
            },
            400,
            [1.0, 1.0, 1.0],
        );
        let positions = mesh
            .positions
            .iter()
            .map(|p| p.as_dvec3() + center)
            .collect();
        (positions, mesh.indices)
    }

    #[test]
    fn apart_spheres_do_not_interpenetrate_and_overlapping_ones_do() {
        let (a, ia) = sphere_at(DVec3::ZERO, 1.0);
        let (b, ib) = sphere_at(DVec3::new(2.5, 0.0, 0.0), 1.0);
        let apart = measure(&[
            Surface {
                name: "a",
                positions: a.clone(),
                indices: &ia,
            },
            Surface {
                name: "b",
                positions: b,
                indices: &ib,
            },
        ]);
        assert_eq!(apart.iter().map(|f| f.inside).sum::<usize>(), 0);
        // Centres one radius apart: the part of each sphere past the other's centre plane
        // and within it, a sixth of the surface or so.
        let (c, ic) = sphere_at(DVec3::new(1.0, 0.0, 0.0), 1.0);
        let overlapping = measure(&[
            Surface {
                name: "a",
                positions: a,
                indices: &ia,
            },
            Surface {
                name: "c",
                positions: c,
                indices: &ic,
            },
        ]);
        for figure in &overlapping {
            assert!(
                (0.1..0.4).contains(&figure.share()),
                "{}: {}",
                figure.name,
                figure.share()
            );
        }
        assert!((overall_share(&overlapping) - overlapping[0].share()).abs() < 0.05);
    }
}
