//! Generated meshes for tests, benchmarks and profiling sweeps: a dense ellipsoid of any size
//! and midpoint subdivision of a model (four triangles per triangle per level).

use std::collections::HashMap;

use glam::Vec3;

use super::{Bounds, Material, Mesh, SurfaceVertex, smooth_normals};

/// A closed UV ellipsoid filling `bounds`, with at least `target_vertices` vertices (one
/// vertex per pole, the seam column duplicated), counter-clockwise outwards.
#[must_use]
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
#[must_use]
pub fn subdivide(mesh: &Mesh, levels: usize) -> Mesh {
    subdivide_while(mesh, |level, _| level < levels)
}

/// The most levels [`subdivide_to`] applies (each quadruples the triangles).
pub const MAX_SUBDIVISION_LEVELS: usize = 8;

/// Subdivides `mesh` by the fewest levels that give it at least `target_vertices` vertices
/// (at most [`MAX_SUBDIVISION_LEVELS`]); the model itself, normals and all, when it already
/// has enough.
#[must_use]
pub fn subdivide_to(mesh: &Mesh, target_vertices: usize) -> Mesh {
    if mesh.vertex_count() >= target_vertices {
        return mesh.clone();
    }
    subdivide_while(mesh, |level, vertices| {
        level < MAX_SUBDIVISION_LEVELS && vertices < target_vertices
    })
}

/// Subdivides level by level while `go_on(levels done, vertex count)` holds.
fn subdivide_while(mesh: &Mesh, go_on: impl Fn(usize, usize) -> bool) -> Mesh {
    let mut positions = mesh.positions.clone();
    let mut materials = mesh.vertex_materials.clone();
    let mut indices = mesh.indices.clone();
    let mut texcoords = mesh.texture.as_ref().map(|t| t.texcoords.clone());
    let mut levels = 0;
    while go_on(levels, positions.len()) {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(indices.len() * 4);
        for t in indices.chunks_exact(3) {
            let mut mid = |a: u32, b: u32| -> u32 {
                let key = (a.min(b), a.max(b));
                *midpoint.entry(key).or_insert_with(|| {
                    positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
                    materials.push(materials[a as usize]);
                    if let Some(uv) = texcoords.as_mut() {
                        let (p, q) = (uv[a as usize], uv[b as usize]);
                        uv.push([(p[0] + q[0]) * 0.5, (p[1] + q[1]) * 0.5]);
                    }
                    (positions.len() - 1) as u32
                })
            };
            let (a, b, c) = (t[0], t[1], t[2]);
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            next.extend_from_slice(&[a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]);
        }
        indices = next;
        levels += 1;
    }
    let normals = smooth_normals(&positions, &indices);
    Mesh {
        name: format!("{} subdivided x{levels}", mesh.name),
        positions,
        normals,
        vertex_materials: materials,
        indices,
        materials: mesh.materials.clone(),
        texture: mesh.texture.as_ref().zip(texcoords).map(|(t, texcoords)| {
            Box::new(super::MeshTexture {
                texcoords,
                ..(**t).clone()
            })
        }),
    }
}

/// A cartoon anvil filling the box `center ± half`: a base, a waist, a face block and a horn,
/// each a closed box, counter-clockwise outwards. Dark iron grey.
#[must_use]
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
        texture: None,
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

/// The cartoon arm of the `arm` scene, lying along +x with the shoulder joint at the origin:
/// a sleeve, the upper arm (to the elbow at `upper`), the forearm (to the wrist at
/// `upper + fore`) and a round white glove, as one closed surface of revolution. Rings are
/// denser around the elbow, where it bends. Counter-clockwise outwards.
#[must_use]
pub fn arm(upper: f32, fore: f32) -> Mesh {
    const SLEEVE: u32 = 0;
    const SKIN: u32 = 1;
    const GLOVE: u32 = 2;
    let wrist = upper + fore;
    let k = upper / 3.0;
    let glove_radius = 0.62 * k;
    let glove_center = wrist + glove_radius * 0.75;
    // Radius along the arm: a smooth taper from shoulder to wrist, with the biceps' swell on
    // the upper arm and a smaller one on the forearm, pinched a little at the elbow.
    let radius = |x: f32| -> f32 {
        let taper = 0.62 + (0.36 - 0.62) * (x / wrist).clamp(0.0, 1.0);
        let bump = |centre: f32, width: f32, height: f32| {
            let d = (x - centre) / width;
            height * (-d * d).exp()
        };
        k * (taper + bump(0.5 * upper, 0.45 * upper, 0.1) - bump(upper, 0.18 * upper, 0.07)
            + bump(upper + 0.35 * fore, 0.35 * fore, 0.06))
    };
    // The profile: (x, radius, material); a material change repeats the ring so the toon
    // colours do not blend across it.
    let mut profile: Vec<(f32, f32, u32)> = Vec::new();
    let cap_steps = 8;
    for s in 0..=cap_steps {
        let angle = std::f32::consts::FRAC_PI_2 * s as f32 / cap_steps as f32;
        let (sin, cos) = angle.sin_cos();
        let r = radius(0.0) * 1.08;
        profile.push((-r * 0.8 * cos, r * sin, SLEEVE));
    }
    let along = 80;
    for s in 1..=along {
        // Denser towards the elbow: u in 0..1 along shoulder-to-wrist.
        let u = s as f32 / along as f32;
        let elbow = upper / wrist;
        let warped = if u < elbow {
            elbow * (1.0 - (1.0 - u / elbow).powf(1.5))
        } else {
            elbow + (1.0 - elbow) * ((u - elbow) / (1.0 - elbow)).powf(1.5)
        };
        let x = warped * wrist;
        let r = radius(x);
        let material = if x < 0.2 * upper { SLEEVE } else { SKIN };
        if let Some(&(_, _, previous)) = profile.last()
            && previous != material
        {
            // The sleeve's hem stands out a little.
            profile.push((x, radius(0.0) * 1.08, previous));
            profile.push((x, r, material));
            continue;
        }
        let r = if material == SLEEVE {
            radius(0.0) * 1.08
        } else {
            r
        };
        profile.push((x, r, material));
    }
    // The glove: a cuff, then a ball closing at the tip.
    let cuff = profile.last().map_or(0.2, |p| p.1);
    profile.push((wrist, cuff, GLOVE));
    profile.push((wrist, cuff * 1.45, GLOVE));
    profile.push((wrist + 0.06 * k, cuff * 1.45, GLOVE));
    let start = ((glove_center - wrist - 0.06 * k) / glove_radius)
        .clamp(-1.0, 1.0)
        .acos();
    let ball_steps = 16;
    for s in 0..ball_steps {
        let a = start + (std::f32::consts::PI - start) * s as f32 / ball_steps as f32;
        profile.push((
            glove_center - glove_radius * a.cos(),
            glove_radius * a.sin(),
            GLOVE,
        ));
    }
    let segments = 28;
    let mut positions = Vec::new();
    let mut vertex_materials = Vec::new();
    let mut rows: Vec<(u32, usize)> = Vec::new(); // (first vertex, vertex count) per ring
    for &(x, r, material) in &profile {
        let first = positions.len() as u32;
        if r <= 1e-6 {
            positions.push(Vec3::new(x, 0.0, 0.0));
            vertex_materials.push(material);
            rows.push((first, 1));
            continue;
        }
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            positions.push(Vec3::new(x, r * phi.cos(), r * phi.sin()));
            vertex_materials.push(material);
        }
        rows.push((first, segments));
    }
    let mut indices = Vec::new();
    for pair in rows.windows(2) {
        let ((a, na), (b, nb)) = (pair[0], pair[1]);
        match (na, nb) {
            (1, 1) => {}
            (1, _) => {
                for s in 0..nb as u32 {
                    let t = (s + 1) % nb as u32;
                    indices.extend_from_slice(&[a, b + t, b + s]);
                }
            }
            (_, 1) => {
                for s in 0..na as u32 {
                    let t = (s + 1) % na as u32;
                    indices.extend_from_slice(&[a + s, a + t, b]);
                }
            }
            _ => {
                for s in 0..na as u32 {
                    let t = (s + 1) % na as u32;
                    indices.extend_from_slice(&[a + s, a + t, b + s, a + t, b + t, b + s]);
                }
            }
        }
    }
    // Flat tip: the last ring closes onto a pole.
    if let Some(&(last, count)) = rows.last()
        && count > 1
    {
        let pole = positions.len() as u32;
        positions.push(Vec3::new(glove_center + glove_radius, 0.0, 0.0));
        vertex_materials.push(GLOVE);
        for s in 0..count as u32 {
            let t = (s + 1) % count as u32;
            indices.extend_from_slice(&[last + s, last + t, pole]);
        }
    }
    let normals = smooth_normals(&positions, &indices);
    Mesh {
        texture: None,
        name: "builtin:arm".into(),
        positions,
        normals,
        vertex_materials,
        indices,
        materials: vec![
            Material {
                name: "sleeve".into(),
                color: [0.86, 0.2, 0.18],
            },
            Material {
                name: "skin".into(),
                color: [1.0, 0.8, 0.62],
            },
            Material {
                name: "glove".into(),
                color: [0.98, 0.98, 0.98],
            },
        ],
    }
}

fn finish(name: &str, positions: Vec<Vec3>, indices: Vec<u32>, color: [f32; 3]) -> Mesh {
    let normals = smooth_normals(&positions, &indices);
    Mesh {
        texture: None,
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

/// A point cloud as a "mesh" of degenerate triangles, one per vertex, so that the vertex
/// stage (and its capture) runs once for each point.
#[must_use]
pub fn point_cloud(vertices: &[SurfaceVertex]) -> Mesh {
    Mesh {
        texture: None,
        name: "points".into(),
        positions: vertices
            .iter()
            .map(|v| glam::Vec3::from(v.position))
            .collect(),
        normals: vertices
            .iter()
            .map(|v| glam::Vec3::from(v.normal))
            .collect(),
        vertex_materials: vec![0; vertices.len()],
        indices: (0..vertices.len() as u32).flat_map(|i| [i, i, i]).collect(),
        materials: vec![super::Material {
            name: "default".into(),
            color: super::DEFAULT_COLOR,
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
    fn arm_is_closed_lies_along_x_and_faces_outwards() {
        let arm = arm(3.0, 3.0);
        let b = arm.bounds();
        assert!(b.min.x < -0.3 && b.max.x > 6.5 && b.max.y < 0.8, "{b:?}");
        // Closed: every edge is shared by exactly two triangles (welding the repeated rings'
        // positions is not needed for that, since they are separate rings joined by quads).
        let mut edges = std::collections::HashMap::new();
        for t in arm.indices.chunks_exact(3) {
            for (a, c) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a.min(c), a.max(c))).or_insert(0) += 1;
            }
        }
        assert!(
            edges.values().all(|&n| n == 2),
            "the arm has holes or folds"
        );
        let outward = arm
            .indices
            .chunks_exact(3)
            .filter(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| arm.positions[i as usize]);
                let n = (b - a).cross(c - a);
                let center = (a + b + c) / 3.0;
                n.dot(Vec3::new(0.0, center.y, center.z)) >= -1e-6
            })
            .count();
        assert!(outward as f64 > 0.97 * arm.triangle_count() as f64);
        assert_eq!(arm.materials.len(), 3);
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
        // subdivide_to takes the fewest levels that reach the target.
        let counts: Vec<usize> = (0..4).map(|l| subdivide(&mesh, l).vertex_count()).collect();
        for target in [1, counts[1], counts[1] + 1, counts[3]] {
            let reached = subdivide_to(&mesh, target).vertex_count();
            let levels = counts.iter().position(|&c| c == reached).unwrap();
            assert!(reached >= target, "{target}: {reached}");
            assert!(
                levels == 0 || counts[levels - 1] < target,
                "{target}: {reached}"
            );
        }
    }
}
