//! A glTF material's base-colour texture, decoded.
//!
//! Owns: [`decode`]. The image comes from a buffer view, a data URI or a file beside the glTF
//! file (the buffer rules), PNG or JPEG, decoded by the `image` crate to RGBA8. Invariants: the
//! image is at most [`MAX_TEXTURE_SIDE`] texels a side; errors name `images[i]`.

use super::GltfFile;
use crate::Result;

/// The largest texture side crusher decodes (the GPU's limit is checked again on upload).
pub const MAX_TEXTURE_SIDE: u32 = 8192;

/// A decoded texture: width, height and RGBA8 texels.
pub type Decoded = (u32, u32, Vec<u8>);

/// The base-colour texture of `material`, if it has one.
pub fn decode(file: &GltfFile, material: &gltf::Material<'_>) -> Result<Option<Decoded>> {
    let Some(info) = material.pbr_metallic_roughness().base_color_texture() else {
        return Ok(None);
    };
    let image = info.texture().source();
    let field = format!("images[{}]", image.index());
    let bytes = match image.source() {
        gltf::image::Source::View { view, .. } => {
            super::accessor::view_bytes(file, &view)?.to_vec()
        }
        gltf::image::Source::Uri { uri, .. } => {
            let folder = file
                .path
                .parent()
                .map(std::path::Path::to_path_buf)
                .unwrap_or_default();
            super::load_uri(file, &folder, uri, &field)?
        }
    };
    let decoded = image::load_from_memory(&bytes)
        .map_err(|e| file.error(&field, format!("cannot decode the image: {e}")))?;
    if decoded.width() > MAX_TEXTURE_SIDE || decoded.height() > MAX_TEXTURE_SIDE {
        return Err(file.error(
            &field,
            format!(
                "{}x{} texels; crusher takes textures up to {MAX_TEXTURE_SIDE} a side",
                decoded.width(),
                decoded.height()
            ),
        ));
    }
    let rgba = decoded.to_rgba8();
    Ok(Some((rgba.width(), rgba.height(), rgba.into_raw())))
}
