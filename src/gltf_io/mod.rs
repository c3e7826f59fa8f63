//! glTF 2.0 in and out: `.gltf` (with data-URI or `.bin` buffers) and `.glb` files.
//!
//! Owns: [`GltfFile`] (the validated document and its resolved buffers), accessor reading
//! ([`accessor`]), the model it holds as crusher's domain objects ([`model`]: the default
//! scene's triangles, materials, skeleton, skin and animations, from `nodes` (the walk of the
//! node tree), `rig` and `morph`), the way back from scene space to the file's ([`unpose`])
//! and writing deformed copies back ([`mod@write`]). The document's JSON and validation come
//! from the `gltf` crate; buffers and accessors are read here, so every byte range is checked
//! and every error names the file and the glTF path
//! (`meshes[0].primitives[1].attributes.POSITION`). Invariants: a buffer's URI may only name a
//! file in the glTF file's folder or below it; every buffer holds at least its `byteLength`
//! bytes. Nothing here panics on bad input.

pub mod accessor;
pub mod export;
pub mod model;
mod morph;
mod nodes;
mod rig;
mod texture;
pub mod unpose;
pub mod write;

use std::path::{Component, Path, PathBuf};

use base64::Engine;

use crate::{Error, Result};

/// The largest glTF file (and buffer file) crusher reads.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// A parsed, validated glTF document with its buffers loaded.
#[derive(Debug)]
pub struct GltfFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// The validated document.
    pub document: gltf::Document,
    /// Each buffer's bytes, in the document's order.
    pub buffers: Vec<Vec<u8>>,
    /// Whether the file was binary (GLB).
    pub binary: bool,
    /// The document's JSON text as the file holds it (what [`mod@write`] edits, so that nothing
    /// crusher does not touch is lost).
    pub json: Vec<u8>,
}

/// Whether `path` names a glTF file by its extension.
#[must_use]
pub fn is_gltf_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

impl GltfFile {
    /// An error about the glTF object at `field` (a glTF path) of this file.
    #[must_use]
    pub fn error(&self, field: &str, reason: impl Into<String>) -> Error {
        Error::field(self.path.display().to_string(), field, reason)
    }

    /// Reads and validates `path`, and loads every buffer it uses.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = read_limited(path)?;
        Self::from_bytes(path, &bytes)
    }

    /// Parses `bytes` (the contents of `path`; `.bin` files are looked up beside it).
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self> {
        let name = path.display().to_string();
        let binary = bytes.starts_with(b"glTF");
        if binary {
            check_glb_header(&name, bytes)?;
        }
        // Indices the gltf crate's validation (1.4.1) itself or its readers would follow
        // unchecked are checked on the unvalidated document first.
        let unchecked =
            gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| parse_error(&name, e))?;
        check_unvalidated_indices(&name, unchecked.document.as_json())?;
        let parsed = gltf::Gltf::from_slice(bytes).map_err(|e| parse_error(&name, e))?;
        let gltf::Gltf { document, blob } = parsed;
        let json = if binary {
            gltf::binary::Glb::from_slice(bytes)
                .map_err(|e| parse_error(&name, e))?
                .json
                .into_owned()
        } else {
            bytes.to_vec()
        };
        let mut file = Self {
            path: path.to_path_buf(),
            document,
            buffers: Vec::new(),
            binary,
            json,
        };
        let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut blob = blob;
        for buffer in file.document.buffers() {
            let field = format!("buffers[{}]", buffer.index());
            let data = match buffer.source() {
                gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                    file.error(
                        &field,
                        "names the GLB binary chunk, which this file does not have",
                    )
                })?,
                gltf::buffer::Source::Uri(uri) => load_uri(&file, &folder, uri, &field)?,
            };
            if data.len() < buffer.length() {
                return Err(file.error(
                    &format!("{field}.byteLength"),
                    format!(
                        "{} bytes, but its data holds only {}",
                        buffer.length(),
                        data.len()
                    ),
                ));
            }
            file.buffers.push(data);
        }
        Ok(file)
    }

    /// The name of node `index` in messages and scene files: its own, or `node<index>`.
    #[must_use]
    pub fn node_name(&self, index: usize) -> String {
        self.document
            .nodes()
            .nth(index)
            .and_then(|n| n.name().map(str::to_owned))
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| format!("node{index}"))
    }
}

/// Refuses a GLB whose header is cut short or gives a total length shorter than the header:
/// the gltf crate (1.4.1) subtracts the header's size from that length unchecked.
fn check_glb_header(name: &str, bytes: &[u8]) -> Result<()> {
    let length = bytes
        .get(8..12)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    match length {
        Some(length) if length >= 12 => Ok(()),
        Some(length) => Err(Error::Parse {
            path: name.into(),
            line: 0,
            reason: format!(
                "not a valid GLB file: its header gives a length of {length} bytes, less than the header's 12"
            ),
        }),
        None => Err(Error::Parse {
            path: name.into(),
            line: 0,
            reason: format!(
                "not a valid GLB file: {} bytes, less than the 12-byte header",
                bytes.len()
            ),
        }),
    }
}

/// Refuses what the gltf crate (1.4.1) follows without a check: a primitive's POSITION
/// accessor (its validation reads it), and an animation channel's target node and path (its
/// validation skips channels, and its reader would panic).
fn check_unvalidated_indices(name: &str, root: &gltf::json::Root) -> Result<()> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = gltf::json::validation::Checked::Valid(gltf::Semantic::Positions);
            if let Some(index) = primitive.attributes.get(&position)
                && index.value() >= root.accessors.len()
            {
                return Err(Error::field(
                    name,
                    format!("meshes[{m}].primitives[{p}].attributes.POSITION"),
                    format!(
                        "accessor {} does not exist (the file has {})",
                        index.value(),
                        root.accessors.len()
                    ),
                ));
            }
        }
    }
    for (a, animation) in root.animations.iter().enumerate() {
        for (c, channel) in animation.channels.iter().enumerate() {
            let node = channel.target.node.value();
            if node >= root.nodes.len() {
                return Err(Error::field(
                    name,
                    format!("animations[{a}].channels[{c}].target.node"),
                    format!(
                        "node {node} does not exist (the file has {})",
                        root.nodes.len()
                    ),
                ));
            }
            if !matches!(
                channel.target.path,
                gltf::json::validation::Checked::Valid(_)
            ) {
                return Err(Error::field(
                    name,
                    format!("animations[{a}].channels[{c}].target.path"),
                    "must be translation, rotation, scale or weights",
                ));
            }
        }
    }
    Ok(())
}

/// The gltf crate's error as one line naming the file (and, for a validation error, the first
/// glTF path it found and how many others there were).
fn parse_error(name: &str, error: gltf::Error) -> Error {
    match error {
        gltf::Error::Validation(problems) => {
            let (path, problem) = match problems.first() {
                Some((path, problem)) => (path.to_string(), problem.to_string()),
                None => ("(document)".to_string(), "invalid".to_string()),
            };
            let more = match problems.len() {
                0 | 1 => String::new(),
                n => format!(" (and {} more problems)", n - 1),
            };
            Error::field(name, path, format!("{problem}{more}"))
        }
        gltf::Error::Binary(e) => Error::Parse {
            path: name.into(),
            line: 0,
            reason: format!("not a valid GLB file: {e}"),
        },
        other => Error::Parse {
            path: name.into(),
            line: 0,
            reason: format!("not a valid glTF file: {other}"),
        },
    }
}

/// Reads a whole file, refusing one past [`MAX_FILE_BYTES`].
fn read_limited(path: &Path) -> Result<Vec<u8>> {
    let size = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if size > MAX_FILE_BYTES {
        return Err(Error::Parse {
            path: path.into(),
            line: 0,
            reason: format!("{size} bytes; crusher reads glTF files up to {MAX_FILE_BYTES}"),
        });
    }
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// A buffer's bytes from a `data:` URI or a relative file in `folder`.
pub(super) fn load_uri(file: &GltfFile, folder: &Path, uri: &str, field: &str) -> Result<Vec<u8>> {
    let field = format!("{field}.uri");
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| file.error(&field, "a data URI must be base64 (`data:...;base64,`)"))?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| file.error(&field, format!("its base64 does not decode: {e}")));
    }
    let relative = percent_decode(uri).ok_or_else(|| file.error(&field, "a bad %-escape"))?;
    let relative = Path::new(&relative);
    if uri.contains(':') || relative.is_absolute() {
        return Err(file.error(
            &field,
            format!("`{uri}`: crusher reads only data URIs and files beside the glTF file"),
        ));
    }
    if relative.components().any(|c| {
        matches!(
            c,
            Component::ParentDir | Component::RootDir | Component::Prefix(_)
        )
    }) {
        return Err(file.error(
            &field,
            format!("`{uri}` points outside the glTF file's folder"),
        ));
    }
    let target = folder.join(relative);
    if !target.is_file() {
        return Err(file.error(
            &field,
            format!("`{uri}`: no such file {}", target.display()),
        ));
    }
    read_limited(&target)
}

/// `%XX` escapes decoded (URIs in glTF are URI-encoded); `None` for a bad escape.
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_decode_and_stay_in_their_folder() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Some("a b.bin"));
        assert_eq!(percent_decode("bad%2"), None);
        assert!(is_gltf_path(Path::new("x/Figure.GLB")));
        assert!(!is_gltf_path(Path::new("x/figure.obj")));
    }
}
