//! An animation as a glTF file that plays in other tools (`crusher animate --export`).
//!
//! Owns: [`write_animation`]. The choice: one mesh whose first frame is the base and every later
//! frame a morph target (POSITION and NORMAL deltas), played by a `weights` animation with
//! `STEP` keys at each frame's time that turn exactly one target fully on. One mesh keeps the
//! model one object (in Blender, one mesh with a shape key per frame), its triangles and
//! materials stored once; per-frame meshes shown by animated scales would store the triangles
//! once per frame and make as many objects. The model's materials become glTF materials with the
//! toon colours as `baseColorFactor` (one primitive per material, sharing the vertex data), and a
//! textured model keeps its texture (as PNG) and texture coordinates.
//! Invariants: every accessor that needs `min`/`max` has them; frames are the model's vertices
//! in its vertex order, scene space; nothing is written unless the whole file is ready.

use std::path::Path;

use base64::Engine;
use serde_json::{Value, json};

use super::write::{glb, pad_to};
use crate::mesh::{Mesh, SurfaceVertex};
use crate::{Error, Result, output};

/// The most frames one export takes (each frame is a morph target, and the weights animation
/// grows with the square of the count).
pub const MAX_EXPORT_FRAMES: usize = 2000;

struct Builder {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    /// Appends `values` (floats) as an accessor of `kind` (`VEC3`, `SCALAR`), with min/max.
    fn floats(&mut self, values: &[f32], width: usize, kind: &str, target: Option<u32>) -> usize {
        pad_to(&mut self.data, 16);
        let offset = self.data.len();
        for v in values {
            self.data.extend_from_slice(&v.to_le_bytes());
        }
        let (mut min, mut max) = (vec![f32::INFINITY; width], vec![f32::NEG_INFINITY; width]);
        for row in values.chunks_exact(width) {
            for c in 0..width {
                min[c] = min[c].min(row[c]);
                max[c] = max[c].max(row[c]);
            }
        }
        let mut view = json!({ "buffer": 0, "byteOffset": offset, "byteLength": values.len() * 4 });
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.views.push(view);
        self.accessors.push(json!({
            "bufferView": self.views.len() - 1,
            "componentType": 5126,
            "count": values.len() / width,
            "type": kind,
            "min": min,
            "max": max,
        }));
        self.accessors.len() - 1
    }

    /// Appends `texture` as a PNG; returns its buffer view.
    fn png(&mut self, texture: &crate::mesh::MeshTexture) -> Result<usize> {
        let image = image::RgbaImage::from_raw(texture.width, texture.height, texture.rgba.clone())
            .ok_or_else(|| Error::Invalid("a texture's texels do not fill its size".into()))?;
        let mut png = std::io::Cursor::new(Vec::new());
        image
            .write_to(&mut png, image::ImageFormat::Png)
            .map_err(|e| Error::Invalid(format!("cannot encode the texture as PNG: {e}")))?;
        pad_to(&mut self.data, 16);
        let offset = self.data.len();
        self.data.extend_from_slice(png.get_ref());
        self.views.push(json!({
            "buffer": 0, "byteOffset": offset, "byteLength": png.get_ref().len()
        }));
        Ok(self.views.len() - 1)
    }

    fn indices(&mut self, indices: &[u32]) -> usize {
        pad_to(&mut self.data, 16);
        let offset = self.data.len();
        for i in indices {
            self.data.extend_from_slice(&i.to_le_bytes());
        }
        self.views.push(json!({
            "buffer": 0, "byteOffset": offset, "byteLength": indices.len() * 4, "target": 34963
        }));
        self.accessors.push(json!({
            "bufferView": self.views.len() - 1,
            "componentType": 5125,
            "count": indices.len(),
            "type": "SCALAR",
        }));
        self.accessors.len() - 1
    }
}

fn flat(vertices: &[SurfaceVertex], normal: bool) -> Vec<f32> {
    vertices
        .iter()
        .flat_map(|v| if normal { v.normal } else { v.position })
        .collect()
}

fn delta(frame: &[SurfaceVertex], base: &[SurfaceVertex], normal: bool) -> Vec<f32> {
    flat(frame, normal)
        .iter()
        .zip(flat(base, normal))
        .map(|(a, b)| a - b)
        .collect()
}

/// One object of an export: its model and its frames (each the model's deformed vertices, in
/// its vertex order, scene space).
pub struct ExportObject<'a> {
    /// Names its node and mesh.
    pub name: &'a str,
    /// Its triangles, materials and texture.
    pub mesh: &'a Mesh,
    /// Its surface at each frame.
    pub frames: &'a [Vec<SurfaceVertex>],
}

/// Writes `frames` (each the model's deformed vertices, in `mesh`'s vertex order) played at
/// `fps` to `out` (`.gltf` or `.glb`); `name` names the node, mesh and animation.
pub fn write_animation(
    mesh: &Mesh,
    frames: &[Vec<SurfaceVertex>],
    fps: f64,
    name: &str,
    out: &Path,
) -> Result<()> {
    write_objects(&[ExportObject { name, mesh, frames }], fps, name, out)
}

/// Writes `objects`, a node and mesh each, played at `fps` by one animation named `name`
/// (none for a single frame) to `out` (`.gltf` or `.glb`). Every object has the same number of
/// frames.
pub fn write_objects(objects: &[ExportObject], fps: f64, name: &str, out: &Path) -> Result<()> {
    let Some(frame_count) = objects.first().map(|o| o.frames.len()) else {
        return Err(Error::Invalid("an export needs at least one object".into()));
    };
    if frame_count == 0 {
        return Err(Error::Invalid("an export needs at least one frame".into()));
    }
    if frame_count > MAX_EXPORT_FRAMES {
        return Err(Error::Invalid(format!(
            "--export of {frame_count} frames: crusher exports at most {MAX_EXPORT_FRAMES}"
        )));
    }
    for object in objects {
        if object.frames.len() != frame_count
            || object
                .frames
                .iter()
                .any(|f| f.len() != object.mesh.vertex_count())
        {
            return Err(Error::Invalid(format!(
                "every exported frame of {} must have the model's vertices, and every object as many frames",
                object.name
            )));
        }
    }
    let mut b = Builder {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut materials: Vec<Value> = Vec::new();
    let mut images = Vec::new();
    let mut target_counts = Vec::new();
    for (index, object) in objects.iter().enumerate() {
        let (mesh, frames) = (object.mesh, object.frames);
        let base = &frames[0];
        let position = b.floats(&flat(base, false), 3, "VEC3", Some(34962));
        let normal = b.floats(&flat(base, true), 3, "VEC3", Some(34962));
        let targets: Vec<Value> = frames[1..]
            .iter()
            .map(|frame| {
                let p = b.floats(&delta(frame, base, false), 3, "VEC3", Some(34962));
                let n = b.floats(&delta(frame, base, true), 3, "VEC3", Some(34962));
                json!({ "POSITION": p, "NORMAL": n })
            })
            .collect();
        // The base-colour texture, re-encoded as PNG, and every vertex's coordinate in it.
        let texcoord = match &mesh.texture {
            Some(texture) => {
                let uv: Vec<f32> = texture.texcoords.iter().flatten().copied().collect();
                Some(b.floats(&uv, 2, "VEC2", Some(34962)))
            }
            None => None,
        };
        let image = match &mesh.texture {
            Some(texture) => {
                images.push(b.png(texture)?);
                Some(images.len() - 1)
            }
            None => None,
        };
        let first_material = materials.len();
        let mut primitives = Vec::new();
        for (m, _) in mesh.materials.iter().enumerate() {
            let indices: Vec<u32> = mesh
                .indices
                .chunks_exact(3)
                .filter(|t| mesh.vertex_materials[t[0] as usize] as usize == m)
                .flatten()
                .copied()
                .collect();
            if indices.is_empty() {
                continue;
            }
            let accessor = b.indices(&indices);
            let mut primitive = json!({
                "attributes": { "POSITION": position, "NORMAL": normal },
                "indices": accessor,
                "material": first_material + m,
            });
            if let Some(uv) = texcoord {
                primitive["attributes"]["TEXCOORD_0"] = json!(uv);
            }
            if !targets.is_empty() {
                primitive["targets"] = json!(targets);
            }
            primitives.push(primitive);
        }
        materials.extend(mesh.materials.iter().enumerate().map(|(i, m)| {
            let mut material = json!({
                "name": m.name,
                "pbrMetallicRoughness": {
                    "baseColorFactor": [m.color[0], m.color[1], m.color[2], 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 1.0,
                },
                "doubleSided": true,
            });
            let textured = mesh
                .texture
                .as_ref()
                .is_some_and(|t| t.textured.get(i).copied().unwrap_or(false));
            if let (true, Some(image)) = (textured, image) {
                material["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": image });
            }
            material
        }));
        let mut mesh_json = json!({ "name": object.name, "primitives": primitives });
        if !targets.is_empty() {
            mesh_json["weights"] = json!(vec![0.0; targets.len()]);
        }
        meshes.push(mesh_json);
        nodes.push(json!({ "name": object.name, "mesh": index }));
        target_counts.push(targets.len());
    }
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": concat!("crusher ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "nodes": (0..objects.len()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "materials": materials,
    });
    if frame_count > 1 {
        let count = frame_count - 1;
        // Each key at or just before its frame's time in f32, so that a player sampling at the
        // frame's time in f64 is already on it.
        let times: Vec<f32> = (0..frame_count)
            .map(|k| {
                let t = k as f64 / fps;
                let t32 = t as f32;
                if f64::from(t32) > t {
                    t32.next_down()
                } else {
                    t32
                }
            })
            .collect();
        let mut weights = vec![0.0f32; frame_count * count];
        for k in 1..frame_count {
            weights[k * count + (k - 1)] = 1.0;
        }
        let input = b.floats(&times, 1, "SCALAR", None);
        // Every object's weights are the same keys: one sampler serves them all.
        debug_assert!(target_counts.iter().all(|&c| c == count));
        let output = b.floats(&weights, 1, "SCALAR", None);
        let samplers = vec![json!({ "input": input, "output": output, "interpolation": "STEP" })];
        let channels: Vec<Value> = (0..objects.len())
            .map(|node| json!({ "sampler": 0, "target": { "node": node, "path": "weights" } }))
            .collect();
        doc["animations"] = json!([{
            "name": name,
            "samplers": samplers,
            "channels": channels,
        }]);
    }
    if !images.is_empty() {
        doc["images"] = json!(
            images
                .iter()
                .map(|view| json!({ "bufferView": view, "mimeType": "image/png" }))
                .collect::<Vec<_>>()
        );
        doc["samplers"] =
            json!([{ "magFilter": 9729, "minFilter": 9729, "wrapS": 10497, "wrapT": 10497 }]);
        doc["textures"] = json!(
            (0..images.len())
                .map(|i| json!({ "source": i, "sampler": 0 }))
                .collect::<Vec<_>>()
        );
    }
    doc["meshes"] = json!(meshes);
    doc["bufferViews"] = json!(b.views);
    doc["accessors"] = json!(b.accessors);
    pad_to(&mut b.data, 4);
    let binary = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    let mut buffer = json!({ "byteLength": b.data.len() });
    if !binary {
        buffer["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&b.data)
        ));
    }
    doc["buffers"] = json!([buffer]);
    let text = serde_json::to_vec(&doc)
        .map_err(|e| Error::Invalid(format!("cannot write {}: {e}", out.display())))?;
    output::write_bytes(out, &if binary { glb(text, b.data) } else { text })
}
