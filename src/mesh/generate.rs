//! Generated meshes for tests, benchmarks and profiling sweeps: a dense ellipsoid of any size
//! and midpoint subdivision of a model (four triangles per triangle per level).

use std::collections::HashMap;

use glam::Vec3;

use super::{Bounds, Material, Mesh, smooth_normals};

/// A closed UV ellipsoid filling `bounds`, with at least `target_vertices` vertices (one
/// vertex per pole, the seam column duplicated), counter-clockwise outwards.
pub fn ellipsoid(bounds: &Bounds, target_vertices: usize, color: [f32; 3]) -> Mesh {
    // 2 + (rings - 1) x (segments + 1) = 2 rings^2 - rings + 1 vertices with segments =
    // 2 rings: the fewest rings that reach the target.
    let count = |rings: usize| 2 * rings * rings - rings + 1;
    let mut rings = ((target_vertices as f64 / 2.0).sqrt() as usize).max(3);
    while count(rings) < target_vertices {
        rings += 1;
    }
    let segments = 2 * rings;
    let center = bounds.center();
    let half = (bounds.max - bounds.min) * 0.5;
    let row = segments + 1;
    let mut positions = Vec::with_capacity(2 + (rings - 1) * row);
    positions.push(center + Vec3::Y * half);
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let unit = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            positions.push(center + unit * half);
        }
    }
    positions.push(center - Vec3::Y * half);
    let top = 0u32;
    let bottom = (positions.len() - 1) as u32;
    let ring = |r: usize, s: usize| (1 + (r - 1) * row + s) as u32;
    let mut indices = Vec::with_capacity(rings * segments * 6);
    for s in 0..segments {
        indices.extend_from_slice(&[top, ring(1, s + 1), ring(1, s)]);
        indices.extend_from_slice(&[bottom, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b) = (ring(r, s), ring(r + 1, s));
            indices.extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    finish("generated ellipsoid", positions, indices, color)
}

/// Splits every triangle into four at its edge midpoints, `levels` times. Colours and
/// materials carry over; normals are recomputed smooth. The shape does not change.
pub fn subdivide(mesh: &Mesh, levels: usize) -> Mesh {
    let mut positions = mesh.positions.clone();
    let mut materials = mesh.vertex_materials.clone();
    let mut indices = mesh.indices.clone();
    for _ in 0..levels {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(indices.len() * 4);
        for t in indices.chunks_exact(3) {
            let mut mid = |a: u32, b: u32| -> u32 {
                let key = (a.min(b), a.max(b));
                *midpoint.entry(key).or_insert_with(|| {
                    positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
                    materials.push(materials[a as usize]);
                    (positions.len() - 1) as u32
                })
            };
            let (a, b, c) = (t[0], t[1], t[2]);
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            next.extend_from_slice(&[a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]);
        }
        indices = next;
    }
    let normals = smooth_normals(&positions, &indices);
    Mesh {
        name: format!("{} subdivided x{levels}", mesh.name),
        positions,
        normals,
        vertex_materials: materials,
        indices,
        materials: mesh.materials.clone(),
    }
}

/// Subdivides `mesh` by the number of levels whose vertex count is closest to
/// `target_vertices` (on a log scale; each level roughly quadruples the count).
pub fn subdivide_to(mesh: &Mesh, target_vertices: usize) -> Mesh {
    let target = target_vertices.max(1) as f64;
    let distance = |count: usize| (count.max(1) as f64 / target).ln().abs();
    let mut levels = 0;
    let mut estimate = mesh.vertex_count();
    for level in 1..=8 {
        // Each level adds one vertex per edge (about 1.5 per triangle).
        let next = estimate + mesh.triangle_count() * 4usize.pow(level - 1) * 3 / 2;
        if distance(next) >= distance(estimate) {
            break;
        }
        estimate = next;
        levels = level as usize;
    }
    subdivide(mesh, levels)
}

/// A cartoon anvil filling the box `center ± half`: a base, a waist, a face block and a horn,
/// each a closed box, counter-clockwise outwards. Dark iron grey.
pub fn anvil(center: Vec3, half: Vec3) -> Mesh {
    let size = half * 2.0;
    let bottom = center.y - half.y;
    // (min, max) of each block in fractions of the box: x across, y up, z along.
    let blocks: [([f32; 3], [f32; 3]); 4] = [
        ([0.1, 0.0, 0.15], [0.9, 0.22, 0.85]),  // base
        ([0.28, 0.22, 0.3], [0.72, 0.55, 0.7]), // waist
        ([0.0, 0.55, 0.0], [1.0, 1.0, 0.75]),   // face
        ([0.15, 0.7, 0.75], [0.85, 1.0, 1.0]),  // horn
    ];
    let origin = Vec3::new(center.x - half.x, bottom, center.z - half.z);
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for (lo, hi) in blocks {
        let lo = origin + Vec3::from(lo) * size;
        let hi = origin + Vec3::from(hi) * size;
        let base = positions.len() as u32;
        for corner in 0..8 {
            positions.push(Vec3::new(
                if corner & 1 == 0 { lo.x } else { hi.x },
                if corner & 2 == 0 { lo.y } else { hi.y },
                if corner & 4 == 0 { lo.z } else { hi.z },
            ));
        }
        // Faces as corner quads, counter-clockwise seen from outside.
        for quad in [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ] {
            let [a, b, c, d] = quad.map(|q| base + q);
            indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    // Flat shading: every triangle gets its own three vertices and its face normal.
    let flat_positions: Vec<Vec3> = indices.iter().map(|&i| positions[i as usize]).collect();
    let flat_indices: Vec<u32> = (0..flat_positions.len() as u32).collect();
    let normals = flat_positions
        .chunks_exact(3)
        .flat_map(|t| {
            let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
            [n, n, n]
        })
        .collect();
    Mesh {
        name: "generated anvil".into(),
        vertex_materials: vec![0; flat_positions.len()],
        positions: flat_positions,
        normals,
        indices: flat_indices,
        materials: vec![Material {
            name: "iron".into(),
            color: [0.32, 0.33, 0.36],
        }],
    }
}

fn finish(name: &str, positions: Vec<Vec3>, indices: Vec<u32>, color: [f32; 3]) -> Mesh {
    let normals = smooth_normals(&positions, &indices);
    Mesh {
        name: name.into(),
        vertex_materials: vec![0; positions.len()],
        positions,
        normals,
        indices,
        materials: vec![Material {
            name: "generated".into(),
            color,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipsoid_has_the_requested_size_and_faces_outwards() {
        let bounds = Bounds {
            min: Vec3::new(-2.0, 0.0, -5.0),
            max: Vec3::new(2.0, 4.0, 5.0),
        };
        for target in [10, 1_000, 5_000, 12_345, 1_000_000] {
            let n = ellipsoid(&bounds, target, [1.0, 0.8, 0.0]).vertex_count();
            assert!(
                n >= target && n < target + 4 * (target as f64).sqrt() as usize + 30,
                "{target}: {n}"
            );
        }
        let mesh = ellipsoid(&bounds, 100_000, [1.0, 0.8, 0.0]);
        assert!(mesh.vertex_count() >= 100_000 && mesh.vertex_count() < 110_000);
        let center = bounds.center();
        let inward = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .filter(|(p, n)| (**p - center).dot(**n) < 0.0)
            .count();
        assert_eq!(inward, 0);
        let b = mesh.bounds();
        assert!((b.max - bounds.max).length() < 1e-3 && (b.min - bounds.min).length() < 1e-3);
    }

    #[test]
    fn anvil_fills_its_box_and_faces_outwards() {
        let anvil = anvil(Vec3::new(0.0, 5.0, 0.0), Vec3::new(2.0, 1.5, 2.5));
        let b = anvil.bounds();
        assert!(
            (b.min - Vec3::new(-2.0, 3.5, -2.5)).length() < 1e-5,
            "{b:?}"
        );
        assert!((b.max - Vec3::new(2.0, 6.5, 2.5)).length() < 1e-5, "{b:?}");
        // Every block is closed and outward: the signed volume is positive.
        let volume: f32 = anvil
            .indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [0, 1, 2].map(|k| anvil.positions[t[k] as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        assert!(volume > 10.0, "{volume}");
    }

    #[test]
    fn subdivision_quadruples_triangles_and_keeps_bounds() {
        let bounds = Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        let mesh = ellipsoid(&bounds, 100, [1.0; 3]);
        let finer = subdivide(&mesh, 2);
        assert_eq!(finer.triangle_count(), mesh.triangle_count() * 16);
        assert_eq!(finer.bounds(), mesh.bounds());
        let near = subdivide_to(&mesh, 2000).vertex_count();
        assert!((1000..4000).contains(&near), "{near}");
    }
}
