//! Vertex normals: area-weighted smooth normals over the triangles around each position, and
//! the position groups that the GPU's recomputed-normals pass reads too.

use std::collections::HashMap;

use glam::Vec3;

/// Area-weighted smooth vertex normals, welding vertices that share a position exactly so that
/// material and texture seams do not crease the shading. Degenerate neighbourhoods get +Y.
#[must_use]
pub fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    PositionGroups::new(positions, indices).normals(positions, indices)
}

/// Which triangles touch each position: vertices at the same rest position form one group
/// (material and texture seams split vertices, not surfaces), listed in compressed rows.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionGroups {
    /// The group of each vertex.
    pub group_of_vertex: Vec<u32>,
    /// Group g's triangles are `group_triangles[group_start[g]..group_start[g + 1]]`.
    pub group_start: Vec<u32>,
    /// Triangle numbers (index / 3), in increasing order within a group.
    pub group_triangles: Vec<u32>,
}

impl PositionGroups {
    /// Groups `positions` by exact value and lists the triangles of `indices` around each.
    #[must_use]
    pub fn new(positions: &[Vec3], indices: &[u32]) -> Self {
        let mut group_of_position: HashMap<[u32; 3], u32> = HashMap::new();
        let group_of_vertex: Vec<u32> = positions
            .iter()
            .map(|p| {
                let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
                let next = group_of_position.len() as u32;
                *group_of_position.entry(key).or_insert(next)
            })
            .collect();
        let groups = group_of_position.len();
        let mut counts = vec![0u32; groups + 1];
        for triangle in indices.chunks_exact(3) {
            for &v in triangle {
                counts[group_of_vertex[v as usize] as usize + 1] += 1;
            }
        }
        for g in 0..groups {
            counts[g + 1] += counts[g];
        }
        let group_start = counts.clone();
        let mut fill = counts;
        let mut group_triangles = vec![0u32; indices.len()];
        for (t, triangle) in indices.chunks_exact(3).enumerate() {
            for &v in triangle {
                let g = group_of_vertex[v as usize] as usize;
                group_triangles[fill[g] as usize] = t as u32;
                fill[g] += 1;
            }
        }
        Self {
            group_of_vertex,
            group_start,
            group_triangles,
        }
    }

    /// Area-weighted normals of `positions` (which may be deformed), summed over each group's
    /// triangles in order, in f64; +Y where a neighbourhood has no area.
    #[must_use]
    pub fn normals(&self, positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
        let groups = self.group_start.len() - 1;
        let mut sums = vec![glam::DVec3::ZERO; groups];
        for (g, sum) in sums.iter_mut().enumerate() {
            for &t in &self.group_triangles
                [self.group_start[g] as usize..self.group_start[g + 1] as usize]
            {
                let base = t as usize * 3;
                let [a, b, c] = [0, 1, 2].map(|k| positions[indices[base + k] as usize].as_dvec3());
                // The cross product's length is twice the area: area weighting for free.
                *sum += (b - a).cross(c - a);
            }
        }
        self.group_of_vertex
            .iter()
            .map(|&g| {
                let n = sums[g as usize];
                let length = n.length();
                if length > 1e-300 {
                    (n / length).as_vec3()
                } else {
                    Vec3::Y
                }
            })
            .collect()
    }
}
