//! The comparison report: per-mode image and vertex metrics against a reference, the printed
//! table, JSON and CSV, and the pictures (labelled montage, colour-bar legends, error-over-time
//! chart). Rendering the images is the caller's; this module only measures and composes.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use super::chart;
use super::metrics::{ImageMetrics, VertexMetrics};
use crate::Result;

/// One mode's results.
#[derive(Debug, Clone, Serialize)]
pub struct ModeResult {
    /// The blend mode.
    pub mode: String,
    /// The normal mode it was drawn with.
    pub normals: String,
    /// Against the reference mode's image (`None` for the reference itself).
    pub image: Option<ImageMetrics>,
    /// Against the exact deformation, from the vertices the GPU drew.
    pub vertex: Option<VertexMetrics>,
    /// The same per object, each against its own lattice box, in a scene of several.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<ObjectVertexMetrics>,
}

/// One object's vertex metrics in a mode.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectVertexMetrics {
    /// The object's name.
    pub name: String,
    /// Its vertices against the exact deformation.
    pub vertex: VertexMetrics,
}

/// Everything `compare` measured for one frame.
#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    /// The scene (or images) compared.
    pub source: String,
    /// The frame, for a scene.
    pub frame: Option<usize>,
    /// The mode images are compared against.
    pub reference: String,
    /// The normal mode.
    pub normals: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The mesh's vertex count.
    pub vertices: usize,
    /// One row per mode.
    pub modes: Vec<ModeResult>,
}

impl CompareReport {
    /// The printed table.
    #[must_use]
    pub fn table(&self) -> String {
        let mut out = String::new();
        let frame = self
            .frame
            .map(|f| format!(" frame {f}"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "compare: {}{frame}, {}x{}, {} normals; images against `{}`, vertices against the exact FFD (Jacobian normals)",
            self.source, self.width, self.height, self.normals, self.reference
        );
        let _ = writeln!(
            out,
            "{:<11} {:<9} {:>7} {:>8} {:>4} {:>8} {:>7} | {:>10} {:>10} {:>10} {:>8} {:>8}",
            "mode",
            "normals",
            "RMSE",
            "PSNR dB",
            "max",
            ">thresh",
            "FLIP",
            "vtx max %",
            "vtx mean %",
            "vtx RMS %",
            "n max°",
            "n mean°"
        );
        for m in &self.modes {
            let image = match &m.image {
                Some(i) => format!(
                    "{:>7.3} {:>8} {:>4} {:>7.2}% {:>7.4}",
                    i.rmse,
                    i.psnr_db.map_or("inf".to_string(), |p| format!("{p:.2}")),
                    i.max_abs,
                    i.share_over_threshold * 100.0,
                    i.flip_mean
                ),
                None => format!("{:>7} {:>8} {:>4} {:>8} {:>7}", "ref", "-", "-", "-", "-"),
            };
            let vertex = match &m.vertex {
                Some(v) => format!(
                    "{:>10.4} {:>10.4} {:>10.4} {:>8.2} {:>8.2}",
                    v.max * 100.0,
                    v.mean * 100.0,
                    v.rms * 100.0,
                    v.normal_max_deg,
                    v.normal_mean_deg
                ),
                None => format!("{:>10}", "-"),
            };
            let _ = writeln!(out, "{:<11} {:<9} {image} | {vertex}", m.mode, m.normals);
            for o in &m.objects {
                let v = &o.vertex;
                let _ = writeln!(
                    out,
                    "  {:<58} | {:>10.4} {:>10.4} {:>10.4} {:>8.2} {:>8.2}",
                    o.name,
                    v.max * 100.0,
                    v.mean * 100.0,
                    v.rms * 100.0,
                    v.normal_max_deg,
                    v.normal_mean_deg
                );
            }
        }
        let threshold = self
            .modes
            .iter()
            .find_map(|m| m.image.map(|i| i.threshold))
            .unwrap_or(0);
        let _ = writeln!(
            out,
            "RMSE and max on 0..255; >thresh: pixels whose largest channel differs by more than {threshold}; FLIP: mean perceptual error 0..1; vertex errors in % of the lattice box diagonal{}.",
            if self.modes.iter().any(|m| !m.objects.is_empty()) {
                " (each object's own; the indented rows are per object)"
            } else {
                ""
            }
        );
        out
    }

    /// The report as pretty JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// One row per (frame, mode) of a sweep over frames.
#[must_use]
pub fn csv(reports: &[CompareReport]) -> String {
    let mut out = String::from(
        "frame,mode,normals,rmse,psnr_db,max_abs,share_over_threshold,flip_mean,vertex_max,vertex_mean,vertex_rms,normal_max_deg,normal_mean_deg\n",
    );
    for report in reports {
        for m in &report.modes {
            let frame = report.frame.map(|f| f.to_string()).unwrap_or_default();
            let image = match &m.image {
                Some(i) => format!(
                    "{},{},{},{},{}",
                    i.rmse,
                    i.psnr_db.map_or(String::from("inf"), |p| p.to_string()),
                    i.max_abs,
                    i.share_over_threshold,
                    i.flip_mean
                ),
                None => String::from(",,,,"),
            };
            let vertex = match &m.vertex {
                Some(v) => format!(
                    "{},{},{},{},{}",
                    v.max, v.mean, v.rms, v.normal_max_deg, v.normal_mean_deg
                ),
                None => String::from(",,,,"),
            };
            let _ = writeln!(out, "{frame},{},{},{image},{vertex}", m.mode, m.normals);
        }
    }
    out
}

/// Error over time: vertex max error and image RMSE per mode against frame number.
pub fn time_chart(reports: &[CompareReport], path: &Path) -> Result<()> {
    let modes: Vec<String> = reports
        .first()
        .map(|r| r.modes.iter().map(|m| m.mode.clone()).collect())
        .unwrap_or_default();
    let frames: Vec<f64> = reports
        .iter()
        .map(|r| r.frame.unwrap_or(0) as f64)
        .collect();
    let (first, last) = (
        frames.first().copied().unwrap_or(0.0),
        frames
            .last()
            .copied()
            .unwrap_or(1.0)
            .max(frames.first().copied().unwrap_or(0.0) + 1.0),
    );
    let series = |pick: &dyn Fn(&ModeResult) -> Option<f64>| -> Vec<Vec<(f64, f64)>> {
        modes
            .iter()
            .map(|mode| {
                reports
                    .iter()
                    .filter_map(|r| {
                        let m = r.modes.iter().find(|m| &m.mode == mode)?;
                        Some((r.frame.unwrap_or(0) as f64, pick(m)?))
                    })
                    .collect()
            })
            .collect()
    };
    let vertex = series(&|m| m.vertex.map(|v| v.max * 100.0));
    let rmse = series(&|m| m.image.map(|i| i.rmse));
    chart::write_chart(path, 1200, 480, |root| {
        let (left, right) = root.split_horizontally(600);
        for (area, title, y_desc, data) in [
            (
                &left,
                "max vertex error vs exact",
                "% of box diagonal",
                &vertex,
            ),
            (
                &right,
                "image RMSE vs the reference",
                "RMSE (0..255)",
                &rmse,
            ),
        ] {
            let top = data.iter().flatten().map(|p| p.1).fold(1e-9f64, f64::max) * 1.1;
            let mut c = ChartBuilder::on(area)
                .caption(title, (chart::FONT, 20))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(first..last, 0.0..top)
                .map_err(chart::err)?;
            c.configure_mesh()
                .x_desc("frame")
                .x_label_formatter(&|f| format!("{f:.0}"))
                .y_desc(y_desc)
                .label_style((chart::FONT, 13))
                .draw()
                .map_err(chart::err)?;
            for (index, (mode, points)) in modes.iter().zip(data).enumerate() {
                if points.is_empty() {
                    continue;
                }
                let color = chart::series_color(index);
                c.draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                    .map_err(chart::err)?
                    .label(mode.clone())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                    });
            }
            c.configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font((chart::FONT, 13))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(chart::err)?;
        }
        Ok(())
    })
}

/// Draws `text` onto an RGB image at (x, y) (top-left of the text).
pub fn draw_label(
    image: &mut image::RgbImage,
    text: &str,
    x: i32,
    y: i32,
    size: u32,
    color: [u8; 3],
) -> Result<()> {
    chart::ensure_font()?;
    let (w, h) = image.dimensions();
    let buffer: &mut [u8] = image;
    let root = BitMapBackend::with_buffer(buffer, (w, h)).into_drawing_area();
    let rgb = RGBColor(color[0], color[1], color[2]);
    let style = TextStyle::from((chart::FONT, size as f64).into_font()).color(&rgb);
    root.draw_text(text, &style, (x, y))
        .map_err(|e| crate::Error::Invalid(format!("label: {e}")))?;
    root.present()
        .map_err(|e| crate::Error::Invalid(format!("label: {e}")))?;
    Ok(())
}

/// Tiles in a grid, each under a label bar, on white.
pub fn montage(tiles: &[(String, &image::RgbImage)], columns: usize) -> Result<image::RgbImage> {
    let columns = columns.max(1);
    let (tw, th) = tiles.first().map_or((1, 1), |t| t.1.dimensions());
    let bar = 26;
    let rows = tiles.len().div_ceil(columns);
    let mut out = image::RgbImage::from_pixel(
        columns as u32 * tw,
        rows as u32 * (th + bar),
        image::Rgb([255, 255, 255]),
    );
    for (index, (label, tile)) in tiles.iter().enumerate() {
        let (x, y) = (
            (index % columns) as u32 * tw,
            (index / columns) as u32 * (th + bar),
        );
        image::imageops::overlay(&mut out, *tile, x as i64, (y + bar) as i64);
        draw_label(&mut out, label, x as i32 + 6, y as i32 + 4, 16, [0, 0, 0])?;
    }
    Ok(out)
}

/// `image` with a colour bar and its end labels beneath it.
pub fn with_legend(
    image: &image::RgbImage,
    title: &str,
    low: &str,
    high: &str,
    colormap: &dyn Fn(f32) -> [f32; 3],
) -> Result<image::RgbImage> {
    let (w, h) = image.dimensions();
    let band = 56;
    let mut out = image::RgbImage::from_pixel(w, h + band, image::Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, image, 0, 0);
    let (x0, x1) = (20u32, w.saturating_sub(20).max(21));
    for x in x0..x1 {
        let t = (x - x0) as f32 / (x1 - x0 - 1).max(1) as f32;
        let color = image::Rgb(crate::view::rgb8(colormap(t)));
        for y in h + 8..h + 24 {
            out.put_pixel(x, y, color);
        }
    }
    draw_label(&mut out, low, x0 as i32, (h + 28) as i32, 14, [0, 0, 0])?;
    let high_x = x1 as i32 - 8 * high.len() as i32;
    draw_label(
        &mut out,
        high,
        high_x.max(x0 as i32),
        (h + 28) as i32,
        14,
        [0, 0, 0],
    )?;
    let title_x = (w as i32 / 2 - 4 * title.len() as i32).max(0);
    draw_label(&mut out, title, title_x, (h + 28) as i32, 14, [0, 0, 0])?;
    Ok(out)
}
