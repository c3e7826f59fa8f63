//! `crusher compare`: the same frame in several blend modes, measured against a reference image
//! and against the exact deformation, with heatmaps, a labelled montage, per-vertex error renders,
//! metrics.json and a printed table; or two images; or a sweep over frames (CSV and a chart).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use clap::Args;

use super::args::Size;
use super::session::Session;
use crate::ffd::{BlendMode, NormalMode};
use crate::ffd::{DeformSettings, FullPath};
use crate::player::{Player, PlayerOverrides};
use crate::render::Readback;
use crate::report::compare::{self, CompareReport, ModeResult, ObjectVertexMetrics};
use crate::report::{colormap, metrics};
use crate::scene::Scene;
use crate::view::ViewMode;
use crate::{Error, Result, output};

/// A frame range `A..B` (inclusive of both ends).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRange {
    /// The first frame of the range.
    pub first: usize,
    /// The last frame of the range (included).
    pub last: usize,
}

impl FromStr for FrameRange {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (a, b) = s
            .split_once("..")
            .ok_or_else(|| format!("`{s}` is not A..B"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("`{v}` in `{s}` is not a frame number"))
        };
        let (first, last) = (parse(a)?, parse(b)?);
        if last < first {
            return Err(format!("`{s}`: the range is empty"));
        }
        Ok(Self { first, last })
    }
}

/// `crusher compare`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// A built-in scene or scene file whose frame is compared.
    #[arg(long, conflicts_with = "images")]
    pub scene: Option<String>,
    /// Replace the scene's model with this OBJ (or built-in), scaled and moved into its place.
    #[arg(long, value_name = "PATH", conflicts_with = "images")]
    pub model: Option<PathBuf>,
    /// How --model goes into the scene's place: place (scaled and moved) or rotate (turned
    /// first, so its longest extent lies along the place's longest).
    #[arg(long, value_name = "HOW", requires = "model")]
    pub fit: Option<crate::assets::Fit>,
    /// The frame to compare.
    #[arg(long, default_value_t = 0, conflicts_with = "frames")]
    pub frame: usize,
    /// A sweep over frames A..B: metrics per frame as CSV and a chart of error over time.
    #[arg(long, value_name = "A..B")]
    pub frames: Option<FrameRange>,
    /// Comma-separated blend modes (top4, top8, top4-cont, top8-cont, full64, exact, cpu).
    #[arg(long, value_delimiter = ',', default_value = "top4,full64,exact")]
    pub modes: Vec<BlendMode>,
    /// Normal mode for every mode (default: the scene's, or blended for modes that cannot do the
    /// scene's jacobian normals); jacobian needs exact or cpu.
    #[arg(long, value_parser = super::parse_normal_mode)]
    pub normals: Option<NormalMode>,
    /// The mode images are compared against (default: the first of --modes).
    #[arg(long)]
    pub reference: Option<BlendMode>,
    /// Image size (default: the scene's).
    #[arg(long)]
    pub size: Option<Size>,
    /// Compare two PNG images instead of rendering.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub images: Option<Vec<PathBuf>>,
    /// A pixel counts as different when a channel differs by more than this (0..255).
    #[arg(long, default_value_t = 8)]
    pub threshold: u8,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher compare`.
pub fn run(session: &Session, args: &CompareArgs, quiet: bool) -> Result<()> {
    output::create_dir(&args.out)?;
    if let Some(images) = &args.images {
        return compare_images(&images[0], &images[1], args);
    }
    let Some(spec) = &args.scene else {
        return Err(Error::Invalid(
            "compare needs --scene NAME|FILE or --images A.png B.png".into(),
        ));
    };
    let mut modes = args.modes.clone();
    if modes.is_empty() {
        return Err(Error::Invalid("--modes is empty".into()));
    }
    let reference = args.reference.unwrap_or(modes[0]);
    if !modes.contains(&reference) {
        modes.insert(0, reference);
    }
    let scene = Scene::load_with_model(spec, args.model.as_deref(), args.fit.unwrap_or_default())?;
    match args.frames {
        Some(range) => scene.check_frame("--frames", range.last)?,
        None => scene.check_frame("--frame", args.frame)?,
    }
    let normals = args.normals.unwrap_or(scene.settings.normals);
    let explicit_normals = args.normals.is_some();
    let settings_of = move |blend: BlendMode| {
        let jacobian_capable = blend.has_weight_gradients();
        let normals = if normals == NormalMode::Jacobian && !jacobian_capable && !explicit_normals {
            NormalMode::Blended
        } else {
            normals
        };
        DeformSettings {
            blend,
            normals,
            prepass: false,
            full_path: FullPath::Auto,
            capture: true,
        }
    };
    for &mode in &modes {
        settings_of(mode).check()?;
    }
    let ctx = session.context()?;
    let source = scene.name.clone();
    let overrides = PlayerOverrides {
        size: args.size.map(|s| [s.width, s.height]),
        ..PlayerOverrides::default()
    };
    let mut player = Player::new(ctx, scene, overrides)?;
    // The springs and CVs would hide the very differences being compared.
    player.scene.draw_lattice = false;
    let context = Context {
        modes: &modes,
        reference,
        normals,
        threshold: args.threshold,
        source,
    };
    match args.frames {
        None => {
            let progress = super::spinner(
                quiet,
                format!(
                    "{}: frame {} in {} modes",
                    context.source,
                    args.frame,
                    modes.len()
                ),
            );
            let measured = measure(&mut player, &context, args.frame, &settings_of)?;
            remove_earlier_run(&args.out)?;
            write_frame_outputs(&mut player, &context, &measured, &args.out, &settings_of)?;
            progress.finish_and_clear();
            print!("{}", measured.report.table());
            output::write_bytes(
                &args.out.join("metrics.json"),
                measured.report.to_json().as_bytes(),
            )?;
            log::info!(
                "wrote images, heatmaps, montage.png and metrics.json to {}",
                args.out.display()
            );
        }
        Some(range) => {
            let mut reports = Vec::new();
            let progress = super::spinner(quiet, String::new());
            for frame in range.first..=range.last {
                progress.set_message(format!(
                    "{}: frame {frame} of {}..{}",
                    context.source, range.first, range.last
                ));
                reports.push(measure(&mut player, &context, frame, &settings_of)?.report);
            }
            progress.finish_and_clear();
            remove_earlier_run(&args.out)?;
            output::write_bytes(
                &args.out.join("metrics.csv"),
                compare::csv(&reports).as_bytes(),
            )?;
            let json = serde_json::to_string_pretty(&reports).unwrap_or_default();
            output::write_bytes(&args.out.join("metrics.json"), json.as_bytes())?;
            compare::time_chart(&reports, &args.out.join("error-over-time.png"))?;
            if let Some(last) = reports.last() {
                print!("{}", last.table());
            }
            log::info!(
                "wrote metrics.csv, metrics.json and error-over-time.png to {}",
                args.out.display()
            );
        }
    }
    Ok(())
}

/// Whether `name` is one of the files a scene comparison writes: `MODE.png`,
/// `MODE-absdiff.png`, `MODE-signed.png`, `MODE-vertex-error.png` (MODE a blend mode's name),
/// `montage.png`, `metrics.json`, `metrics.csv`, `error-over-time.png`.
fn is_compare_output(name: &str) -> bool {
    if matches!(
        name,
        "montage.png" | "metrics.json" | "metrics.csv" | "error-over-time.png"
    ) {
        return true;
    }
    let Some(stem) = name.strip_suffix(".png") else {
        return false;
    };
    let mode = ["-absdiff", "-signed", "-vertex-error"]
        .iter()
        .find_map(|suffix| stem.strip_suffix(suffix))
        .unwrap_or(stem);
    BlendMode::parse(mode).is_ok_and(|parsed| parsed.to_string() == mode)
}

/// Removes an earlier comparison's files from `out` (see [`output::remove_earlier_outputs`]),
/// once this run has measured what it will write.
fn remove_earlier_run(out: &std::path::Path) -> Result<()> {
    let removed = output::remove_earlier_outputs(out, is_compare_output)?;
    if removed > 0 {
        log::info!(
            "removed {removed} file(s) of an earlier comparison from {}",
            out.display()
        );
    }
    Ok(())
}

struct Context<'a> {
    modes: &'a [BlendMode],
    reference: BlendMode,
    normals: NormalMode,
    threshold: u8,
    source: String,
}

struct Measured {
    report: CompareReport,
    images: Vec<image::RgbImage>,
    vertex_errors: Vec<Vec<f64>>,
}

fn measure(
    player: &mut Player,
    context: &Context,
    frame: usize,
    settings_of: &dyn Fn(BlendMode) -> DeformSettings,
) -> Result<Measured> {
    player.advance(frame)?;
    let exact = player.exact_surface()?;
    // Each object's vertices against its own lattice box.
    let diagonals: Vec<f64> = std::iter::once(&player.scene.lattice)
        .chain(player.scene.others.iter().map(|o| &o.lattice))
        .map(crate::ffd::Lattice::diagonal)
        .collect();
    let style = player.style;
    let mut images = Vec::new();
    let mut vertex = Vec::new();
    let mut per_object = Vec::new();
    let mut vertex_errors = Vec::new();
    for &mode in context.modes {
        let output = player.render_with(settings_of(mode), &style, Readback::Image)?;
        images.push(image::DynamicImage::ImageRgba8(output.image).into_rgb8());
        let captured = output
            .captured
            .ok_or_else(|| Error::Invalid("no vertices were captured".into()))?;
        let tested = player.split_by_object(&captured)?;
        let reference = player.split_by_object(&exact)?;
        let parts: Vec<metrics::SurfacePart> = tested
            .iter()
            .zip(&reference)
            .zip(&diagonals)
            .map(|(((_, _, t), (_, _, e)), &d)| (*t, *e, d))
            .collect();
        let (errors, summary, each) = metrics::vertex_metrics_by_part(&parts);
        vertex.push(summary);
        per_object.push(if tested.len() > 1 {
            tested
                .iter()
                .zip(each)
                .map(|((name, _, _), vertex)| ObjectVertexMetrics {
                    name: (*name).to_string(),
                    vertex,
                })
                .collect()
        } else {
            Vec::new()
        });
        vertex_errors.push(errors);
    }
    let reference_index = context
        .modes
        .iter()
        .position(|&m| m == context.reference)
        .unwrap_or(0);
    let mut modes = Vec::new();
    for (index, &mode) in context.modes.iter().enumerate() {
        let image = if index == reference_index {
            None
        } else {
            let names = (context.reference.to_string(), mode.to_string());
            Some(metrics::image_metrics(
                &images[reference_index],
                &images[index],
                context.threshold,
                (&names.0, &names.1),
            )?)
        };
        modes.push(ModeResult {
            mode: mode.to_string(),
            normals: settings_of(mode).normals.name().to_string(),
            image,
            vertex: Some(vertex[index]),
            objects: std::mem::take(&mut per_object[index]),
        });
    }
    let (width, height) = images[0].dimensions();
    Ok(Measured {
        report: CompareReport {
            source: context.source.clone(),
            frame: Some(frame),
            reference: context.reference.to_string(),
            normals: context.normals.name().to_string(),
            width,
            height,
            vertices: exact.len(),
            modes,
        },
        images,
        vertex_errors,
    })
}

/// PNGs queued for the writer thread at most: enough to keep it busy while the vertex-error
/// frames render.
const WRITE_QUEUE_IMAGES: usize = 4;

/// Writes a frame's images, heatmaps, vertex-error renders and montage. The PNGs are encoded
/// on a worker thread while the next vertex-error frame renders; each file's bytes are the
/// same as when written inline, and every write's error is reported.
fn write_frame_outputs(
    player: &mut Player,
    context: &Context,
    measured: &Measured,
    out: &Path,
    settings_of: &dyn Fn(BlendMode) -> DeformSettings,
) -> Result<()> {
    std::thread::scope(|scope| -> Result<()> {
        let (images_out, images_in) = std::sync::mpsc::sync_channel::<(
            std::path::PathBuf,
            image::RgbImage,
        )>(WRITE_QUEUE_IMAGES);
        let writer = scope.spawn(move || -> Result<()> {
            for (path, image) in images_in {
                output::write_png_rgb(&path, &image)?;
            }
            Ok(())
        });
        let mut write = |path: std::path::PathBuf, image: image::RgbImage| -> Result<()> {
            // A closed queue means the writer stopped on an error, which its join reports.
            let _ = images_out.send((path, image));
            Ok(())
        };
        let produced =
            produce_frame_outputs(player, context, measured, out, settings_of, &mut write);
        drop(images_out);
        let written = writer
            .join()
            .unwrap_or_else(|_| Err(Error::Invalid("the image writer panicked".into())));
        produced.and(written)
    })
}

fn produce_frame_outputs(
    player: &mut Player,
    context: &Context,
    measured: &Measured,
    out: &Path,
    settings_of: &dyn Fn(BlendMode) -> DeformSettings,
    write: &mut dyn FnMut(std::path::PathBuf, image::RgbImage) -> Result<()>,
) -> Result<()> {
    let reference_index = context
        .modes
        .iter()
        .position(|&m| m == context.reference)
        .unwrap_or(0);
    let reference = &measured.images[reference_index];
    // One scale for every mode's heatmaps, so they compare at a glance.
    let diff_scale = measured
        .report
        .modes
        .iter()
        .filter_map(|m| m.image.map(|i| i.max_abs))
        .max()
        .unwrap_or(1)
        .max(1);
    let error_scale = measured
        .vertex_errors
        .iter()
        .flatten()
        .copied()
        .fold(1e-12, f64::max);
    let mut tiles: Vec<(String, image::RgbImage)> = Vec::new();
    let mut diffs: Vec<(String, image::RgbImage)> = Vec::new();
    let mut errors: Vec<(String, image::RgbImage)> = Vec::new();
    let mut style = player.style;
    for (index, &mode) in context.modes.iter().enumerate() {
        let name = mode.to_string();
        let image = &measured.images[index];
        write(out.join(format!("{name}.png")), image.clone())?;
        let result = &measured.report.modes[index];
        let label = match &result.image {
            Some(i) => format!("{name}  RMSE {:.2}  FLIP {:.3}", i.rmse, i.flip_mean),
            None => format!("{name}  (reference)"),
        };
        tiles.push((label, image.clone()));
        if index != reference_index {
            let abs = metrics::abs_diff_heatmap(reference, image, diff_scale);
            let signed = metrics::signed_diff_heatmap(reference, image, diff_scale);
            let abs_legend = compare::with_legend(
                &abs,
                "largest channel difference",
                "0",
                &diff_scale.to_string(),
                &colormap::turbo,
            )?;
            let signed_legend = compare::with_legend(
                &signed,
                "luma difference (test - reference)",
                &format!("-{diff_scale}"),
                &format!("+{diff_scale}"),
                &|t| colormap::diverging(t * 2.0 - 1.0),
            )?;
            write(out.join(format!("{name}-absdiff.png")), abs_legend)?;
            write(out.join(format!("{name}-signed.png")), signed_legend)?;
            diffs.push((
                format!("|{name} - {}|, 0..{diff_scale}", context.reference),
                abs,
            ));
        } else {
            diffs.push((
                String::from("(reference)"),
                image::RgbImage::from_pixel(
                    image.width(),
                    image.height(),
                    image::Rgb([255, 255, 255]),
                ),
            ));
        }
        // The model coloured by each vertex's distance from the exact deformation.
        let colors: Vec<[u8; 4]> = measured.vertex_errors[index]
            .iter()
            .map(|&e| {
                let [r, g, b] = crate::view::rgb8(colormap::turbo((e / error_scale) as f32));
                [r, g, b, 255]
            })
            .collect();
        player.set_colors(Some(&colors))?;
        style.view_mode = ViewMode::Color;
        let error_image = player
            .render_with(settings_of(mode), &style, Readback::Image)?
            .image;
        player.set_colors(None)?;
        let error_image = image::DynamicImage::ImageRgba8(error_image).into_rgb8();
        let high = format!("{:.3}% of diagonal", error_scale * 100.0);
        let legend = compare::with_legend(
            &error_image,
            "vertex error vs exact",
            "0",
            &high,
            &colormap::turbo,
        )?;
        write(out.join(format!("{name}-vertex-error.png")), legend)?;
        errors.push((
            format!("{name} vertex error, 0..{:.3}%", error_scale * 100.0),
            error_image,
        ));
    }
    let mut all: Vec<(String, &image::RgbImage)> =
        tiles.iter().map(|(l, i)| (l.clone(), i)).collect();
    all.extend(diffs.iter().map(|(l, i)| (l.clone(), i)));
    all.extend(errors.iter().map(|(l, i)| (l.clone(), i)));
    let montage = compare::montage(&all, context.modes.len())?;
    write(out.join("montage.png"), montage)
}

fn compare_images(a: &Path, b: &Path, args: &CompareArgs) -> Result<()> {
    let load = |path: &Path| -> Result<image::RgbImage> {
        let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
        let reader = reader
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))?;
        reader
            .decode()
            .map(|i| i.into_rgb8())
            .map_err(|e| Error::parse(path, 0, format!("not a readable image: {e}")))
    };
    let (ia, ib) = (load(a)?, load(b)?);
    let names = (a.display().to_string(), b.display().to_string());
    let m = metrics::image_metrics(&ia, &ib, args.threshold, (&names.0, &names.1))?;
    let scale = m.max_abs.max(1);
    let abs = metrics::abs_diff_heatmap(&ia, &ib, scale);
    let signed = metrics::signed_diff_heatmap(&ia, &ib, scale);
    output::write_png_rgb(
        &args.out.join("absdiff.png"),
        &compare::with_legend(
            &abs,
            "largest channel difference",
            "0",
            &scale.to_string(),
            &colormap::turbo,
        )?,
    )?;
    output::write_png_rgb(
        &args.out.join("signed.png"),
        &compare::with_legend(
            &signed,
            "luma difference (B - A)",
            &format!("-{scale}"),
            &format!("+{scale}"),
            &|t| colormap::diverging(t * 2.0 - 1.0),
        )?,
    )?;
    let file_name = |p: &Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let tiles = [
        (format!("A: {}", file_name(a)), &ia),
        (format!("B: {}", file_name(b)), &ib),
        (format!("|B - A|, 0..{scale}"), &abs),
        ("B - A (blue darker, red brighter)".to_string(), &signed),
    ];
    let tiles: Vec<(String, &image::RgbImage)> =
        tiles.iter().map(|(l, i)| (l.clone(), *i)).collect();
    output::write_png_rgb(&args.out.join("montage.png"), &compare::montage(&tiles, 2)?)?;
    let report = CompareReport {
        source: format!("{} vs {}", names.0, names.1),
        frame: None,
        reference: names.0.clone(),
        normals: "-".into(),
        width: ia.width(),
        height: ia.height(),
        vertices: 0,
        modes: vec![ModeResult {
            mode: "B".into(),
            normals: "-".into(),
            image: Some(m),
            vertex: None,
            objects: Vec::new(),
        }],
    };
    print!("{}", report.table());
    output::write_bytes(&args.out.join("metrics.json"), report.to_json().as_bytes())
}
