//! Triangle meshes: the [`Mesh`] every renderer and deformer consumes, its bounds and surface,
//! OBJ + MTL loading ([`obj`]) and vertex normals ([`normals`]).
//!
//! A [`Mesh`] is what the renderer and the deformers consume: one entry per unique
//! (position, normal, material) corner of the file, counter-clockwise triangles, finite values,
//! indices in range and unit normals. Loading never panics: the text is scanned first for
//! line-accurate errors (see [`obj_text`]), MTL colour lines are checked before tobj sees them
//! (tobj 4.0.5 panics on `Ka 1 0`), and tobj itself runs under `catch_unwind` as a backstop.

pub mod edges;
pub mod generate;
pub mod morph;
pub mod normals;
pub mod obj;
pub mod obj_text;

use std::collections::HashMap;

use glam::Vec3;

pub use normals::{PositionGroups, smooth_normals};
pub use obj::{LoadedMesh, load_obj, load_obj_from_text, load_obj_text, read_text};

/// Colour used for faces whose material is missing or undefined.
pub const DEFAULT_COLOR: [f32; 3] = [0.8, 0.8, 0.8];

/// Positions closer than this share of the bounds' diagonal count as one when
/// [`Mesh::is_closed`] welds a surface (a UV sphere's seam is 1e-7 apart, not equal).
pub const WELD_TOLERANCE: f32 = 1e-6;

/// A material: its name and diffuse (`Kd`) colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The `newmtl` name.
    pub name: String,
    /// The diffuse colour in 0..1.
    pub color: [f32; 3],
}

/// `values` renumbered by `remap` (old index -> new, as [`Mesh::optimize_vertex_order`] gives).
#[must_use]
pub fn permute<T: Copy + Default>(values: &[T], remap: &[u32]) -> Vec<T> {
    let mut out = vec![T::default(); values.len()];
    for (old, &new) in remap.iter().enumerate() {
        out[new as usize] = values[old];
    }
    out
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The smallest coordinates.
    pub min: Vec3,
    /// The largest coordinates.
    pub max: Vec3,
}

impl Bounds {
    /// The bounds of `points`, or `None` when there are none.
    pub fn of(points: impl IntoIterator<Item = Vec3>) -> Option<Bounds> {
        let mut iter = points.into_iter();
        let first = iter.next()?;
        let (min, max) = iter.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
        Some(Bounds { min, max })
    }

    /// The middle of the box.
    #[must_use]
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// The length of the box's diagonal.
    #[must_use]
    pub fn diagonal(&self) -> f32 {
        (self.max - self.min).length()
    }

    /// The eight corners, corner `k` taking the maximum along axis `a` where bit `a` of `k` is set.
    #[must_use]
    pub fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|k| {
            Vec3::select(
                glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                self.max,
                self.min,
            )
        })
    }
}

/// One vertex of a surface as the GPU reads it (binding 0): position and unit normal.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SurfaceVertex {
    /// Where the vertex is.
    pub position: [f32; 3],
    /// Its unit normal.
    pub normal: [f32; 3],
}

impl SurfaceVertex {
    /// Vertices from f64 positions and normals (a reference deformer's output), paired in order.
    #[must_use]
    pub fn from_f64(positions: &[glam::DVec3], normals: &[glam::DVec3]) -> Vec<Self> {
        positions
            .iter()
            .zip(normals)
            .map(|(p, n)| Self {
                position: p.as_vec3().to_array(),
                normal: n.as_vec3().to_array(),
            })
            .collect()
    }
}

/// A drawable, validated triangle mesh.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Where it came from (a path or a built-in name), for messages.
    pub name: String,
    /// Rest position of each vertex.
    pub positions: Vec<Vec3>,
    /// Unit rest normal of each vertex.
    pub normals: Vec<Vec3>,
    /// Index into `materials` of each vertex.
    pub vertex_materials: Vec<u32>,
    /// Triangle list, three indices per counter-clockwise triangle.
    pub indices: Vec<u32>,
    /// Materials; always at least one.
    pub materials: Vec<Material>,
    /// A base-colour texture and each vertex's coordinate in it (a glTF model's), if any.
    pub texture: Option<Box<MeshTexture>>,
}

/// A base-colour texture over a mesh: the image, where each vertex samples it, and which
/// materials use it (the others keep their plain colour). Texels are shown as stored, as the
/// material colours are.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshTexture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// RGBA8 texels, row by row from the top.
    pub rgba: Vec<u8>,
    /// Each vertex's texture coordinate (glTF's: u right, v down, repeating).
    pub texcoords: Vec<[f32; 2]>,
    /// Per material, whether it is textured.
    pub textured: Vec<bool>,
}

impl Mesh {
    /// The number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// The number of triangles.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Bounds of the rest positions (a validated mesh is never empty).
    #[must_use]
    pub fn bounds(&self) -> Bounds {
        Bounds::of(self.positions.iter().copied()).unwrap_or(Bounds {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
        })
    }

    /// The rest surface in the GPU's vertex layout.
    #[must_use]
    pub fn surface(&self) -> Vec<SurfaceVertex> {
        self.positions
            .iter()
            .zip(&self.normals)
            .map(|(p, n)| SurfaceVertex {
                position: p.to_array(),
                normal: n.to_array(),
            })
            .collect()
    }

    /// Reorders triangles for the post-transform vertex cache and then vertices for fetch
    /// locality (meshopt). lavapipe's cache is direct-mapped on index mod 256, so indices that
    /// rise with the triangle order keep hits high. The surface is unchanged: only the order
    /// of triangles and vertices (and with it the vertex numbering) is. Returns the new index
    /// of each old vertex (`None`: the numbering is kept), for data that rides on the vertices.
    pub fn optimize_vertex_order(&mut self) -> Option<Vec<u32>> {
        let n = self.vertex_count();
        let indices = meshopt::optimize_vertex_cache(&self.indices, n);
        let remap = meshopt::optimize_vertex_fetch_remap(&indices, n);
        if remap.len() != n || remap.iter().any(|&r| r as usize >= n) {
            // Unreferenced vertices: keep the vertex numbering, use the better triangle order.
            self.indices = indices;
            return None;
        }
        self.positions = permute(&self.positions, &remap);
        self.normals = permute(&self.normals, &remap);
        self.vertex_materials = permute(&self.vertex_materials, &remap);
        if let Some(texture) = &mut self.texture {
            texture.texcoords = permute(&texture.texcoords, &remap);
        }
        self.indices = indices.iter().map(|&i| remap[i as usize]).collect();
        Some(remap)
    }

    /// Whether the surface is closed and consistently wound: with vertices within
    /// [`WELD_TOLERANCE`] of the diagonal of each other welded, every edge a triangle runs along
    /// is also run along the other way by another. (An edge shared by more than two triangles,
    /// as five of the article's car are, does not open it.) Only a closed surface hides its back
    /// faces, so only a closed mesh may be drawn with back faces culled; an open one (a sheet, a
    /// shell with holes, a triangle turned inside out) is drawn two-sided.
    #[must_use]
    pub fn is_closed(&self) -> bool {
        let ids: Vec<u64> = self.welded_ids().into_iter().map(u64::from).collect();
        let mut edges: Vec<u64> = Vec::with_capacity(self.indices.len());
        for t in self.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| ids[t[k] as usize]);
            if a == b || b == c || c == a {
                continue;
            }
            edges.extend([(a << 32) | b, (b << 32) | c, (c << 32) | a]);
        }
        if edges.is_empty() {
            return false;
        }
        edges.sort_unstable();
        edges
            .iter()
            .all(|&e| edges.binary_search(&e.rotate_right(32)).is_ok())
    }

    /// One id per vertex, equal for vertices within [`WELD_TOLERANCE`] of the diagonal of each
    /// other (a position split by normals, materials or a UV seam is one point of the surface).
    /// Ids are numbered in the order positions first appear.
    #[must_use]
    pub fn welded_ids(&self) -> Vec<u32> {
        let bounds = self.bounds();
        let cell = (bounds.diagonal() * WELD_TOLERANCE).max(f32::MIN_POSITIVE);
        let mut welded: HashMap<[i64; 3], u32> = HashMap::with_capacity(self.positions.len());
        self.positions
            .iter()
            .map(|p| {
                let key = ((*p - bounds.min) / cell)
                    .round()
                    .to_array()
                    .map(|c| c as i64);
                let next = welded.len() as u32;
                *welded.entry(key).or_insert(next)
            })
            .collect()
    }

    /// `meshes` as one mesh named `name`: their vertices one after another, each triangle's
    /// indices moved with its mesh's vertices, each mesh's materials after the ones before.
    /// Refuses textured meshes (a mesh holds one texture) and more vertices than `u32` indexes.
    pub fn merged(name: &str, meshes: &[&Mesh]) -> crate::Result<Mesh> {
        if let Some(textured) = meshes.iter().find(|m| m.texture.is_some()) {
            return Err(crate::Error::Invalid(format!(
                "{}: a textured mesh cannot be merged with others (one mesh holds one texture)",
                textured.name
            )));
        }
        let vertices: usize = meshes.iter().map(|m| m.vertex_count()).sum();
        if u32::try_from(vertices).is_err() {
            return Err(crate::Error::Limit(format!(
                "{name}: {vertices} vertices are more than 32-bit indices reach"
            )));
        }
        let mut out = Mesh {
            name: name.to_string(),
            positions: Vec::with_capacity(vertices),
            normals: Vec::with_capacity(vertices),
            vertex_materials: Vec::with_capacity(vertices),
            indices: Vec::with_capacity(meshes.iter().map(|m| m.indices.len()).sum()),
            materials: Vec::new(),
            texture: None,
        };
        for mesh in meshes {
            let (first_vertex, first_material) =
                (out.positions.len() as u32, out.materials.len() as u32);
            out.positions.extend_from_slice(&mesh.positions);
            out.normals.extend_from_slice(&mesh.normals);
            out.vertex_materials
                .extend(mesh.vertex_materials.iter().map(|m| m + first_material));
            out.indices
                .extend(mesh.indices.iter().map(|i| i + first_vertex));
            out.materials.extend_from_slice(&mesh.materials);
        }
        Ok(out)
    }

    /// The colour of each vertex, from its material.
    #[must_use]
    pub fn vertex_colors(&self) -> Vec<[f32; 3]> {
        self.vertex_materials
            .iter()
            .map(|&m| self.materials[m as usize].color)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed tetrahedron at `offset` in one colour.
    fn tetrahedron(offset: Vec3, color: [f32; 3]) -> Mesh {
        let positions: Vec<Vec3> = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z]
            .iter()
            .map(|&p| p + offset)
            .collect();
        Mesh {
            name: "tetrahedron".into(),
            normals: vec![Vec3::Y; 4],
            vertex_materials: vec![0; 4],
            positions,
            indices: vec![0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3],
            materials: vec![Material {
                name: "m".into(),
                color,
            }],
            texture: None,
        }
    }

    #[test]
    fn merged_meshes_keep_every_triangle_and_colour_in_place() {
        let a = tetrahedron(Vec3::ZERO, [1.0, 0.0, 0.0]);
        let b = tetrahedron(Vec3::new(5.0, 0.0, 0.0), [0.1, 0.9, 0.2]);
        let merged = Mesh::merged("ab", &[&a, &b]).unwrap();
        assert_eq!(merged.vertex_count(), a.vertex_count() + b.vertex_count());
        assert_eq!(
            merged.triangle_count(),
            a.triangle_count() + b.triangle_count()
        );
        let corner = |m: &Mesh, t: usize, k: usize| m.positions[m.indices[3 * t + k] as usize];
        for t in 0..b.triangle_count() {
            for k in 0..3 {
                assert_eq!(corner(&merged, a.triangle_count() + t, k), corner(&b, t, k));
            }
        }
        let colors = merged.vertex_colors();
        assert_eq!(&colors[..a.vertex_count()], a.vertex_colors().as_slice());
        assert_eq!(&colors[a.vertex_count()..], b.vertex_colors().as_slice());
        assert!(a.is_closed() && merged.is_closed());
    }
}
