//! `crusher profile`: frame times of several modes, interleaved frame by frame in one process,
//! per phase, with vertex-shader counts; optionally a sweep over vertex counts.

use std::io::Cursor;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::args::Size;
use super::session::Session;
use crate::ffd::BlendMode;
use crate::ffd::{DeformSettings, FullPath};
use crate::mesh::{Mesh, generate};
use crate::player::{Player, PlayerOverrides, RestDraw};
use crate::render::{FrameOutput, Readback};
use crate::report::profile::{
    self, Environment, MemoryUse, Profile, Sample, SkippedMode, SweepPoint,
};
use crate::scene::Scene;
use crate::{Error, Result, output};

/// `crusher profile`.
#[derive(Debug, Clone, Args)]
pub struct ProfileArgs {
    /// A built-in scene or scene file.
    #[arg(long, default_value = "lander")]
    pub scene: String,
    /// Replace the scene's model with this OBJ (or built-in), scaled and moved into its place.
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// How --model goes into the scene's place: place (scaled and moved) or rotate (turned
    /// first, so its longest extent lies along the place's longest).
    #[arg(long, value_name = "HOW", requires = "model")]
    pub fit: Option<crate::assets::Fit>,
    /// Comma-separated modes: blend modes (top4, top8, top4-cont, top8-cont, full64, exact,
    /// cpu), each optionally with `+prepass` (compute pre-pass) or `+storage` (full64 from a
    /// storage buffer), `rest` (the undeformed meshes, a pass-through baseline, one static
    /// mesh per object), `rest-merged` (every object's undeformed mesh merged into one: one
    /// draw per pass) and `rest-instanced` (undeformed as the deformed objects are drawn:
    /// objects that share a model as instances, one draw per model and pass).
    #[arg(long, value_delimiter = ',', default_value = "top4,full64,exact,cpu")]
    pub modes: Vec<ProfileMode>,
    /// Measured frames per mode.
    #[arg(long, default_value_t = 200)]
    pub frames: usize,
    /// Simulated frames per second: each frame advances the simulation by 1/fps seconds
    /// (default: the scene's rate; the demo advanced by real elapsed time).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Frames run first and not measured.
    #[arg(long, default_value_t = 20)]
    pub warmup: usize,
    /// Image size (default: the scene's).
    #[arg(long)]
    pub size: Option<Size>,
    /// Make the scene's model at least this many vertices (see --shape).
    #[arg(long)]
    pub vertices: Option<usize>,
    /// Repeat the scene's objects (or its one model) to this many objects, each in its own
    /// cell of a grid on the floor, and report the simulation's contacts between them apart.
    #[arg(long, value_name = "N")]
    pub objects: Option<usize>,
    /// How --vertices is reached: subdivide the model (the fewest levels that reach the count)
    /// or replace it by an ellipsoid of at least that many vertices filling its bounds.
    #[arg(long, value_enum, default_value_t = super::generate::Shape::Subdivide)]
    pub shape: super::generate::Shape,
    /// Also measure at about 10k, 100k and 1M vertices (or --sweep-vertices) and chart cost
    /// against vertex count.
    #[arg(long)]
    pub sweep: bool,
    /// The vertex counts of the sweep, comma-separated (implies --sweep).
    #[arg(long, value_delimiter = ',')]
    pub sweep_vertices: Option<Vec<usize>>,
    /// Skip reading the image back (and encoding it): the draw alone.
    #[arg(long)]
    pub no_readback: bool,
    /// Keep the model's own triangle order instead of optimising it for the vertex cache.
    #[arg(long)]
    pub keep_vertex_order: bool,
    /// Draw objects that share a model as instances of one mesh (on), each as a mesh of its
    /// own (off), or as the device is best at (auto: instanced on a GPU, not on a CPU device).
    #[arg(long, value_enum, default_value_t = crate::player::Instancing::Auto)]
    pub instancing: crate::player::Instancing,
    /// Output directory for profile.csv, profile.json and profile.png (and sweep files).
    #[arg(long)]
    pub out: PathBuf,
}

/// One profiled mode.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    Rest(RestDraw),
    Deform(DeformSettings),
}

/// One entry of `--modes`: its name as given and what it profiles.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileMode {
    name: String,
    mode: Mode,
}

impl std::str::FromStr for ProfileMode {
    type Err = Error;

    /// `rest`, `rest-merged`, `rest-instanced`, or a blend mode with `+prepass`, `+storage` or
    /// `+attributes` options.
    fn from_str(name: &str) -> Result<Self> {
        let name = name.trim();
        let rest = match name {
            "rest" => Some(RestDraw::PerObject),
            "rest-merged" => Some(RestDraw::Merged),
            "rest-instanced" => Some(RestDraw::Instanced),
            _ => None,
        };
        if let Some(how) = rest {
            return Ok(Self {
                name: name.to_string(),
                mode: Mode::Rest(how),
            });
        }
        let mut parts = name.split('+');
        let blend = BlendMode::parse(parts.next().unwrap_or(""))?;
        let mut settings = DeformSettings {
            blend,
            ..DeformSettings::default()
        };
        for option in parts {
            match option {
                "prepass" => settings.prepass = true,
                "storage" => settings.full_path = FullPath::Storage,
                "attributes" => settings.full_path = FullPath::Attributes,
                other => {
                    return Err(Error::Invalid(format!(
                        "mode `{name}`: unknown option `+{other}` (use +prepass or +storage)"
                    )));
                }
            }
        }
        settings.check()?;
        Ok(Self {
            name: name.to_string(),
            mode: Mode::Deform(settings),
        })
    }
}

/// Runs `crusher profile`.
pub fn run(session: &Session, args: &ProfileArgs, quiet: bool) -> Result<()> {
    if args.frames == 0 {
        return Err(Error::Invalid(
            "--frames 0: profile at least one frame".into(),
        ));
    }
    if args.modes.is_empty() {
        return Err(Error::Invalid("--modes is empty".into()));
    }
    let modes: Vec<(String, Mode)> = args
        .modes
        .iter()
        .map(|m| (m.name.clone(), m.mode.clone()))
        .collect();
    let sweep = match (&args.sweep_vertices, args.sweep) {
        (Some(counts), _) => counts.clone(),
        (None, true) => DEFAULT_SWEEP.to_vec(),
        (None, false) => Vec::new(),
    };
    if let Some(bad) = sweep.iter().find(|&&n| n == 0 || n > MAX_VERTICES) {
        return Err(Error::Invalid(format!(
            "--sweep-vertices {bad}: give counts from 1 to {MAX_VERTICES}"
        )));
    }
    let loaded = load_scene(args)?;
    let scene = match args.vertices {
        Some(n) => {
            let progress = super::spinner(quiet, format!("making a {n}-vertex mesh"));
            let scene = with_vertices(loaded.clone(), n, args.shape)?;
            progress.finish_and_clear();
            log_remade(&loaded, &scene, n);
            scene
        }
        None => loaded.clone(),
    };
    let ctx = session.context()?;
    output::create_dir(&args.out)?;
    let result = measure(
        session,
        &scene,
        &modes,
        args,
        args.frames,
        args.warmup,
        quiet,
    )?;
    print!("{}", result.table());
    output::write_bytes(&args.out.join("profile.csv"), result.csv().as_bytes())?;
    output::write_bytes(&args.out.join("profile.json"), result.to_json().as_bytes())?;
    result.chart(&args.out.join("profile.png"))?;
    if !sweep.is_empty() {
        let mut points = Vec::new();
        for &target in &sweep {
            let dense = with_vertices(loaded.clone(), target, args.shape)?;
            log_remade(&loaded, &dense, target);
            let frames = (args.frames / 4).clamp(5, 40);
            let p = measure(
                session,
                &dense,
                &modes,
                args,
                frames,
                3.min(args.warmup),
                quiet,
            )?;
            let median = |name: &str| {
                p.modes
                    .iter()
                    .find(|m| m.mode == name)
                    .map(|m| m.phase("total").median)
            };
            points.push(SweepPoint {
                vertices: p.vertices,
                median_ms: modes
                    .iter()
                    .map(|(name, _)| (name.clone(), median(name)))
                    .collect(),
            });
        }
        print!("\n{}", profile::sweep_table(&points));
        let json = serde_json::to_string_pretty(&points).unwrap_or_default();
        output::write_bytes(&args.out.join("sweep.json"), json.as_bytes())?;
        profile::sweep_chart(&points, &args.out.join("sweep.png"))?;
    }
    log::info!(
        "wrote profile.csv, profile.json and profile.png to {} ({})",
        args.out.display(),
        ctx.info.name
    );
    Ok(())
}

/// The most vertices `--vertices` and `--sweep-vertices` accept.
const MAX_VERTICES: usize = 16_000_000;

/// The vertex counts `--sweep` measures: the 10k, 100k and 1M.
const DEFAULT_SWEEP: [usize; 3] = [10_000, 100_000, 1_000_000];

/// The scene, with `--fps` applied.
fn load_scene(args: &ProfileArgs) -> Result<Scene> {
    let (model, fit) = (args.model.as_deref(), args.fit.unwrap_or_default());
    let mut scene = match args.objects {
        Some(count) => Scene::load_replicated(&args.scene, model, fit, count)?,
        None => Scene::load_with_model(&args.scene, model, fit)?,
    };
    if scene.object_count() > 1
        && (args.vertices.is_some() || args.sweep || args.sweep_vertices.is_some())
    {
        return Err(Error::Invalid(format!(
            "--vertices and --sweep remake one model; {} has {} objects (profile it without them, or with --objects 1)",
            scene.name,
            scene.object_count()
        )));
    }
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 100_000.0) {
            return Err(Error::Invalid(format!(
                "--fps {fps}: use a rate above 0 and at most 100000"
            )));
        }
        scene.fps = fps;
    }
    scene.check_frame_count("--frames", args.frames + args.warmup)?;
    Ok(scene)
}

/// The scene with its model made about `vertices` vertices.
fn with_vertices(
    mut scene: Scene,
    vertices: usize,
    shape: super::generate::Shape,
) -> Result<Scene> {
    if vertices == 0 {
        return Err(Error::Invalid("--vertices 0: give a vertex count".into()));
    }
    if vertices > MAX_VERTICES {
        return Err(Error::Limit(format!(
            "--vertices {vertices}: crusher profiles at most {MAX_VERTICES} vertices"
        )));
    }
    let file_skinned = scene.skeleton.as_ref().is_some_and(|s| s.skin.is_some());
    if file_skinned || scene.morph.is_some() {
        return Err(Error::Invalid(format!(
            "--vertices remakes the model; {}'s own skin weights and morph targets are per vertex of its file and cannot follow",
            scene.name
        )));
    }
    scene.mesh = match shape {
        super::generate::Shape::Subdivide => generate::subdivide_to(&scene.mesh, vertices),
        super::generate::Shape::Ellipsoid => {
            generate::ellipsoid(&scene.mesh.bounds(), vertices, [1.0, 0.8, 0.0])
        }
    };
    Ok(scene)
}

/// Logs what [`with_vertices`] made of `before`'s mesh (after any spinner is cleared, so the
/// line is not drawn over).
fn log_remade(before: &Scene, after: &Scene, vertices: usize) {
    log::info!(
        "--vertices {vertices}: {} ({} vertices) made {}, {} vertices",
        before.name,
        before.mesh.vertex_count(),
        after.mesh.name,
        after.mesh.vertex_count()
    );
}

fn measure(
    session: &Session,
    scene: &Scene,
    modes: &[(String, Mode)],
    args: &ProfileArgs,
    frames: usize,
    warmup: usize,
    quiet: bool,
) -> Result<Profile> {
    let ctx = session.context()?;
    let overrides = PlayerOverrides {
        size: args.size.map(|s| [s.width, s.height]),
        keep_vertex_order: args.keep_vertex_order,
        instancing: args.instancing,
        ..PlayerOverrides::default()
    };
    // Weights, vertex order and pipelines take seconds on a dense mesh, before any frame.
    let preparing = super::spinner(
        quiet,
        format!(
            "{}: preparing {} vertices for the GPU",
            scene.name,
            scene.meshes().map(Mesh::vertex_count).sum::<usize>()
        ),
    );
    let mut player = Player::new(ctx, scene.clone(), overrides)?;
    let profiling = player.enable_profiling()?;
    let vertices: usize = scene.meshes().map(Mesh::vertex_count).sum();
    let triangles: usize = scene.meshes().map(Mesh::triangle_count).sum();
    // Vertex-cache efficiency in the file's order against the optimised order.
    let (cache_before, cache_after) = if profiling.vertex_invocations {
        let mut original = Player::new(
            ctx,
            scene.clone(),
            PlayerOverrides {
                keep_vertex_order: true,
                ..overrides
            },
        )?;
        original.enable_profiling()?;
        let count = |p: &mut Player| -> Result<Option<f64>> {
            p.advance(0)?;
            let out = p.render_rest(Readback::Skip, RestDraw::PerObject)?;
            let t = out.timings;
            Ok(t.vertex_invocations.map(|v| {
                v.saturating_sub(t.overlay_vertices) as f64
                    / (t.surface_passes.max(1) as u64 * t.surface_vertices.max(1)) as f64
            }))
        };
        let before = count(&mut original)?;
        let after = if args.keep_vertex_order {
            before
        } else {
            count(&mut player)?
        };
        (before, after)
    } else {
        (None, None)
    };
    preparing.finish_and_clear();
    let progress = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new((frames + warmup) as u64)
    };
    let readback = if args.no_readback {
        Readback::Skip
    } else {
        Readback::Image
    };
    let draw_mode = |player: &mut Player, mode: &Mode| -> Result<FrameOutput> {
        match mode {
            Mode::Rest(how) => player.render_rest(readback, *how),
            Mode::Deform(settings) => {
                let style = player.style;
                player.render_with(*settings, &style, readback)
            }
        }
    };
    // A mode that a device limit rules out at this size (full64 from a storage buffer at a
    // million vertices, say) is left out with its reason rather than ending the profile.
    player.advance(0)?;
    let mut skipped = Vec::new();
    let mut runnable = Vec::new();
    for (name, mode) in modes {
        match draw_mode(&mut player, mode) {
            Ok(_) => runnable.push((name.clone(), mode.clone())),
            Err(Error::Limit(reason)) => {
                log::warn!("{name} skipped at {vertices} vertices: {reason}");
                skipped.push(SkippedMode {
                    mode: name.clone(),
                    reason,
                });
            }
            Err(e) => return Err(e),
        }
    }
    if runnable.is_empty() {
        let reasons: Vec<String> = skipped
            .iter()
            .map(|s| format!("{}: {}", s.mode, s.reason))
            .collect();
        return Err(Error::Limit(format!(
            "no requested mode can run at {vertices} vertices on this device ({})",
            reasons.join("; ")
        )));
    }
    let modes = &runnable;
    // The sample table is written in full before the first frame, so its pages are resident
    // from the start: the memory growth the profile reports is the renderer's, not its own.
    let mut samples = vec![Sample::default(); frames * modes.len()];
    let mut recorded = 0;
    let mut memory: Option<MemoryUse> = None;
    for k in 0..frames + warmup {
        let played = player.advance(k)?;
        for (m, (_, mode)) in modes.iter().enumerate() {
            let started = Instant::now();
            let output = draw_mode(&mut player, mode)?;
            let render = started.elapsed();
            let encode_started = Instant::now();
            if !args.no_readback {
                let mut bytes = Vec::new();
                image::DynamicImage::ImageRgba8(output.image)
                    .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
                    .map_err(|e| Error::Invalid(format!("PNG encoding: {e}")))?;
            }
            let encode = encode_started.elapsed();
            if k < warmup {
                continue;
            }
            let t = output.timings;
            let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
            let simulate = ms(played.simulate);
            let contacts = ms(played.contacts);
            let palette = ms(played.palette);
            samples[recorded] = Sample {
                frame: k,
                mode: m,
                ms: [
                    simulate,
                    contacts,
                    palette,
                    ms(t.upload),
                    ms(t.cpu_deform),
                    ms(t.record),
                    ms(t.submit),
                    ms(t.wait),
                    ms(t.readback),
                    ms(encode),
                    simulate + contacts + palette + ms(render) + ms(encode),
                ],
                vertex_invocations: t.vertex_invocations,
                surface_passes: t.surface_passes,
                surface_vertices: t.surface_vertices,
                overlay_vertices: t.overlay_vertices,
                gpu_ms: t.gpu_ms,
            };
            recorded += 1;
        }
        progress.inc(1);
        // Resident memory after the warm-up, then every 64 frames and after the last: a soak
        // run shows growth here (reading /proc costs microseconds, outside the timed phases).
        let last = k + 1 == frames + warmup;
        if k + 1 == warmup.max(1) {
            memory = resident_kib().map(|kib| MemoryUse {
                after_warmup_kib: kib,
                peak_kib: kib,
                end_kib: kib,
            });
        } else if let Some(m) = memory.as_mut()
            && (k % 64 == 0 || last)
            && let Some(kib) = resident_kib()
        {
            m.peak_kib = m.peak_kib.max(kib);
            if last {
                m.end_kib = kib;
            }
        }
    }
    progress.finish_and_clear();
    samples.truncate(recorded);
    let names: Vec<String> = modes.iter().map(|(n, _)| n.clone()).collect();
    let info = &ctx.info;
    let timestamps = if profiling.timestamps {
        "per pass, from device timestamps".to_string()
    } else if info.device_type == ash::vk::PhysicalDeviceType::CPU {
        "not reported: lavapipe writes timestamps from its rasteriser threads, so they do not bracket a draw; times are CPU wall clock per phase".to_string()
    } else {
        "not available on this device".to_string()
    };
    let size = args.size.map_or(scene.size, |s| [s.width, s.height]);
    Ok(Profile {
        scene: scene.name.clone(),
        objects: scene.object_count(),
        meshes: player.mesh_count(),
        vertices,
        triangles,
        width: size[0],
        height: size[1],
        frames,
        warmup,
        readback: !args.no_readback,
        environment: Environment::here(
            info.name.clone(),
            format!("{} {}", info.driver_name, info.driver_info),
            timestamps,
        ),
        cache_before,
        cache_after,
        modes: Profile::summarise(&names, &samples),
        skipped,
        memory,
        samples,
    })
}

/// The process's resident set size in KiB (`VmRSS` in /proc/self/status), where Linux has it.
fn resident_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
