//! What a frame looks like and where it is seen from, as plain data: the camera and light
//! ([`camera`]), the look ([`Style`]: shade table, background, outlines, [`ViewMode`]), and the
//! conversion of colours to the 8-bit values the target stores. No Vulkan here: the renderer
//! turns these values into uniforms and specialisation constants.

pub mod camera;

pub use camera::{Camera, Light};

use crate::shade::ShadeTable;

/// How the frame looks: shade table, background and outline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// The 1-D table toon shading samples.
    pub shade: ShadeTable,
    /// The clear colour in 0..1.
    pub background: [f32; 3],
    /// Outline width in pixels; 0 turns outlines off.
    pub outline_width_px: f32,
    /// Outline colour in 0..1.
    pub outline_color: [f32; 3],
    /// What the surface shows.
    pub view_mode: ViewMode,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            shade: ShadeTable::twoshad(),
            background: DEFAULT_BACKGROUND,
            outline_width_px: 2.0,
            outline_color: [0.0, 0.0, 0.0],
            view_mode: ViewMode::Toon,
        }
    }
}

/// A soft sky blue: black outlines and yellow bodies both read against it.
pub const DEFAULT_BACKGROUND: [f32; 3] = [0.62, 0.76, 0.88];

/// Where the frame is seen from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The camera.
    pub camera: Camera,
    /// The light, in eye space.
    pub light: Light,
}

/// What the surface shows (`VIEW_*` in `shaders/common.glsl`). The renderer makes it a
/// specialisation constant of the surface pipelines, never a uniform, because lavapipe
/// recompiles shaders whose control flow reads a uniform on every descriptor bind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ViewMode {
    /// Material colour times the shade table.
    #[default]
    Toon = 0,
    /// The eye-space normal as a colour, unshaded: shows normal errors that toon bands hide.
    Normals = 1,
    /// The colour stream as it is, unshaded (influence heatmaps).
    Color = 2,
}

/// A colour in 0..=1 as 8-bit channels (clamped, rounded to nearest). Quantising moves a
/// colour by at most 0.5/255 per channel, below what an 8-bit target can show.
#[must_use]
pub fn rgb8(color: [f32; 3]) -> [u8; 3] {
    color.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// [`rgb8`] with an opaque alpha: the bytes of an `R8G8B8A8_UNORM` texel or vertex colour.
#[must_use]
pub fn rgba8(color: [f32; 3]) -> [u8; 4] {
    let [r, g, b] = rgb8(color);
    [r, g, b, 255]
}
