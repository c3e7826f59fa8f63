//! The edges of a surface for its silhouette: each triangle with, across each of its edges,
//! the far vertex of a neighbouring triangle, as `TRIANGLE_LIST_WITH_ADJACENCY` lists them.
//! An open mesh has no inside for an inverted hull to outline, so its outline is drawn from
//! these: the boundary edges and the edges where the surface turns away from the viewer.
//!
//! Invariants: neighbours are found on welded positions ([`Mesh::welded_ids`]), so an edge
//! split by normals, materials or UV seams still has its neighbour; an edge with none (the
//! boundary) names the edge's own first vertex as its neighbour, a mark the geometry shader
//! reads as "boundary" (the two clip positions are bitwise equal). Triangles degenerate once
//! welded are left out: they draw nothing.

use super::Mesh;

/// The slots of one triangle's six adjacency indices that hold its own vertices (the others,
/// between them, hold each edge's neighbour).
const OWN_SLOTS: [usize; 3] = [0, 2, 4];

impl Mesh {
    /// Six indices per drawn triangle, `[v0, n01, v1, n12, v2, n20]`: the triangle's vertices
    /// and, between them, the far vertex of a triangle across that edge (running it either
    /// way; the first in triangle order where more than one shares it) or, on the boundary,
    /// the edge's first vertex again. Deterministic: the same mesh gives the same list.
    #[must_use]
    pub fn adjacency_indices(&self) -> Vec<u32> {
        let ids = self.welded_ids();
        let triangles: Vec<[u32; 3]> = self
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .filter(|t| {
                let [a, b, c] = t.map(|v| ids[v as usize]);
                a != b && b != c && c != a
            })
            .collect();
        // Every edge once per triangle, keyed by its welded ends in either order; equal keys
        // sort together, in triangle order.
        let mut edges: Vec<(u64, u32, u8)> = Vec::with_capacity(triangles.len() * 3);
        for (t, triangle) in triangles.iter().enumerate() {
            for k in 0..3 {
                let a = ids[triangle[k] as usize];
                let b = ids[triangle[(k + 1) % 3] as usize];
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                edges.push((key, t as u32, k as u8));
            }
        }
        edges.sort_unstable();
        let mut out: Vec<u32> = triangles
            .iter()
            .flat_map(|t| [t[0], t[0], t[1], t[1], t[2], t[2]])
            .collect();
        for group in edges.chunk_by(|x, y| x.0 == y.0) {
            for &(_, t, k) in group {
                let Some(&(_, other, other_k)) = group.iter().find(|e| e.1 != t) else {
                    continue; // the boundary: the slot already holds the edge's first vertex
                };
                let far = triangles[other as usize][(usize::from(other_k) + 2) % 3];
                out[t as usize * 6 + OWN_SLOTS[usize::from(k)] + 1] = far;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::Mesh;
    use crate::mesh::Material;

    fn mesh(positions: &[[f32; 3]], indices: &[u32]) -> Mesh {
        let positions: Vec<Vec3> = positions.iter().map(|p| Vec3::from_array(*p)).collect();
        Mesh {
            normals: vec![Vec3::Z; positions.len()],
            vertex_materials: vec![0; positions.len()],
            positions,
            indices: indices.to_vec(),
            name: "test".into(),
            materials: vec![Material {
                name: "m".into(),
                color: [1.0; 3],
            }],
            texture: None,
        }
    }

    #[test]
    fn a_lone_triangle_is_all_boundary() {
        let m = mesh(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[0, 1, 2],
        );
        assert_eq!(m.adjacency_indices(), vec![0, 0, 1, 1, 2, 2]);
    }

    /// A unit square's corners:
    /// 0 1
    /// 3 2
    const SQUARE: [[f32; 3]; 4] = [
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ];

    #[test]
    fn two_triangles_of_a_square_see_each_other_across_the_diagonal() {
        // Triangles 0-3-2 and 0-2-1 share 0-2.
        let m = mesh(&SQUARE, &[0, 3, 2, 0, 2, 1]);
        assert_eq!(
            m.adjacency_indices(),
            vec![0, 0, 3, 3, 2, 1, /* second */ 0, 3, 2, 2, 1, 1]
        );
    }

    #[test]
    fn split_vertices_are_welded_and_degenerate_triangles_dropped() {
        // The square again with vertex 0 split (4 is 0's twin) and a welded-degenerate triangle.
        let mut p = SQUARE.to_vec();
        p.push(SQUARE[0]);
        let m = mesh(&p, &[0, 3, 2, 4, 2, 1, 0, 4, 1]);
        let adjacency = m.adjacency_indices();
        assert_eq!(adjacency.len(), 12);
        assert_eq!(
            adjacency[5], 1,
            "across 2-0 the second triangle's far vertex"
        );
        assert_eq!(
            adjacency[7], 3,
            "across 4-2 the first triangle's far vertex"
        );
    }

    #[test]
    fn a_closed_tetrahedron_has_a_neighbour_across_every_edge() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let m = mesh(&p, &[0, 2, 1, 0, 1, 3, 1, 2, 3, 2, 0, 3]);
        assert!(m.is_closed());
        let adjacency = m.adjacency_indices();
        for (t, six) in adjacency.chunks_exact(6).enumerate() {
            for k in 0..3 {
                let (own, far) = (six[2 * k], six[2 * k + 1]);
                let triangle = [six[0], six[2], six[4]];
                assert_ne!(far, own, "triangle {t} edge {k} has a neighbour");
                assert!(
                    !triangle.contains(&far),
                    "the far vertex is off the triangle"
                );
            }
        }
    }
}
