//! PNG charts with plotters: the font it draws text with, and rendering into an image that is
//! then written atomically like every other output.
//!
//! Text uses DejaVu Sans from the system (package `fonts-dejavu-core`), loaded once; a missing
//! font is a clear error rather than a chart without labels.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::{Error, Result};

/// Where Debian and Ubuntu install DejaVu Sans.
const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// The family name charts use.
pub const FONT: &str = "sans-serif";

static FONT_REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();

/// Registers DejaVu Sans with plotters (once per process).
pub fn ensure_font() -> Result<()> {
    FONT_REGISTERED
        .get_or_init(|| {
            let path = FONT_PATHS
                .iter()
                .map(PathBuf::from)
                .find(|p| p.exists())
                .ok_or_else(|| {
                    "charts need DejaVu Sans; install the package `fonts-dejavu-core`".to_string()
                })?;
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            // plotters keeps fonts for the life of the process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font(FONT, FontStyle::Normal, bytes)
                .map_err(|_| format!("{}: not a usable TrueType font", path.display()))?;
            plotters::style::register_font(FONT, FontStyle::Bold, bytes)
                .map_err(|_| format!("{}: not a usable TrueType font", path.display()))
        })
        .clone()
        .map_err(Error::Invalid)
}

/// Draws a `width`x`height` chart with `draw` and writes it to `path` as PNG.
pub fn write_chart(
    path: &Path,
    width: u32,
    height: u32,
    draw: impl FnOnce(
        &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    ) -> std::result::Result<(), String>,
) -> Result<()> {
    ensure_font()?;
    let mut buffer = vec![0u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| Error::Invalid(format!("chart: {e}")))?;
        draw(&root).map_err(|e| Error::Invalid(format!("chart {}: {e}", path.display())))?;
        root.present()
            .map_err(|e| Error::Invalid(format!("chart: {e}")))?;
    }
    let image = image::RgbImage::from_raw(width, height, buffer)
        .ok_or_else(|| Error::Invalid("chart buffer has the wrong size".into()))?;
    crate::output::write_png_rgb(path, &image)
}

/// Converts any displayable plotting error to the `String` the draw closures return.
pub fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A palette of distinguishable series colours.
#[must_use]
pub fn series_color(index: usize) -> RGBColor {
    // Tableau's ten: enough that every profile phase has its own colour.
    const COLORS: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLORS[index % COLORS.len()]
}
