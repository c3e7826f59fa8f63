//! `crusher view`: the scene live in a window (feature `view`), or a script replayed headless.

use std::path::PathBuf;

use clap::Args;

use super::args::{BlendArgs, Size};
use super::session::Session;
use crate::interact::Script;
use crate::live::LiveOptions;
use crate::scene;
use crate::{Error, Result, output};

/// `crusher view`.
#[derive(Debug, Clone, Args)]
pub struct ViewArgs {
    /// A built-in scene (see `crusher scenes`) or a scene file (reloaded when it changes);
    /// default meteor-storm, or a --script recording's own.
    #[arg(long)]
    pub scene: Option<String>,
    /// Replace the scene's model with this OBJ (or built-in), scaled and moved into its place.
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// How --model goes into the scene's place: place (scaled and moved) or rotate (turned
    /// first, so its longest extent lies along the place's longest).
    #[arg(long, value_name = "HOW", requires = "model")]
    pub fit: Option<crate::assets::Fit>,
    /// Window size (default: the scene's).
    #[arg(long)]
    pub size: Option<Size>,
    /// Blend options (default: the scene's own; `B` cycles through the modes).
    #[command(flatten)]
    pub blend: BlendArgs,
    /// At most this many frames per second (default: as fast as it goes).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub fps_cap: Option<f64>,
    /// Pace frames by the display (FIFO presents).
    #[arg(long)]
    pub vsync: bool,
    /// Replay these frame-numbered input events (the format `--record` writes). A recording
    /// carries the scene, model, size and blend options it was made with; an option given here
    /// that differs from the recording's wins, with a warning.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// Write every input event and each frame's simulated time to this script.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Quit after this many frames.
    #[arg(long, value_name = "N")]
    pub exit_after: Option<u64>,
    /// Write the last frame (without the HUD) to this PNG when the view ends.
    #[arg(long, value_name = "PATH")]
    pub screenshot: Option<PathBuf>,
    /// No window: replay --script offscreen (through its last event, or --exit-after frames).
    #[arg(long)]
    pub headless: bool,
    /// Start paused: the scene at rest until `Space` (run) or `N` (one step).
    #[arg(long)]
    pub paused: bool,
    /// No HUD in the window.
    #[arg(long)]
    pub no_hud: bool,
    /// Where `P` (screenshots) and `J` (lattice JSON) write.
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub out: PathBuf,
}

/// Runs `crusher view`.
pub fn run(session: &Session, args: &ViewArgs, quiet: bool) -> Result<()> {
    // Everything the command line says is checked before a device or window opens.
    let script = args.script.as_deref().map(Script::load).transpose()?;
    let merged;
    let args = match (&script, &args.script) {
        (Some(script), Some(path)) => {
            merged = with_recorded_options(args, script, path)?;
            &merged
        }
        _ => args,
    };
    if args.exit_after == Some(0) {
        return Err(Error::Invalid(
            "--exit-after 0: draw at least one frame".into(),
        ));
    }
    if let Some(cap) = args.fps_cap
        && !(cap.is_finite() && cap >= 0.0)
    {
        return Err(Error::Invalid(format!(
            "--fps-cap {cap}: use a rate of 0 (no cap) or more"
        )));
    }
    if !args.out.is_dir() {
        return Err(Error::Invalid(format!(
            "--out {}: not a directory",
            args.out.display()
        )));
    }
    let overrides = super::player_overrides(args.size, &args.blend)?;
    let live = LiveOptions {
        scene: args
            .scene
            .clone()
            .unwrap_or_else(|| scene::DEFAULT_SCENE.to_string()),
        model: args.model.clone(),
        fit: args.fit.unwrap_or_default(),
        overrides,
        out_dir: args.out.clone(),
        record: args.record.is_some(),
        paused: args.paused,
    };
    if args.headless {
        let Some(script) = script.as_ref().or(args.exit_after.map(|_| &EMPTY)) else {
            return Err(Error::Invalid(
                "--headless replays a --script (or draws --exit-after N frames)".into(),
            ));
        };
        let ctx = session.context()?;
        let progress = super::spinner(quiet, "replaying headless".to_string());
        let (session, image) = crate::live::replay(ctx, live, script, args.exit_after)?;
        progress.finish_and_clear();
        finish(args, Some(&image), session.recording())?;
        log::info!(
            "replayed {} frames of {} headless (simulated {:.3} s)",
            session.frame(),
            session.player().scene.name,
            session.time()
        );
        return Ok(());
    }
    run_window(session, args, live, script)
}

static EMPTY: Script = Script {
    options: Vec::new(),
    events: Vec::new(),
};

/// `args` with the options `script` (read from `path`) was recorded with, where the command
/// line does not give them; one it gives differently wins, with a warning.
fn with_recorded_options(
    args: &ViewArgs,
    script: &Script,
    path: &std::path::Path,
) -> Result<ViewArgs> {
    let mut merged = args.clone();
    for option in &script.options {
        let bad = |reason: String| Error::parse(path, option.line, reason);
        let value = option.value.as_str();
        // What the command line gave, as text, and whether the recording's differs.
        let given: Option<String> = match option.name.as_str() {
            "--scene" => args.scene.clone(),
            "--model" => args.model.as_ref().map(|m| m.display().to_string()),
            "--fit" => args.fit.map(|f| f.to_string()),
            "--size" => args.size.map(|s| format!("{}x{}", s.width, s.height)),
            "--blend" => args.blend.blend.map(|b| b.to_string()),
            "--normals" => args.blend.normals.map(|n| n.name().to_string()),
            "--full64-path" => (args.blend.full64_path != crate::ffd::FullPath::Auto)
                .then(|| args.blend.full64_path.to_string()),
            "--prepass" => args.blend.prepass.then(String::new),
            "--paused" => args.paused.then(String::new),
            other => {
                return Err(bad(format!(
                    "`{other}` is not an option a recording carries"
                )));
            }
        };
        match given {
            Some(given) if given != value => log::warn!(
                "{}:{}: recorded with {} {value}; replaying with {} {given} as the command line says",
                path.display(),
                option.line,
                option.name,
                option.name
            ),
            Some(_) => {}
            None => match option.name.as_str() {
                "--scene" => merged.scene = Some(value.to_string()),
                "--model" => merged.model = Some(PathBuf::from(value)),
                "--fit" => merged.fit = Some(value.parse().map_err(bad)?),
                "--size" => merged.size = Some(value.parse::<Size>().map_err(bad)?),
                "--blend" => {
                    merged.blend.blend =
                        Some(value.parse().map_err(|e: Error| bad(e.to_string()))?);
                }
                "--normals" => {
                    merged.blend.normals = Some(super::parse_normal_mode(value).map_err(bad)?);
                }
                "--full64-path" => {
                    merged.blend.full64_path =
                        value.parse().map_err(|e: Error| bad(e.to_string()))?;
                }
                "--prepass" => merged.blend.prepass = true,
                _ => merged.paused = true,
            },
        }
    }
    Ok(merged)
}

/// Writes the screenshot and the recording.
fn finish(
    args: &ViewArgs,
    image: Option<&image::RgbaImage>,
    recording: Option<&Script>,
) -> Result<()> {
    if let Some(path) = &args.screenshot {
        let image = image.ok_or_else(|| {
            Error::Invalid("no frame was drawn, so there is no screenshot".into())
        })?;
        output::write_png(path, image)?;
    }
    if let (Some(path), Some(script)) = (&args.record, recording) {
        output::write_bytes(path, script.to_text().as_bytes())?;
    }
    Ok(())
}

#[cfg(feature = "view")]
fn run_window(
    session: &Session,
    args: &ViewArgs,
    live: LiveOptions,
    script: Option<Script>,
) -> Result<()> {
    // The scene is checked before a window opens, so a bad scene fails the same with or
    // without a display.
    scene::Scene::load_with_model(&live.scene, live.model.as_deref(), live.fit)?;
    let (event_loop, extensions) = crate::window::open_display()?;
    let ctx = session.context_with_window(extensions)?;
    let options = crate::window::WindowOptions {
        live,
        fps_cap: args.fps_cap.unwrap_or(0.0),
        vsync: args.vsync,
        script,
        exit_after: args.exit_after,
        hud: !args.no_hud,
    };
    let summary = crate::window::run(event_loop, ctx, options)?;
    finish(
        args,
        summary.last_image.as_ref(),
        summary.recording.as_ref(),
    )?;
    let report = ctx.validation_report();
    let fps = if summary.median_frame_ms > 0.0 {
        1000.0 / summary.median_frame_ms
    } else {
        0.0
    };
    println!(
        "view: {} frames in {:.2} s, median frame {:.3} ms ({fps:.0} fps), {} swapchain rebuilds, validation {} errors {} warnings",
        summary.frames,
        summary.seconds,
        summary.median_frame_ms,
        summary.recreations,
        report.errors.load(std::sync::atomic::Ordering::SeqCst),
        report.warnings.load(std::sync::atomic::Ordering::SeqCst),
    );
    Ok(())
}

#[cfg(not(feature = "view"))]
fn run_window(
    _session: &Session,
    _args: &ViewArgs,
    _live: LiveOptions,
    _script: Option<Script>,
) -> Result<()> {
    Err(Error::Invalid(
        "this crusher was built without the `view` feature, so it has no window; replay with --headless".into(),
    ))
}
