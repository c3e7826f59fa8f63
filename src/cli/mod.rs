//! The command line: argument types (clap derive) and the subcommands they run. This file is
//! the top (`Cli`, `Command` and the dispatch); what several subcommands share sits below them
//! in `args` (sizes, camera, style and blend options) and `session` (the GPU, spinners,
//! stdout), so no subcommand needs this file.
//!
//! Every subcommand returns the library's [`Result`]; `main` prints an error as one `error:`
//! line and exits with code 2. Output files are written atomically (see [`crate::output`]).

mod analyze;
mod animate;
mod args;
mod compare;
mod deform;
mod deform_args;
mod deform_gltf;
mod deform_scene;
mod generate;
mod profile;
mod render;
mod session;
mod view;

use std::path::Path;

use clap::{Args, Parser, Subcommand};

pub use analyze::AnalyzeArgs;
pub use animate::AnimateArgs;
pub use compare::{CompareArgs, FrameRange};
pub use deform_args::{Backend, DeformArgs};
pub use generate::GenerateArgs;
pub use profile::ProfileArgs;
pub use render::RenderArgs;
pub use view::ViewArgs;

pub use args::{
    BlendArgs, CameraArgs, CameraChoice, DEFAULT_SAMPLES, Size, StyleArgs, Triple, check_png_path,
};
pub(crate) use args::{parse_normal_mode, player_overrides};
pub use session::{GpuArgs, Session};
pub(crate) use session::{print_stdout, spinner};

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
