//! Writing a glTF file back with new vertex positions (and normals), everything else kept.
//!
//! Owns: [`write_deformed`]. The output is the input's own JSON with these edits only: all
//! buffers become one (the originals concatenated, each on a 16-byte boundary, so every view
//! keeps its alignment), every rewritten POSITION or NORMAL accessor reads a new tightly packed
//! float VEC3 view appended to it (min/max recomputed, any sparse part dropped; WEIGHTS that do
//! not sum to one are written normalised, as they were loaded), and images that
//! were files beside the input are embedded, so the output stands alone wherever it is written
//! (in a GLB, data-URI images move into the binary chunk too).
//! `.gltf` output holds the buffer as a base64 data URI; `.glb` output in its BIN chunk.
//! Invariants: nothing is written unless the whole file is ready; an accessor shared by several
//! drawn primitives is written once (the first instance's values, with a warning when another
//! instance deformed differently).

use std::path::Path;

use base64::Engine;
use glam::DVec3;
use serde_json::{Value, json};

use super::GltfFile;
use super::model::GltfModel;
use crate::{Error, Result, output};

/// New values for one accessor: `width` floats per element.
struct Rewrite {
    accessor: usize,
    width: usize,
    values: Vec<f32>,
}

/// The normalised weights of a primitive's `WEIGHTS_0`/`WEIGHTS_1` accessors, when any of its
/// vertices' weights do not sum to one (the loader normalised them; the file then says so too,
/// so that the validator finds no `ACCESSOR_WEIGHTS_NON_NORMALIZED`).
fn normalised_weights(
    file: &GltfFile,
    primitive: &gltf::Primitive<'_>,
    field: &str,
) -> Result<Vec<Rewrite>> {
    let sets: Vec<(usize, Vec<f64>)> = (0..2)
        .filter_map(|set| {
            primitive
                .get(&gltf::Semantic::Weights(set))
                .map(|a| (set, a.index()))
        })
        .map(|(set, index)| {
            super::accessor::read(file, index, &format!("{field}.attributes.WEIGHTS_{set}"))
                .map(|e| (index, e.values))
        })
        .collect::<Result<_>>()?;
    let Some(count) = sets.first().map(|s| s.1.len() / 4) else {
        return Ok(Vec::new());
    };
    let sums: Vec<f64> = (0..count)
        .map(|v| {
            sets.iter()
                .map(|s| s.1[4 * v..4 * v + 4].iter().sum::<f64>())
                .sum()
        })
        .collect();
    if sums.iter().all(|s| (s - 1.0).abs() <= 1e-6 || *s <= 0.0) {
        return Ok(Vec::new());
    }
    Ok(sets
        .into_iter()
        .map(|(accessor, values)| Rewrite {
            accessor,
            width: 4,
            values: values
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let sum = sums[i / 4];
                    (if sum > 0.0 { w / sum } else { *w }) as f32
                })
                .collect(),
        })
        .collect())
}

pub(super) fn pad_to(data: &mut Vec<u8>, alignment: usize) {
    while !data.len().is_multiple_of(alignment) {
        data.push(0);
    }
}

/// Writes `file` to `out` (`.gltf` or `.glb`) with each drawn primitive's positions (and, when
/// given, normals) replaced by `positions` (`normals`), one per model vertex in glTF order,
/// in the file's own space (each primitive's node space, before its node's transform).
pub fn write_deformed(
    file: &GltfFile,
    model: &GltfModel,
    positions: &[DVec3],
    normals: Option<&[DVec3]>,
    out: &Path,
) -> Result<()> {
    let name = file.path.display().to_string();
    let mut doc: Value = serde_json::from_slice(&file.json)
        .map_err(|e| Error::field(&name, "(document)", format!("not JSON: {e}")))?;
    let mut rewrites: Vec<Rewrite> = Vec::new();
    let (mut shared, mut normalised) = (0usize, 0usize);
    for p in &model.primitives {
        let range = p.first_vertex..p.first_vertex + p.vertex_count;
        let mut add = |accessor: usize, values: &[DVec3]| {
            let values: Vec<f32> = values.iter().flat_map(|v| v.as_vec3().to_array()).collect();
            if let Some(first) = rewrites.iter().find(|r| r.accessor == accessor) {
                // Two primitives of one node may share an accessor and agree; two instances of a
                // mesh under different nodes or poses need not.
                if first.values != values {
                    shared += 1;
                }
                return;
            }
            rewrites.push(Rewrite {
                accessor,
                width: 3,
                values,
            });
        };
        add(p.position_accessor, &positions[range.clone()]);
        if let (Some(n), Some(accessor)) = (normals, p.normal_accessor) {
            add(accessor, &n[range]);
        }
        let primitive = file
            .document
            .meshes()
            .nth(p.mesh)
            .and_then(|m| m.primitives().nth(p.primitive));
        if let Some(primitive) = primitive {
            let field = format!("meshes[{}].primitives[{}]", p.mesh, p.primitive);
            for rewrite in normalised_weights(file, &primitive, &field)? {
                if !rewrites.iter().any(|r| r.accessor == rewrite.accessor) {
                    normalised += 1;
                    rewrites.push(rewrite);
                }
            }
        }
    }
    if normalised > 0 {
        log::info!(
            "{name}: {normalised} weights accessor(s) written normalised, as they were loaded"
        );
    }
    if shared > 0 {
        log::warn!(
            "{name}: {shared} accessor(s) are drawn by more than one node, deformed differently; each keeps its first instance's deformation"
        );
    }
    // One buffer: the originals, then the new views.
    let mut data: Vec<u8> = Vec::new();
    let mut bases = Vec::with_capacity(file.buffers.len());
    for buffer in &file.buffers {
        pad_to(&mut data, 16);
        bases.push(data.len());
        data.extend_from_slice(buffer);
    }
    let views = doc["bufferViews"].as_array_mut();
    if let Some(views) = views {
        for view in views.iter_mut() {
            let buffer = view["buffer"].as_u64().unwrap_or(0) as usize;
            let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(offset + bases.get(buffer).copied().unwrap_or(0));
        }
    }
    for rewrite in &rewrites {
        pad_to(&mut data, 16);
        let offset = data.len();
        for c in &rewrite.values {
            data.extend_from_slice(&c.to_le_bytes());
        }
        let view_index = doc["bufferViews"].as_array().map_or(0, Vec::len);
        if !doc["bufferViews"].is_array() {
            doc["bufferViews"] = json!([]);
        }
        if let Some(views) = doc["bufferViews"].as_array_mut() {
            views.push(json!({
                "buffer": 0,
                "byteOffset": offset,
                "byteLength": rewrite.values.len() * 4,
                "target": 34962,
            }));
        }
        let (mut min, mut max) = (
            vec![f32::INFINITY; rewrite.width],
            vec![f32::NEG_INFINITY; rewrite.width],
        );
        for v in rewrite.values.chunks_exact(rewrite.width) {
            for c in 0..rewrite.width {
                min[c] = min[c].min(v[c]);
                max[c] = max[c].max(v[c]);
            }
        }
        let accessor = &mut doc["accessors"][rewrite.accessor];
        let object = accessor.as_object_mut().ok_or_else(|| {
            Error::field(
                &name,
                format!("accessors[{}]", rewrite.accessor),
                "not an object",
            )
        })?;
        object.remove("sparse");
        object.remove("byteOffset");
        object.remove("normalized");
        object.insert("bufferView".into(), json!(view_index));
        object.insert("componentType".into(), json!(5126));
        object.insert("min".into(), json!(min));
        object.insert("max".into(), json!(max));
    }
    let binary = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    embed_images(file, &mut doc, &mut data, binary)?;
    pad_to(&mut data, 4);
    let mut buffer = json!({ "byteLength": data.len() });
    if !binary {
        buffer["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&data)
        ));
    }
    doc["buffers"] = json!([buffer]);
    let text = serde_json::to_vec(&doc)
        .map_err(|e| Error::Invalid(format!("cannot write {}: {e}", out.display())))?;
    let bytes = if binary { glb(text, data) } else { text };
    output::write_bytes(out, &bytes)
}

/// Images that are files beside the input become views of the one buffer, and so do data-URI
/// images in a GLB (which should hold its data in its binary chunk).
fn embed_images(file: &GltfFile, doc: &mut Value, data: &mut Vec<u8>, binary: bool) -> Result<()> {
    let folder = file
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let count = doc["images"].as_array().map_or(0, Vec::len);
    for i in 0..count {
        let Some(uri) = doc["images"][i]["uri"].as_str().map(str::to_owned) else {
            continue;
        };
        let field = format!("images[{i}]");
        let (bytes, mime) = if let Some(rest) = uri.strip_prefix("data:") {
            if !binary {
                continue;
            }
            let mime = rest
                .split([';', ','])
                .next()
                .unwrap_or("image/png")
                .to_owned();
            (super::load_uri(file, &folder, &uri, &field)?, mime)
        } else {
            // The buffers' rules: a file in the glTF file's folder or below it.
            let bytes = super::load_uri(file, &folder, &uri, &field)?;
            let mime = if uri.to_ascii_lowercase().ends_with(".png") {
                "image/png"
            } else {
                "image/jpeg"
            };
            (bytes, mime.to_owned())
        };
        pad_to(data, 16);
        let offset = data.len();
        data.extend_from_slice(&bytes);
        let view = doc["bufferViews"].as_array().map_or(0, Vec::len);
        if let Some(views) = doc["bufferViews"].as_array_mut() {
            views.push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() }));
        }
        if let Some(image) = doc["images"][i].as_object_mut() {
            image.remove("uri");
            image.insert("bufferView".into(), json!(view));
            image.insert("mimeType".into(), json!(mime));
        }
    }
    Ok(())
}

/// A GLB container of `json` and `bin` (glTF 2.0 §4.4: chunks padded to 4 bytes, JSON with
/// spaces, BIN with zeros).
pub(super) fn glb(mut json: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    pad_to(&mut bin, 4);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
