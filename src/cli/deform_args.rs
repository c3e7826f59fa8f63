//! `crusher deform`'s arguments and what the OBJ path (`cli::deform`) and the glTF path
//! (`cli::deform_gltf`) both do with them: check them, deform the points with the chosen
//! backend and blend mode, and time a `--repeat` run. Below both paths, so they need only it.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use glam::DVec3;

use super::session::Session;
use crate::deformable::Deformable;
use crate::ffd::blend::Weights;
use crate::ffd::{BlendMode, DeformSettings, NormalMode, deform_reference};
use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// Untimed deformations before a `--repeat` measurement: at least this many, for at least
/// [`WARMUP_TIME`].
const WARMUP_RUNS: usize = 2;
const WARMUP_TIME: std::time::Duration = std::time::Duration::from_millis(200);

/// Where the deformation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The CPU deformers (f32 and multi-threaded; `--reference` for the f64 one).
    Cpu,
    /// The GPU blend path, read back from the GPU.
    Gpu,
}

/// `crusher deform`.
#[derive(Debug, Clone, Args)]
pub struct DeformArgs {
    /// OBJ or glTF model to deform, or a built-in (`builtin:taxi`, `builtin:lander-car`,
    /// `builtin:arm`, `builtin:cesium-man`).
    #[arg(long, required_unless_present = "scene", conflicts_with = "scene")]
    pub model: Option<PathBuf>,
    /// Instead of a model: a scene (built-in or TOML) whose every object is written deformed
    /// as the simulation has it at --frame, in world space (OBJ: `o NAME` per object; glTF: a
    /// node per object).
    #[arg(long, conflicts_with_all = ["lattice", "time", "reference", "prepass"])]
    pub scene: Option<String>,
    /// With --scene: the frame (default 0).
    #[arg(long, requires = "scene")]
    pub frame: Option<usize>,
    /// Lattice file (crusher's JSON or PyGeM's .prm), or `lander` for the demo's lattice at
    /// rest. Optional for a rigged glTF model posed at --time: without it, the pose alone.
    #[arg(long)]
    pub lattice: Option<PathBuf>,
    /// Blend mode: exact (the default), full64, topK or topK-cont (K = 1..64 on the CPU).
    #[arg(long)]
    pub blend: Option<BlendMode>,
    /// Where to deform.
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// Normals: rest keeps the `vn` lines; blended or jacobian rewrites them.
    #[arg(long, default_value = "rest", value_parser = parse_normals)]
    pub normals: NormalMode,
    /// Use the exact f64 reference deformer (CPU backend, exact or full64).
    #[arg(long)]
    pub reference: bool,
    /// Run the deformation this many times and report the median time (benchmarking; the
    /// output is the same every time). Untimed runs come first (at least two, for at least
    /// 0.2 s, as in the Blender peer script): on a VM the second core takes tens of
    /// milliseconds to come up to speed, and the median is of the steady state.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// GPU backend: deform in the compute pre-pass instead of the vertex shader.
    #[arg(long)]
    pub prepass: bool,
    /// GPU backend: where full64 keeps its weights.
    #[arg(long, value_name = "PATH", default_value_t = crate::ffd::FullPath::Auto)]
    pub full64_path: crate::ffd::FullPath,
    /// glTF model: pose its rig by its animation at this time first (seconds).
    #[arg(long, value_name = "SECONDS")]
    pub time: Option<f64>,
    /// glTF model: the animation `--time` poses by, by name or index (default the first).
    #[arg(long, value_name = "NAME|INDEX", requires = "time")]
    pub animation: Option<String>,
    /// File to write: .obj for an OBJ model; .gltf, .glb or .obj for a glTF model or a scene.
    #[arg(long)]
    pub out: PathBuf,
}

impl DeformArgs {
    /// The model `--model` names (empty with `--scene`, which `crusher deform` takes
    /// first).
    #[must_use]
    pub fn model_path(&self) -> &std::path::Path {
        self.model
            .as_deref()
            .unwrap_or_else(|| std::path::Path::new(""))
    }

    /// The blend mode: `--blend`, or exact.
    #[must_use]
    pub fn blend(&self) -> BlendMode {
        self.blend.unwrap_or(BlendMode::Exact)
    }
}

fn parse_normals(name: &str) -> std::result::Result<NormalMode, String> {
    match NormalMode::parse(name) {
        Ok(NormalMode::Recompute) => {
            Err("recompute needs the rendered mesh: use `render` or `compare`".into())
        }
        Ok(mode) => Ok(mode),
        Err(e) => Err(e.to_string()),
    }
}

/// What the spinner says while `points` deform (`--repeat` times).
pub(super) fn deforming_message(args: &DeformArgs, points: usize) -> String {
    let times = if args.repeat > 1 {
        format!(" {} times", args.repeat)
    } else {
        String::new()
    };
    format!("deforming {points} points{times}")
}

/// Refuses, for a run without `--lattice` (a glTF model posed at `--time` and written as it
/// is), the options that say how to deform: nothing would take them.
pub(super) fn check_no_deform_options(args: &DeformArgs) -> Result<()> {
    let given = [
        (args.blend.is_some(), "--blend"),
        (args.backend != Backend::Cpu, "--backend"),
        (args.normals != NormalMode::Rest, "--normals"),
        (args.reference, "--reference"),
        (args.repeat > 1, "--repeat"),
        (args.prepass, "--prepass"),
        (
            args.full64_path != crate::ffd::FullPath::Auto,
            "--full64-path",
        ),
    ];
    match given.iter().find(|(is_given, _)| *is_given) {
        Some((_, option)) => Err(Error::Invalid(format!(
            "{option} says how to deform through a lattice: give --lattice too (without one, \
             `deform --time` writes the pose alone)"
        ))),
        None => Ok(()),
    }
}

/// What [`deform_points`] returns: the deformed positions and normals, and how long the
/// deformation took.
pub(super) struct Deformed {
    pub positions: Vec<DVec3>,
    pub normals: Vec<DVec3>,
    /// One deformation (the median of `--repeat` after warm-up): for the CPU the deformer's
    /// setup and run, for the GPU a frame (palette upload, deformation, capture, readback).
    pub seconds: f64,
    /// `--repeat`'s count when above one.
    pub repeat: usize,
    /// The GPU's one-time setup: renderer, GPU mesh, blend data, pipelines (its first frame).
    pub setup_seconds: Option<f64>,
}

impl Deformed {
    /// " in X ms (median of N after warm-up; one-time setup Y ms)", for the log line.
    pub fn timing(&self) -> String {
        let mut notes = Vec::new();
        if self.repeat > 1 {
            notes.push(format!("median of {} after warm-up", self.repeat));
        }
        if let Some(setup) = self.setup_seconds {
            notes.push(format!("one-time setup {:.1} ms", setup * 1e3));
        }
        let notes = if notes.is_empty() {
            String::new()
        } else {
            format!(" ({})", notes.join("; "))
        };
        format!(
            " in {:.3} ms{notes} ({:.1} M vertices/s)",
            self.seconds * 1e3,
            self.positions.len() as f64 / self.seconds.max(1e-9) / 1e6
        )
    }
}

/// Deforms `points` with `rest_normals` (one per point) as `args` asks, `--repeat` times,
/// without file reading, conversions or writing.
pub(super) fn deform_points(
    session: &Session,
    args: &DeformArgs,
    lattice: &crate::ffd::Lattice,
    palette: &crate::ffd::Palette,
    points: &[DVec3],
    rest_normals: &[DVec3],
) -> Result<Deformed> {
    let vertices = SurfaceVertex::from_f64(points, rest_normals);
    let deform_seconds: f64;
    let mut setup_seconds = None;
    let (positions, normals): (Vec<DVec3>, Vec<DVec3>) = match args.backend {
        Backend::Gpu => {
            if args.reference {
                return Err(Error::Invalid(
                    "--reference is a CPU deformer: use --backend cpu".into(),
                ));
            }
            if args.blend().deforms_on_host() {
                return Err(Error::Invalid(
                    "--blend cpu deforms on the CPU: use --backend cpu".into(),
                ));
            }
            let settings = DeformSettings {
                blend: args.blend(),
                normals: args.normals,
                prepass: args.prepass,
                full_path: args.full64_path,
                capture: true,
            };
            settings.check()?;
            let ctx = session.context()?;
            let mesh = crate::mesh::generate::point_cloud(&vertices);
            // The renderer, the GPU mesh and its blend data are made once; each repetition
            // is a frame: palette upload, deformation, capture and readback.
            let setup_started = Instant::now();
            let mut renderer = crate::render::Renderer::new(
                ctx,
                crate::render::TargetDesc {
                    width: 1,
                    height: 1,
                    samples: 1,
                },
            )?;
            let mut deformable = crate::render::DeformableMesh::new(ctx, &mesh, lattice)?;
            let mut captured = Vec::new();
            let mut capture = || -> Result<()> {
                captured = crate::render::capture_with(
                    &mut renderer,
                    &mut deformable,
                    palette,
                    &[],
                    settings,
                )?;
                Ok(())
            };
            // The first frame builds the mode's pipelines and weights: part of the setup.
            capture()?;
            setup_seconds = Some(setup_started.elapsed().as_secs_f64());
            deform_seconds = steady_median(args.repeat, capture)?;
            captured
                .iter()
                .map(|v| {
                    (
                        glam::Vec3::from(v.position).as_dvec3(),
                        glam::Vec3::from(v.normal).as_dvec3(),
                    )
                })
                .unzip()
        }
        Backend::Cpu if args.reference => {
            if args.blend().is_pruned() {
                return Err(Error::Invalid(
                    "--reference deforms with all weights: use --blend exact".into(),
                ));
            }
            // The reference reads the file's values at full precision.
            let (points, rest_normals) = (points.to_vec(), rest_normals.to_vec());
            let mut deformed = Default::default();
            deform_seconds = steady_median(args.repeat, || {
                deformed =
                    deform_reference(lattice, palette, &points, &rest_normals, args.normals)?;
                Ok(())
            })?;
            deformed
        }
        Backend::Cpu => {
            // A copy, so the output's pages are touched here rather than inside the timing.
            let mut out = vertices.clone();
            let source = Deformable::points(vertices.clone(), lattice);
            if args.blend().deforms_joints() {
                return Err(Error::Invalid(
                    "--blend joints deforms a skeleton's joints: use it on a scene with a [skeleton] (crusher animate --scene arm --blend joints)".into(),
                ));
            }
            match args.blend().weights() {
                Weights::Pruned { .. } => {
                    // Pruned and packed the GPU's way, so CPU and GPU top-K agree; the
                    // pruning is part of every repetition (the weights are not cached here).
                    let settings = DeformSettings {
                        blend: args.blend(),
                        normals: args.normals,
                        ..DeformSettings::default()
                    };
                    deform_seconds = steady_median(args.repeat, || {
                        out = source.surface(palette, &[], &settings)?;
                        Ok(())
                    })?;
                }
                Weights::All | Weights::Evaluated | Weights::Host => {
                    deform_seconds = steady_median(args.repeat, || {
                        source.deform_into(palette, &[], args.normals, &mut out)
                    })?;
                }
            }
            out.iter()
                .map(|v| {
                    (
                        glam::Vec3::from(v.position).as_dvec3(),
                        glam::Vec3::from(v.normal).as_dvec3(),
                    )
                })
                .unzip()
        }
    };
    Ok(Deformed {
        positions,
        normals,
        seconds: deform_seconds,
        repeat: args.repeat,
        setup_seconds,
    })
}

/// Runs `deform` once, or with `repeat` > 1 after untimed warm-up runs (at least
/// [`WARMUP_RUNS`], for at least [`WARMUP_TIME`]) `repeat` more times: the seconds of the one
/// run, or the median of the timed ones.
fn steady_median(repeat: usize, mut deform: impl FnMut() -> Result<()>) -> Result<f64> {
    if repeat > 1 {
        let warm_started = Instant::now();
        let mut runs = 0;
        while runs < WARMUP_RUNS || warm_started.elapsed() < WARMUP_TIME {
            deform()?;
            runs += 1;
        }
    }
    let mut times = Vec::with_capacity(repeat.max(1));
    for _ in 0..repeat.max(1) {
        let started = Instant::now();
        deform()?;
        times.push(started.elapsed().as_secs_f64());
    }
    Ok(crate::report::stats::Stats::of(&times).median)
}
