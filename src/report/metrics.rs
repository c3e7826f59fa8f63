//! Image and vertex metrics for comparisons: RMSE, PSNR, maximum difference, the share of
//! pixels past a threshold, NVIDIA's FLIP (a perceptual difference, through the nv-flip crate),
//! and vertex-space error against the exact deformation.
//!
//! Pixel differences are on the 0..255 scale over the RGB channels. PSNR is `None` (infinite)
//! for identical images. FLIP is the mean of the per-pixel FLIP error (0 identical, 1 worst) at
//! nv-flip's default of 67 pixels per degree (a 0.7 m view of a 24-inch 4K monitor).

use serde::Serialize;

use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// How two images differ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImageMetrics {
    /// Root mean square difference over every channel (0..255).
    pub rmse: f64,
    /// Peak signal-to-noise ratio in dB; `None` when the images are identical.
    pub psnr_db: Option<f64>,
    /// The largest channel difference.
    pub max_abs: u8,
    /// Share of pixels whose largest channel difference exceeds `threshold`.
    pub share_over_threshold: f64,
    /// The channel difference past which a pixel counts as different.
    pub threshold: u8,
    /// The mean of NVIDIA's FLIP perceptual error (0..1).
    pub flip_mean: f64,
}

fn check_sizes(a: &image::RgbImage, b: &image::RgbImage, names: (&str, &str)) -> Result<()> {
    if a.dimensions() != b.dimensions() {
        return Err(Error::Invalid(format!(
            "{} is {}x{} but {} is {}x{}: images must be the same size",
            names.0,
            a.width(),
            a.height(),
            names.1,
            b.width(),
            b.height()
        )));
    }
    if a.width() == 0 || a.height() == 0 {
        return Err(Error::Invalid(format!("{} is empty", names.0)));
    }
    Ok(())
}

/// Metrics of `test` against `reference`; `names` label them in a size-mismatch error.
pub fn image_metrics(
    reference: &image::RgbImage,
    test: &image::RgbImage,
    threshold: u8,
    names: (&str, &str),
) -> Result<ImageMetrics> {
    check_sizes(reference, test, names)?;
    let mut squared = 0.0f64;
    let mut max_abs = 0u8;
    let mut over = 0usize;
    for (r, t) in reference.pixels().zip(test.pixels()) {
        let mut pixel_max = 0u8;
        for c in 0..3 {
            let d = r[c].abs_diff(t[c]);
            squared += (d as f64) * (d as f64);
            pixel_max = pixel_max.max(d);
        }
        max_abs = max_abs.max(pixel_max);
        if pixel_max > threshold {
            over += 1;
        }
    }
    let pixels = (reference.width() * reference.height()) as f64;
    let rmse = (squared / (pixels * 3.0)).sqrt();
    let psnr_db = (rmse > 0.0).then(|| 20.0 * (255.0 / rmse).log10());
    Ok(ImageMetrics {
        rmse,
        psnr_db,
        max_abs,
        share_over_threshold: over as f64 / pixels,
        threshold,
        flip_mean: flip_mean(reference, test),
    })
}

/// The mean FLIP error of `test` against `reference` (same sizes).
#[must_use]
pub fn flip_mean(reference: &image::RgbImage, test: &image::RgbImage) -> f64 {
    if reference == test {
        return 0.0;
    }
    let (w, h) = reference.dimensions();
    let r = nv_flip::FlipImageRgb8::with_data(w, h, reference.as_raw());
    let t = nv_flip::FlipImageRgb8::with_data(w, h, test.as_raw());
    let error = nv_flip::flip(r, t, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    nv_flip::FlipPool::from_image(&error).mean() as f64
}

/// Each pixel's largest channel difference as a turbo heatmap, scaled so that `scale` (0..255)
/// is the hottest colour.
#[must_use]
pub fn abs_diff_heatmap(
    reference: &image::RgbImage,
    test: &image::RgbImage,
    scale: u8,
) -> image::RgbImage {
    let scale = scale.max(1) as f32;
    let mut out = image::RgbImage::new(reference.width(), reference.height());
    for ((r, t), o) in reference.pixels().zip(test.pixels()).zip(out.pixels_mut()) {
        let d = (0..3).map(|c| r[c].abs_diff(t[c])).max().unwrap_or(0) as f32;
        *o = image::Rgb(crate::view::rgb8(if d == 0.0 {
            [0.0; 3]
        } else {
            super::colormap::turbo(d / scale)
        }));
    }
    out
}

/// The signed difference of luma (test − reference): red where the test is brighter, blue where
/// it is darker, white where equal; ±`scale` (0..255) saturates.
#[must_use]
pub fn signed_diff_heatmap(
    reference: &image::RgbImage,
    test: &image::RgbImage,
    scale: u8,
) -> image::RgbImage {
    let luma =
        |p: &image::Rgb<u8>| 0.2126 * p[0] as f32 + 0.7152 * p[1] as f32 + 0.0722 * p[2] as f32;
    let scale = scale.max(1) as f32;
    let mut out = image::RgbImage::new(reference.width(), reference.height());
    for ((r, t), o) in reference.pixels().zip(test.pixels()).zip(out.pixels_mut()) {
        *o = image::Rgb(crate::view::rgb8(super::colormap::diverging(
            (luma(t) - luma(r)) / scale,
        )));
    }
    out
}

/// How far deformed vertices are from the exact deformation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VertexMetrics {
    /// Position distances as fractions of the lattice box diagonal.
    pub max: f64,
    /// Mean position distance, in % of the box diagonal.
    pub mean: f64,
    /// RMS position distance, in % of the box diagonal.
    pub rms: f64,
    /// Angles between normals, in degrees.
    pub normal_max_deg: f64,
    /// Mean angle between normals, in degrees.
    pub normal_mean_deg: f64,
}

/// Per-vertex position errors (fractions of `diagonal`) and the summary of `test` against `exact`.
#[must_use]
pub fn vertex_metrics(
    test: &[SurfaceVertex],
    exact: &[SurfaceVertex],
    diagonal: f64,
) -> (Vec<f64>, VertexMetrics) {
    let (errors, overall, _) = vertex_metrics_by_part(&[(test, exact, diagonal)]);
    (errors, overall)
}

/// One part of a surface (an object of a scene): its vertices as tested, exactly, and its
/// lattice box diagonal.
pub type SurfacePart<'a> = (&'a [SurfaceVertex], &'a [SurfaceVertex], f64);

/// [`vertex_metrics`] of a surface in parts, each measured against its own diagonal: every
/// vertex's error (the parts one after another), the summary over all of them, and each
/// part's.
#[must_use]
pub fn vertex_metrics_by_part(
    parts: &[SurfacePart],
) -> (Vec<f64>, VertexMetrics, Vec<VertexMetrics>) {
    let mut errors = Vec::with_capacity(parts.iter().map(|p| p.0.len()).sum());
    let mut overall = ErrorSums::default();
    let mut each = Vec::with_capacity(parts.len());
    for &(test, exact, diagonal) in parts {
        let mut part = ErrorSums::default();
        for (t, e) in test.iter().zip(exact) {
            let d = (glam::Vec3::from(t.position).as_dvec3()
                - glam::Vec3::from(e.position).as_dvec3())
            .length()
                / diagonal;
            errors.push(d);
            let dot = glam::Vec3::from(t.normal)
                .as_dvec3()
                .dot(glam::Vec3::from(e.normal).as_dvec3());
            let angle = dot.clamp(-1.0, 1.0).acos().to_degrees();
            part.add(d, angle);
            overall.add(d, angle);
        }
        each.push(part.summary());
    }
    (errors, overall.summary(), each)
}

/// Running sums of position errors and normal angles, in the order the vertices come.
#[derive(Debug, Default)]
struct ErrorSums {
    count: usize,
    max: f64,
    sum: f64,
    squares: f64,
    angle_max: f64,
    angle_sum: f64,
}

impl ErrorSums {
    fn add(&mut self, distance: f64, angle: f64) {
        self.count += 1;
        self.max = self.max.max(distance);
        self.sum += distance;
        self.squares += distance * distance;
        self.angle_max = self.angle_max.max(angle);
        self.angle_sum += angle;
    }

    fn summary(&self) -> VertexMetrics {
        let n = self.count.max(1) as f64;
        VertexMetrics {
            max: self.max,
            mean: self.sum / n,
            rms: (self.squares / n).sqrt(),
            normal_max_deg: self.angle_max,
            normal_mean_deg: self.angle_sum / n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(w: u32, h: u32, v: u8) -> image::RgbImage {
        image::RgbImage::from_pixel(w, h, image::Rgb([v, v, v]))
    }

    #[test]
    fn identical_images_have_zero_error() {
        let a = solid(8, 8, 100);
        let m = image_metrics(&a, &a, 8, ("a", "a")).unwrap();
        assert_eq!(
            (
                m.rmse,
                m.psnr_db,
                m.max_abs,
                m.share_over_threshold,
                m.flip_mean
            ),
            (0.0, None, 0, 0.0, 0.0)
        );
    }

    #[test]
    fn synthetic_differences_give_known_values() {
        // A uniform offset of 10: RMSE 10, PSNR 20 log10(25.5), max 10, every pixel over 8.
        let m = image_metrics(&solid(10, 10, 100), &solid(10, 10, 110), 8, ("a", "b")).unwrap();
        assert!((m.rmse - 10.0).abs() < 1e-12);
        assert!((m.psnr_db.unwrap() - 20.0 * 25.5f64.log10()).abs() < 1e-9);
        assert_eq!(m.max_abs, 10);
        assert_eq!(m.share_over_threshold, 1.0);
        assert!(m.flip_mean > 0.0);
        // One pixel in a hundred off by 200 in one channel: RMSE = sqrt(200² / 300).
        let a = solid(10, 10, 0);
        let mut b = a.clone();
        b.put_pixel(3, 4, image::Rgb([200, 0, 0]));
        let m = image_metrics(&a, &b, 8, ("a", "b")).unwrap();
        assert!((m.rmse - (40000.0f64 / 300.0).sqrt()).abs() < 1e-9);
        assert_eq!(m.share_over_threshold, 0.01);
        assert_eq!(m.max_abs, 200);
    }

    #[test]
    fn size_mismatch_is_a_clear_error() {
        let e = image_metrics(&solid(4, 4, 0), &solid(4, 5, 0), 8, ("a.png", "b.png"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a.png is 4x4") && e.contains("b.png is 4x5"),
            "{e}"
        );
    }

    #[test]
    fn vertex_metrics_of_a_known_offset() {
        let v = |x: f32, n: [f32; 3]| SurfaceVertex {
            position: [x, 0.0, 0.0],
            normal: n,
        };
        let exact = [v(0.0, [0.0, 0.0, 1.0]), v(1.0, [0.0, 0.0, 1.0])];
        let test = [v(0.5, [0.0, 1.0, 0.0]), v(1.0, [0.0, 0.0, 1.0])];
        let (errors, m) = vertex_metrics(&test, &exact, 10.0);
        assert_eq!(errors, vec![0.05, 0.0]);
        assert!((m.max - 0.05).abs() < 1e-12 && (m.mean - 0.025).abs() < 1e-12);
        assert!((m.normal_max_deg - 90.0).abs() < 1e-4 && (m.normal_mean_deg - 45.0).abs() < 1e-4);
    }
}
