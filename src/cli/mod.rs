//! The command line: argument types (clap derive) and the subcommands they run.
//!
//! Every subcommand returns the library's [`Result`]; `main` prints an error as one `error:`
//! line and exits with code 2. Output files are written atomically (see [`crate::output`]).

mod analyze;
mod animate;
mod compare;
mod deform;
mod deform_gltf;
mod generate;
mod profile;
mod render;
mod view;

use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

use crate::gpu::{Context, ContextDesc};

pub use analyze::AnalyzeArgs;
pub use animate::AnimateArgs;
pub use compare::{CompareArgs, FrameRange};
pub use deform::{Backend, DeformArgs};
pub use generate::GenerateArgs;
pub use profile::ProfileArgs;
pub use render::RenderArgs;
pub use view::ViewArgs;

use crate::shade::ShadeTable;
use crate::view::{Camera, Light};
use crate::view::{Style, View};
use crate::{Error, Result, output};

/// Squash and stretch cartoon models with a Bezier free-form deformation lattice evaluated by
/// hardware vertex blending on Vulkan (Mesa lavapipe or any Vulkan 1.3 device).
#[derive(Debug, Parser)]
#[command(name = "crusher", version, propagate_version = true)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
    /// Which Vulkan device, and validation.
    #[command(flatten)]
    pub gpu: GpuArgs,
    /// Print only warnings and errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Print debug messages too (repeat for trace).
    #[arg(long, short, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
}

impl Cli {
    /// The log level the flags ask for.
    #[must_use]
    pub fn verbosity(&self) -> log::LevelFilter {
        match (self.quiet, self.verbose) {
            (true, _) => log::LevelFilter::Warn,
            (false, 0) => log::LevelFilter::Info,
            (false, 1) => log::LevelFilter::Debug,
            (false, _) => log::LevelFilter::Trace,
        }
    }
}

/// Options for the Vulkan device.
#[derive(Debug, Clone, Args)]
pub struct GpuArgs {
    /// Enable the Khronos validation layer with synchronisation validation; every message goes
    /// to the log (also on with CRUSHER_VALIDATE=1).
    #[arg(long, global = true)]
    pub validate: bool,
    /// Use the first Vulkan device whose name contains this text (case-insensitive).
    #[arg(long, global = true, value_name = "SUBSTRING")]
    pub device: Option<String>,
}

/// The GPU a command runs on, opened on first use so that bad input fails before any device
/// work (and fails the same way on machines without a GPU).
pub struct Session {
    gpu: GpuArgs,
    context: std::sync::OnceLock<Arc<Context>>,
}

impl Session {
    /// A session that opens its device on first use.
    #[must_use]
    pub fn new(gpu: GpuArgs) -> Self {
        Self {
            gpu,
            context: std::sync::OnceLock::new(),
        }
    }

    /// A session on an already open context (tests use this to count validation messages).
    pub fn with_context(ctx: Arc<Context>) -> Self {
        let session = Self::new(GpuArgs {
            validate: ctx.validation_enabled(),
            device: None,
        });
        let _ = session.context.set(ctx);
        session
    }

    /// The Vulkan context if a command has opened it.
    pub fn opened_context(&self) -> Option<&Arc<Context>> {
        self.context.get()
    }

    /// The Vulkan context, opened now if it is not yet.
    pub fn context(&self) -> Result<&Arc<Context>> {
        if let Some(ctx) = self.context.get() {
            return Ok(ctx);
        }
        let ctx = Context::new(&ContextDesc::from_env(
            self.gpu.validate,
            self.gpu.device.clone(),
        )?)?;
        Ok(self.context.get_or_init(|| ctx))
    }

    /// Opens the device with a window's surface extensions (and the swapchain); fails if a
    /// context without them is already open.
    #[cfg(feature = "view")]
    pub fn context_with_window(
        &self,
        extensions: Vec<&'static std::ffi::CStr>,
    ) -> Result<&Arc<Context>> {
        if self.context.get().is_some() {
            return Err(Error::Invalid(
                "the Vulkan device was opened before the window".into(),
            ));
        }
        let mut desc = ContextDesc::from_env(self.gpu.validate, self.gpu.device.clone())?;
        desc.window_extensions = extensions;
        let ctx = Context::new(&desc)?;
        Ok(self.context.get_or_init(|| ctx))
    }
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("gpu", &self.gpu)
            .finish_non_exhaustive()
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a toon-shaded, outlined model to a PNG image.
    Render(RenderArgs),
    /// Deform an OBJ or glTF model with a lattice file (or pose a rigged glTF) and write it back
    /// with only its positions (and normals) replaced.
    Deform(DeformArgs),
    /// Report what pruning to K weights per vertex keeps and costs, against the exact FFD.
    Analyze(AnalyzeArgs),
    /// Play a scene: numbered PNG frames and an animated GIF.
    Animate(AnimateArgs),
    /// Compare blend modes on a scene frame (or two images): heatmaps, montage, metrics.
    Compare(CompareArgs),
    /// Profile frame times of several modes, interleaved, per phase, with vertex-shader counts.
    Profile(ProfileArgs),
    /// Play a scene live in a window: pull CVs with the mouse (or replay a script headless).
    View(ViewArgs),
    /// Write a dense test mesh (an ellipsoid or a subdivided model) as OBJ.
    Generate(GenerateArgs),
    /// List the built-in scenes, or print one's TOML to start a scene of your own from.
    Scenes(ScenesArgs),
    /// Print a shell completion script (see README for where to put it).
    Completions(CompletionsArgs),
    /// Print crusher's manual page (roff), or write a page per command into a folder.
    Man(ManArgs),
}

/// Options of `crusher scenes`.
#[derive(Debug, Clone, Args)]
pub struct ScenesArgs {
    /// Print this built-in scene's TOML instead of the list.
    #[arg(long, value_name = "NAME")]
    pub show: Option<String>,
}

/// Options of `crusher completions`.
#[derive(Debug, Clone, Args)]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Options of `crusher man`.
#[derive(Debug, Clone, Args)]
pub struct ManArgs {
    /// Write `crusher.1` and one `crusher-COMMAND.1` per command into this folder instead of
    /// printing `crusher.1`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
}

/// An image size, `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Pixels across.
    pub width: u32,
    /// Pixels down.
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| format!("`{v}` in `{s}` is not a whole number"))
        };
        let size = Size {
            width: parse(w)?,
            height: parse(h)?,
        };
        if size.width == 0 || size.height == 0 {
            return Err(format!("`{s}` is empty: both sides must be at least 1"));
        }
        Ok(size)
    }
}

/// Three comma-separated numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triple(pub Vec3);

impl FromStr for Triple {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let parts: Vec<&str> = s.split(',').collect();
        if parts.len() != 3 {
            return Err(format!("`{s}` is not three comma-separated numbers X,Y,Z"));
        }
        let mut v = [0.0f32; 3];
        for (slot, part) in v.iter_mut().zip(&parts) {
            *slot = part
                .trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{part}` in `{s}` is not a finite number"))?;
        }
        Ok(Triple(Vec3::from(v)))
    }
}

/// Which camera frames the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraChoice {
    /// The demo's camera if it frames the model well, else `three-quarter`.
    Auto,
    /// Lander's demo camera exactly (right for the demo car and the taxicab).
    Demo,
    /// The demo's view direction, moved to fit the model's bounds.
    Fit,
    /// A three-quarter view from above, as close as frames the model.
    ThreeQuarter,
}

/// Camera and light options. Each is `None` unless given: a scene keeps its own camera and
/// light except where one is given.
#[derive(Debug, Clone, Args)]
pub struct CameraArgs {
    /// Camera placement (default auto); --eye/--target override it with a look-at camera.
    #[arg(long, value_enum)]
    pub camera: Option<CameraChoice>,
    /// Eye position X,Y,Z for a look-at camera.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub eye: Option<Triple>,
    /// Point looked at (default: the model's centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub target: Option<Triple>,
    /// Up direction for a look-at camera (default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub up: Option<Triple>,
    /// Vertical field of view in degrees for a look-at camera (default 60).
    #[arg(long, allow_hyphen_values = true)]
    pub fov: Option<f32>,
    /// Direction towards the light in eye space (default the demo's, 0,0.8,0.3).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub light: Option<Triple>,
}

impl CameraArgs {
    /// The look-at camera `--eye` asks for, checked, looking at `centre` unless `--target`
    /// says; `None` without `--eye`. `--target`, `--up` and `--fov` without `--eye` are refused
    /// (they would mean nothing), as is `--camera` with it.
    fn look_at(&self, centre: Vec3) -> Result<Option<(Vec3, Vec3, Vec3, f32)>> {
        let Some(eye) = self.eye else {
            let lonely = [
                (self.target.is_some(), "--target"),
                (self.up.is_some(), "--up"),
                (self.fov.is_some(), "--fov"),
            ];
            if let Some((_, option)) = lonely.iter().find(|(given, _)| *given) {
                return Err(Error::Invalid(format!(
                    "{option} places a look-at camera: give --eye too"
                )));
            }
            return Ok(None);
        };
        if self.camera.is_some() {
            return Err(Error::Invalid(
                "--camera and --eye both place the camera: give one".into(),
            ));
        }
        let fov = self.fov.unwrap_or(60.0);
        if !(1.0..=179.0).contains(&fov) {
            return Err(Error::Invalid(format!(
                "--fov {fov} is outside 1..=179 degrees"
            )));
        }
        let target = self.target.map_or(centre, |t| t.0);
        let up = self.up.map_or(Vec3::Y, |u| u.0);
        if (target - eye.0).length() < 1e-6 {
            return Err(Error::Invalid(
                "--eye and --target are the same point".into(),
            ));
        }
        if up.length() < 1e-9 {
            return Err(Error::Invalid("--up must not be the zero vector".into()));
        }
        if (target - eye.0).cross(up).length() < 1e-9 {
            return Err(Error::Invalid(
                "--up is parallel to the view direction".into(),
            ));
        }
        Ok(Some((eye.0, target, up, fov)))
    }

    /// The light `--light` asks for, if given.
    fn given_light(&self) -> Result<Option<Light>> {
        self.light
            .map(|l| {
                Light::new(l.0)
                    .ok_or_else(|| Error::Invalid("--light must not be the zero vector".into()))
            })
            .transpose()
    }

    /// The view for a model with vertices `points` in an image of `aspect`.
    pub fn view(&self, points: &[Vec3], aspect: f32) -> Result<View> {
        let bounds =
            &crate::mesh::Bounds::of(points.iter().copied()).unwrap_or(crate::mesh::Bounds {
                min: Vec3::ZERO,
                max: Vec3::ZERO,
            });
        let light = self.given_light()?.unwrap_or_else(Light::demo);
        let camera = match self.look_at(bounds.center())? {
            Some((eye, target, up, fov)) => Camera::look_at(eye, target, up, fov),
            None => match self.camera.unwrap_or(CameraChoice::Auto) {
                CameraChoice::Demo => Camera::demo(),
                CameraChoice::Fit => {
                    let camera = Camera::fit(bounds, aspect);
                    if let Some(axis) = camera.sees_edge_on(bounds) {
                        log::warn!(
                            "--camera fit looks along the model's flat plane (it has no extent \
                             along {}) and sees it edge-on: nothing to draw; --camera \
                             three-quarter or auto sees it",
                            ["x", "y", "z"][axis]
                        );
                    }
                    camera
                }
                CameraChoice::ThreeQuarter => Camera::three_quarter(points, aspect),
                CameraChoice::Auto => {
                    let (camera, is_demo) = Camera::auto(points, aspect);
                    log::debug!(
                        "camera: {}",
                        if is_demo {
                            "the demo's"
                        } else {
                            "fitted to the model"
                        }
                    );
                    camera
                }
            },
        };
        Ok(View { camera, light })
    }

    /// `scene` with the camera and light that were given in place of its own.
    pub fn apply_to(&self, scene: &mut crate::scene::Scene) -> Result<()> {
        use crate::scene::CameraSpec;
        let centre = crate::mesh::Bounds::of(scene.mesh.positions.iter().copied())
            .map_or(Vec3::ZERO, |b| b.center());
        if let Some((eye, target, up, fov)) = self.look_at(centre)? {
            scene.camera = CameraSpec::LookAt {
                eye,
                target,
                up,
                fov,
            };
        } else if let Some(choice) = self.camera {
            scene.camera = match choice {
                CameraChoice::Auto => CameraSpec::Auto,
                CameraChoice::Demo => CameraSpec::Demo,
                CameraChoice::Fit => CameraSpec::Fit,
                CameraChoice::ThreeQuarter => CameraSpec::ThreeQuarter,
            };
        }
        if let Some(light) = self.given_light()? {
            scene.light = light;
        }
        Ok(())
    }
}

/// How the image looks. Each is `None` unless given: a scene keeps its own look except where
/// one is given.
#[derive(Debug, Clone, Args)]
pub struct StyleArgs {
    /// Shade table: twoshad (default), default, oneshad, flat, gradient, builtin, or a .shd file.
    #[arg(long)]
    pub shade: Option<String>,
    /// Outline width in pixels (default 2; 0 turns outlines off).
    #[arg(long, allow_hyphen_values = true)]
    pub outline_width: Option<f32>,
    /// Outline colour R,G,B in 0..1 (default 0,0,0).
    #[arg(long, value_name = "R,G,B")]
    pub outline_color: Option<Triple>,
    /// Background colour R,G,B in 0..1 (default 0.62,0.76,0.88).
    #[arg(long, value_name = "R,G,B")]
    pub background: Option<Triple>,
    /// Samples per pixel (1, 2, 4 or 8; default 4) for antialiasing.
    #[arg(long)]
    pub samples: Option<u32>,
}

/// Samples per pixel where neither the command line nor a scene says.
pub const DEFAULT_SAMPLES: u32 = 4;

impl StyleArgs {
    /// The default style with the options given, checked.
    pub fn style(&self) -> Result<Style> {
        self.style_over(Style::default())
    }

    /// `base` with the options given in place of its own, checked.
    pub fn style_over(&self, base: Style) -> Result<Style> {
        let mut style = base;
        if let Some(width) = self.outline_width {
            if !(0.0..=64.0).contains(&width) {
                return Err(Error::Invalid(format!(
                    "--outline-width {width} is outside 0..=64 pixels"
                )));
            }
            style.outline_width_px = width;
        }
        let unit = |name: &str, c: Triple| -> Result<[f32; 3]> {
            if c.0.cmplt(Vec3::ZERO).any() || c.0.cmpgt(Vec3::ONE).any() {
                return Err(Error::Invalid(format!(
                    "{name} components must be within 0..1"
                )));
            }
            Ok(c.0.to_array())
        };
        if let Some(shade) = &self.shade {
            style.shade = ShadeTable::from_name_or_file(shade)?;
        }
        if let Some(color) = self.background {
            style.background = unit("--background", color)?;
        }
        if let Some(color) = self.outline_color {
            style.outline_color = unit("--outline-color", color)?;
        }
        Ok(style)
    }
}

/// What `crusher --version` prints: the version, the commit it was built from where known,
/// and the Vulkan loader's version (or why it could not be loaded), one per line.
#[must_use]
pub fn version_text() -> String {
    let commit = option_env!("CRUSHER_GIT_COMMIT")
        .map(|c| format!(" (commit {c})"))
        .unwrap_or_default();
    let loader = match crate::gpu::loader_version() {
        Ok(version) => format!("Vulkan loader {version}"),
        Err(e) => format!("Vulkan loader: none ({e})"),
    };
    format!("crusher {}{commit}\n{loader}\n", env!("CARGO_PKG_VERSION"))
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    let session = Session::new(cli.gpu.clone());
    let quiet = cli.quiet;
    run_command(&session, cli.command, quiet)
}

/// Runs `command` in `session` (progress bars hidden).
pub fn run_in(session: &Session, command: Command) -> Result<()> {
    run_command(session, command, true)
}

fn run_command(session: &Session, command: Command, quiet: bool) -> Result<()> {
    match command {
        Command::Render(args) => render::run(session, &args, quiet),
        Command::Deform(args) => deform::run(session, &args, quiet),
        Command::Analyze(args) => analyze::run(&args, quiet),
        Command::Animate(args) => animate::run(session, &args, quiet),
        Command::Compare(args) => compare::run(session, &args, quiet),
        Command::Profile(args) => profile::run(session, &args, quiet),
        Command::Generate(args) => generate::run(&args, quiet),
        Command::View(args) => view::run(session, &args, quiet),
        Command::Scenes(args) => animate::list_scenes(args.show.as_deref()),
        Command::Completions(args) => {
            let mut command = <Cli as clap::CommandFactory>::command();
            let mut script = Vec::new();
            clap_complete::generate(args.shell, &mut command, "crusher", &mut script);
            print_stdout(&script)
        }
        Command::Man(args) => write_manual(args.out.as_deref()),
    }
}

/// A spinner on stderr saying `message` while a long step runs (clear it before printing to
/// stdout). Hidden with `-q` and wherever stderr is not a terminal, so pipes and logs stay
/// clean.
pub(crate) fn spinner(quiet: bool, message: String) -> indicatif::ProgressBar {
    // Off a terminal no ticker thread either: it would wake through timed runs for nothing.
    if quiet || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return indicatif::ProgressBar::hidden();
    }
    let spinner = indicatif::ProgressBar::new_spinner().with_message(message);
    spinner.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    spinner
}

/// Writes `bytes` to standard output; a closed pipe (`crusher man | head`) is an error, not
/// a panic.
pub(crate) fn print_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(bytes)
        .and_then(|()| stdout.flush())
        .map_err(|e| Error::io("standard output", e))
}

/// Prints `crusher.1`, or writes it and a page per subcommand (`crusher-render.1`, ...) into
/// `out`, each file atomically.
fn write_manual(out: Option<&Path>) -> Result<()> {
    // Building names each subcommand `crusher-NAME` (its display name), which titles its page
    // and its file, as git's are.
    let mut command = <Cli as clap::CommandFactory>::command().disable_help_subcommand(true);
    command.build();
    let mut pages = Vec::new();
    for page_of in std::iter::once(&command).chain(command.get_subcommands()) {
        let man = clap_mangen::Man::new(page_of.clone());
        let mut page = Vec::new();
        man.render(&mut page)
            .map_err(|e| Error::Invalid(format!("cannot render the manual page: {e}")))?;
        pages.push((man.get_filename(), page));
        if out.is_none() {
            break;
        }
    }
    let Some(dir) = out else {
        return print_stdout(&pages[0].1);
    };
    output::create_dir(dir)?;
    for (file, page) in &pages {
        output::write_bytes(&dir.join(file), page)?;
    }
    log::info!("wrote {} manual pages to {}", pages.len(), dir.display());
    Ok(())
}

/// How the deformable mesh is blended on the GPU.
#[derive(Debug, Clone, Args)]
pub struct BlendArgs {
    /// Blend mode: top4, top8, top4-cont, top8-cont, full64, exact, cpu, or joints (scenes with a
    /// skeleton: the lattice deforms the joints).
    #[arg(long, value_name = "MODE")]
    pub blend: Option<crate::ffd::BlendMode>,
    /// Normals: rest (the article), blended (skinning), recompute (face normals after
    /// deformation) or jacobian (exact; exact and cpu modes).
    #[arg(long, value_name = "MODE", value_parser = parse_normal_mode)]
    pub normals: Option<crate::ffd::NormalMode>,
    /// Deform once in a compute pre-pass shared by the toon and outline passes.
    #[arg(long)]
    pub prepass: bool,
    /// Where full64 keeps its 64 weights: auto, attributes (16 vertex attributes) or storage
    /// (a storage buffer).
    #[arg(long, value_name = "PATH", default_value_t = crate::ffd::FullPath::Auto)]
    pub full64_path: crate::ffd::FullPath,
}

pub(crate) fn parse_normal_mode(name: &str) -> std::result::Result<crate::ffd::NormalMode, String> {
    crate::ffd::NormalMode::parse(name).map_err(|e| e.to_string())
}

/// The player overrides a command's `--size` and blend options ask for (the scene's own
/// settings where no blend option was given).
pub(crate) fn player_overrides(
    size: Option<Size>,
    blend: &BlendArgs,
) -> Result<crate::player::PlayerOverrides> {
    Ok(crate::player::PlayerOverrides {
        size: size.map(|s| [s.width, s.height]),
        settings: if blend.given() {
            Some(blend.settings()?)
        } else {
            None
        },
        ..crate::player::PlayerOverrides::default()
    })
}

impl BlendArgs {
    /// Whether any blend option was given.
    #[must_use]
    pub fn given(&self) -> bool {
        self.blend.is_some()
            || self.normals.is_some()
            || self.prepass
            || self.full64_path != crate::ffd::FullPath::Auto
    }

    /// The settings, checked.
    pub fn settings(&self) -> Result<crate::ffd::DeformSettings> {
        let settings = crate::ffd::DeformSettings {
            blend: self.blend.unwrap_or(crate::ffd::BlendMode::TOP4),
            normals: self.normals.unwrap_or_default(),
            prepass: self.prepass,
            full_path: self.full64_path,
            capture: false,
        };
        settings.check()?;
        Ok(settings)
    }
}

/// Rejects an output path that cannot be a PNG before any work is done.
pub fn check_png_path(path: &Path) -> Result<()> {
    let is_png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(Error::Invalid(format!(
            "output `{}` must end in .png",
            path.display()
        )));
    }
    output::ensure_parent(path)
}
