//! A scene played interactively: the [`Player`] driven by the viewer's [`Controls`], one
//! frame at a time, from a window or from a script. The window shell and the headless replay
//! both go through [`LiveSession`], so the same events at the same frames and times give the
//! same frames, byte for byte.
//!
//! A frame: the inputs of the frame are applied in order ([`LiveSession::apply`]), then
//! [`LiveSession::draw`] sets the frame's simulated time (given, or the previous one plus the
//! elapsed time, nothing while paused, one frame interval per single step), pushes the grabs
//! and toggles into the simulation, advances it, and renders. With recording on, every input
//! and each frame's time go into a [`Script`] that replays the session exactly.

mod hud;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DVec3, Vec3};

use crate::ffd::{BlendMode, DeformSettings, NormalMode};
use crate::gpu::Context;
use crate::interact::controls::{self, GRAB_KS};
use crate::interact::{Command, Controls, Input, PickContext, Script, ScriptEvent};
use crate::player::{PlayedFrame, Player, PlayerOverrides};
use crate::render::{FrameTimings, Readback};
use crate::report::metrics::{self, VertexMetrics};
use crate::scene::Scene;
use crate::sim::{Friction, Grab};
use crate::view::{Camera, Style, ViewMode};
use crate::{Error, Result, output};

/// The first grabbed CV is drawn green, the second red (the demo's colours).
pub const GRAB_COLORS: [[f32; 3]; 2] = [[0.1, 0.9, 0.1], [0.95, 0.1, 0.1]];

/// The debug views `V` steps through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiveView {
    /// Toon shading.
    Shaded,
    /// Eye-space normals as colours.
    Normals,
    /// Each vertex coloured by its weight for the most influential CV.
    Influence,
}

/// How long the HUD shows a message ("wrote ...", "blend top8"); a failed reload's error stays
/// until a good reload.
pub const MESSAGE_SECONDS: f64 = 4.0;

const VIEWS: [LiveView; 3] = [LiveView::Shaded, LiveView::Normals, LiveView::Influence];

/// What a live session plays.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// A built-in scene or a scene file.
    pub scene: String,
    /// A model to put in the scene's model's place.
    pub model: Option<PathBuf>,
    /// How that model is fitted into the place.
    pub fit: crate::assets::Fit,
    /// Size, blend and samples instead of the scene's.
    pub overrides: PlayerOverrides,
    /// Where `P` and `J` write their files.
    pub out_dir: PathBuf,
    /// Record every input and frame time.
    pub record: bool,
    /// Start paused (frame 0 shows the scene at rest until `Space` or `N`).
    pub paused: bool,
}

/// One drawn frame.
pub struct LiveFrame {
    /// The frame's image when it was read back (screenshots), else empty.
    pub image: Option<image::RgbaImage>,
    /// Whether the renderer read the image back (its colour image was then copied out).
    pub readback: Readback,
    /// The renderer's timings.
    pub timings: FrameTimings,
    /// The simulation's share.
    pub played: PlayedFrame,
}

/// A scene being played interactively.
pub struct LiveSession {
    player: Player,
    /// The viewer's state.
    pub controls: Controls,
    options: LiveOptions,
    ctx: Arc<Context>,
    playhead: Playhead,
    modes: ModeCycle,
    baseline: SceneBaseline,
    outputs: Outputs,
    quit: bool,
    blue_first: bool,
    scene_file: Option<(PathBuf, Option<std::time::SystemTime>)>,
    /// The last reload's error, shown until a good reload.
    pub reload_error: Option<String>,
}

/// Where the session is in its scene.
#[derive(Debug, Default)]
struct Playhead {
    /// Frames drawn so far.
    frame: u64,
    /// The last frame's simulated time.
    time: f64,
    /// Single steps (`N`) asked for while paused, taken at the next draw.
    steps: u32,
}

/// The blend modes and views `B` and `V` step through, and where each stands.
#[derive(Debug, Default)]
struct ModeCycle {
    blends: Vec<DeformSettings>,
    blend_index: usize,
    view_index: usize,
}

/// The scene's own look, camera and simulation constants, which the toggles return to.
#[derive(Debug)]
struct SceneBaseline {
    style: Style,
    /// The scene's camera at the current size, before the user's orbit (fitting a camera to
    /// the model walks its vertices, so this is made on a new scene or size, not per frame).
    camera: Camera,
    /// The models' centre, which the orbit turns about.
    pivot: Vec3,
    /// Each object's gravity and friction, in the scene's order.
    constants: Vec<(DVec3, Friction)>,
}

/// What the session writes and says: screenshots and lattice files, the recording, and the
/// HUD's last message.
#[derive(Debug, Default)]
struct Outputs {
    screenshot_pending: bool,
    files_written: u32,
    recording: Option<Script>,
    /// The last thing worth telling the user (a file written, a mode changed) and when it was
    /// said: the HUD shows it for [`MESSAGE_SECONDS`].
    message: Option<(String, std::time::Instant)>,
}

impl LiveSession {
    /// Loads the scene and prepares it for playing on `ctx`.
    pub fn new(ctx: &Arc<Context>, options: LiveOptions) -> Result<Self> {
        let scene = Scene::load_with_model(&options.scene, options.model.as_deref(), options.fit)?;
        let scene_file = Path::new(&options.scene)
            .is_file()
            .then(|| PathBuf::from(&options.scene))
            .map(|path| {
                let modified = modified(&path);
                (path, modified)
            });
        let player = Player::new(ctx, scene, options.overrides)?;
        let mut session = Self {
            controls: Controls::new(player.scene.draw_lattice),
            playhead: Playhead::default(),
            modes: ModeCycle::default(),
            baseline: SceneBaseline {
                style: player.style,
                camera: Camera::demo(),
                pivot: Vec3::ZERO,
                constants: Vec::new(),
            },
            outputs: Outputs {
                recording: options.record.then(Script::default),
                ..Outputs::default()
            },
            quit: false,
            blue_first: false,
            scene_file,
            reload_error: None,
            ctx: ctx.clone(),
            options,
            player,
        };
        session.adopt_player();
        session.controls.paused = session.options.paused;
        if let Some(recording) = session.outputs.recording.as_mut() {
            recording.options = recorded_options(&session.options, session.player.size());
        }
        Ok(session)
    }

    /// Takes the new player's blend modes, style and simulation constants as the baseline.
    fn adopt_player(&mut self) {
        let settings = self.player.settings;
        self.modes.blends = blend_cycle(settings, self.player.scene.skeleton.is_some());
        self.modes.blend_index = self
            .modes
            .blends
            .iter()
            .position(|s| *s == settings)
            .unwrap_or(0);
        self.baseline.style = self.player.scene.style;
        self.baseline.constants = self.player.world().map_or_else(Vec::new, |world| {
            world
                .bodies
                .iter()
                .map(|sim| (sim.config.gravity, sim.config.friction))
                .collect()
        });
        self.controls.grabs.clear();
        let positions = self
            .player
            .scene
            .meshes()
            .flat_map(|m| m.positions.iter().copied());
        let bounds = crate::mesh::Bounds::of(positions).unwrap_or(self.player.mesh().bounds());
        self.baseline.pivot = (bounds.min + bounds.max) * 0.5;
        self.fit_camera();
    }

    /// The scene's camera for the current size.
    fn fit_camera(&mut self) {
        let [width, height] = self.player.size();
        self.baseline.camera = self.player.scene.camera(width as f32 / height as f32);
    }

    /// Draws in the window's byte order (see [`Player::set_blue_first`]); kept across reloads.
    pub fn set_blue_first(&mut self, blue_first: bool) -> Result<()> {
        self.blue_first = blue_first;
        self.player.set_blue_first(blue_first)
    }

    /// The player (its scene, settings and frames).
    #[must_use]
    pub fn player(&self) -> &Player {
        &self.player
    }

    /// The number of the next frame to draw (frames count from 0).
    #[must_use]
    pub fn frame(&self) -> u64 {
        self.playhead.frame
    }

    /// Simulated seconds of the last frame drawn.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.playhead.time
    }

    /// Whether the user asked to quit.
    #[must_use]
    pub fn quit_requested(&self) -> bool {
        self.quit
    }

    /// The blend settings in use.
    #[must_use]
    pub fn settings(&self) -> DeformSettings {
        self.player.settings
    }

    /// The debug view in use.
    #[must_use]
    pub fn view(&self) -> LiveView {
        VIEWS[self.modes.view_index]
    }

    /// The recording so far (with recording on).
    #[must_use]
    pub fn recording(&self) -> Option<&Script> {
        self.outputs.recording.as_ref()
    }

    /// Where the picking and the drags need the scene: CVs in window pixels and in the
    /// simulation's space, the view's axes in that space.
    #[must_use]
    pub fn pick_context(&self) -> PickContext {
        let [width, height] = self.player.size();
        let camera = self.player.view().camera;
        let world = self.player.every_cv_world_position();
        let projected = world
            .iter()
            .map(|p| controls::project(&camera, *p, width, height))
            .collect();
        // The simulation works in the lattice's space, which a bone may carry.
        let to_lattice = self.player.lattice_carrier().inverse();
        let [x, y] = controls::view_axes(&camera);
        let pivot_distance = -camera.view.transform_point3(self.baseline.pivot).z;
        let units_per_pixel =
            2.0 * pivot_distance.max(camera.near) * (camera.fov_y_degrees.to_radians() * 0.5).tan()
                / height as f32;
        PickContext {
            projected,
            world: self.player.every_cv_position(),
            view_axes: [
                to_lattice.transform_vector3(x).normalize_or_zero(),
                to_lattice.transform_vector3(y).normalize_or_zero(),
            ],
            units_per_pixel,
        }
    }

    /// Applies one input of the current frame (recorded when recording).
    pub fn apply(&mut self, input: &Input) -> Result<()> {
        if let Some(script) = self.outputs.recording.as_mut() {
            script.push(self.playhead.frame, ScriptEvent::Input(*input));
        }
        // Only presses pick and only moves drag, orbit or pan.
        let context = if matches!(input, Input::Press { .. } | Input::Move { .. }) {
            self.pick_context()
        } else {
            PickContext::default()
        };
        let Some(command) = self.controls.handle(input, &context) else {
            return Ok(());
        };
        match command {
            Command::Step => self.playhead.steps += 1,
            Command::Reset => {
                self.player.reset()?;
                self.playhead.time = 0.0;
                self.say("reset");
            }
            Command::CycleBlend(by) => {
                let count = self.modes.blends.len() as i64;
                self.modes.blend_index =
                    (self.modes.blend_index as i64 + by as i64).rem_euclid(count) as usize;
                self.player.settings = self.modes.blends[self.modes.blend_index];
                self.say(format!("blend {}", self.player.settings.blend));
            }
            Command::CycleView => {
                self.modes.view_index = (self.modes.view_index + 1) % VIEWS.len();
                self.show_view()?;
            }
            Command::Screenshot => self.outputs.screenshot_pending = true,
            Command::WriteLattice => {
                let path = self.next_file("lattice", "json");
                let lattices = self.player.object_lattices_json();
                // Several objects: one file each, named after it.
                let several = lattices.len() > 1;
                for (name, json) in &lattices {
                    let path = if several {
                        path.with_extension(format!("{name}.json"))
                    } else {
                        path.clone()
                    };
                    output::write_bytes(&path, json.as_bytes())?;
                    log::info!("wrote {}", path.display());
                }
                self.say(match lattices.len() {
                    1 => format!("wrote {}", path.display()),
                    n => format!(
                        "wrote {n} lattices, {}",
                        path.with_extension("*.json").display()
                    ),
                });
            }
            Command::Resize(width, height) => {
                if width > 0 && height > 0 {
                    self.player.resize(width, height)?;
                    self.fit_camera();
                }
            }
            Command::Frame => self.frame_model(),
            Command::Quit => self.quit = true,
        }
        Ok(())
    }

    /// Moves the camera, along the scene camera's direction, to frame the model where it is
    /// now: the CVs' bounds, which hold the deformed model (it lies in their convex hull).
    fn frame_model(&mut self) {
        let Some(bounds) = crate::mesh::Bounds::of(self.player.every_cv_world_position()) else {
            return;
        };
        self.fit_camera();
        let [width, height] = self.player.size();
        self.baseline.camera = self
            .baseline
            .camera
            .framing(&bounds, width as f32 / height as f32);
        self.baseline.pivot = bounds.center();
    }

    /// Tells the user `message` on the HUD, for a few seconds.
    fn say(&mut self, message: impl Into<String>) {
        self.outputs.message = Some((message.into(), std::time::Instant::now()));
    }

    fn show_view(&mut self) -> Result<()> {
        match self.view() {
            LiveView::Shaded | LiveView::Normals => {
                self.player.set_colors(None)?;
                // "influence of CV 48" is over with the influence view.
                self.outputs.message = None;
            }
            LiveView::Influence => {
                let cv = self.player.show_influence(None)?;
                let message = format!("influence of {}", self.player.describe_cv(cv));
                self.say(message);
            }
        }
        Ok(())
    }

    fn next_file(&mut self, stem: &str, extension: &str) -> PathBuf {
        self.outputs.files_written += 1;
        self.options.out_dir.join(format!(
            "crusher-{stem}-{:04}-{:02}.{extension}",
            self.playhead.frame, self.outputs.files_written
        ))
    }

    /// Draws the current frame at simulated time `time` when given (a script's or a
    /// recording's), else `elapsed` seconds after the last frame (one frame interval when
    /// `None`); reads it back when `readback` asks or a screenshot is due.
    pub fn draw(
        &mut self,
        time: Option<f64>,
        elapsed: Option<f64>,
        readback: Readback,
    ) -> Result<LiveFrame> {
        let interval = 1.0 / self.player.scene.fps;
        let t = match time {
            Some(t) => t,
            None if self.playhead.frame == 0 => 0.0,
            None => {
                let running = if self.controls.paused {
                    0.0
                } else {
                    elapsed.unwrap_or(interval)
                };
                self.playhead.time + running + self.playhead.steps as f64 * interval
            }
        };
        self.playhead.steps = 0;
        if let Some(script) = self.outputs.recording.as_mut() {
            script.push(self.playhead.frame, ScriptEvent::Time(t));
        }
        self.push_controls()?;
        let played = self.player.advance_live(t)?;
        self.playhead.time = t;
        let camera = self.camera();
        self.player.set_camera(camera);
        let readback = if self.outputs.screenshot_pending {
            Readback::Image
        } else {
            readback
        };
        let output = self.player.render(readback)?;
        let image = (readback == Readback::Image).then_some(output.image);
        if self.outputs.screenshot_pending
            && let Some(image) = &image
        {
            self.outputs.screenshot_pending = false;
            let path = self.next_file("screenshot", "png");
            output::write_png(&path, image)?;
            self.say(format!("wrote {}", path.display()));
            log::info!("wrote {}", path.display());
        }
        self.playhead.frame += 1;
        Ok(LiveFrame {
            image,
            readback,
            timings: output.timings,
            played,
        })
    }

    /// Draws the last frame again, read back (nothing moves: the same image as the last
    /// frame drawn, for `--screenshot` when a window closes).
    pub fn redraw_last(&mut self) -> Result<image::RgbaImage> {
        Ok(self.player.render(Readback::Image)?.image)
    }

    /// The scene's camera at the current size, moved by the user's orbit.
    fn camera(&self) -> Camera {
        self.controls
            .orbit
            .apply(&self.baseline.camera, self.baseline.pivot)
    }

    /// Grabs, gravity, friction, lattice, outlines and view into the player and simulation.
    fn push_controls(&mut self) -> Result<()> {
        let controls = &self.controls;
        let ks = controls.grab_ks(GRAB_KS);
        // Each object's grabs, by its own CV numbers.
        let mut grabs: Vec<Vec<Grab>> = vec![Vec::new(); self.player.object_count()];
        for g in &controls.grabs {
            if let Some(owner) = self.player.cv_object(g.cv) {
                grabs[owner.object].push(Grab {
                    cv: owner.cv,
                    target: g.target,
                    ks,
                });
            }
        }
        let highlights = controls
            .grabs
            .iter()
            .zip(GRAB_COLORS)
            .map(|(g, color)| (g.cv, color, g.target))
            .collect();
        self.player.scene.draw_lattice = controls.show_lattice;
        self.player.style.outline_width_px = if controls.outlines {
            self.baseline.style.outline_width_px
        } else {
            0.0
        };
        self.player.style.view_mode = match self.view() {
            LiveView::Shaded => ViewMode::Toon,
            LiveView::Normals => ViewMode::Normals,
            LiveView::Influence => ViewMode::Color,
        };
        self.player.set_highlights(highlights);
        let (gravity_on, friction_on) = (controls.gravity, controls.friction);
        if let Some(world) = self.player.world_mut() {
            for ((sim, grabs), &(gravity, friction)) in world
                .bodies
                .iter_mut()
                .zip(&grabs)
                .zip(&self.baseline.constants)
            {
                sim.set_grabs(grabs)?;
                sim.config.gravity = if gravity_on { gravity } else { DVec3::ZERO };
                sim.config.friction = if friction_on {
                    friction
                } else {
                    Friction::None
                };
            }
        }
        Ok(())
    }

    /// Applies `script`'s events of the frame about to be drawn, in file order, and returns the
    /// frame's scripted simulated time where it gives one: the one reading of a script, for
    /// the window and headless replays alike.
    pub fn apply_script(&mut self, script: &Script) -> Result<Option<f64>> {
        let mut time = None;
        for event in script.at(self.playhead.frame) {
            match event {
                ScriptEvent::Input(input) => self.apply(input)?,
                ScriptEvent::Time(t) => time = Some(*t),
            }
        }
        Ok(time)
    }

    /// The vertex error of the current mode against the exact FFD, computed on the CPU
    /// (what the GPU draws, `Player::cpu_surface`): `crusher compare`'s numbers
    /// (`report::metrics::vertex_metrics`, fractions of the lattice box's diagonal).
    pub fn vertex_error(&self) -> Result<VertexMetrics> {
        let settings = DeformSettings {
            capture: false,
            ..self.player.settings
        };
        let mode = self.player.cpu_surface(&settings)?;
        let exact = self.player.exact_surface()?;
        let diagonal = self.player.scene.lattice.diagonal();
        Ok(metrics::vertex_metrics(&mode, &exact, diagonal).1)
    }

    /// Reloads the scene if its file changed on disk since the last look. A bad edit keeps
    /// the running scene and sets [`LiveSession::reload_error`]; returns whether it reloaded.
    pub fn reload_if_changed(&mut self) -> bool {
        let Some((path, seen)) = self.scene_file.clone() else {
            return false;
        };
        let now = modified(&path);
        if now == seen {
            return false;
        }
        self.scene_file = Some((path.clone(), now));
        let reloaded = Scene::load_with_model(
            &self.options.scene,
            self.options.model.as_deref(),
            self.options.fit,
        )
        .and_then(|scene| {
            let overrides = PlayerOverrides {
                size: Some(self.player.size()),
                ..self.options.overrides
            };
            Player::new(&self.ctx, scene, overrides)
        });
        match reloaded {
            Ok(mut player) => {
                if let Err(e) = player.set_blue_first(self.blue_first) {
                    self.reload_error = Some(e.to_string());
                    return false;
                }
                self.player = player;
                self.adopt_player();
                self.playhead.time = 0.0;
                self.reload_error = None;
                self.say(format!("reloaded {}", path.display()));
                log::info!("reloaded {}", path.display());
                if let Err(e) = self.show_view() {
                    self.reload_error = Some(e.to_string());
                }
                true
            }
            Err(e) => {
                log::warn!("reloading {}: {e}", path.display());
                self.reload_error = Some(e.to_string());
                false
            }
        }
    }
}

/// The options a recording carries, so that it replays alone: the scene, the model, the size
/// the session started at, the blend options given and whether it started paused.
fn recorded_options(options: &LiveOptions, size: [u32; 2]) -> Vec<crate::interact::RecordedOption> {
    let mut recorded = vec![
        ("--scene", options.scene.clone()),
        ("--size", format!("{}x{}", size[0], size[1])),
    ];
    if let Some(model) = &options.model {
        recorded.push(("--model", model.display().to_string()));
        if options.fit == crate::assets::Fit::Rotate {
            recorded.push(("--fit", "rotate".to_string()));
        }
    }
    if let Some(settings) = options.overrides.settings {
        recorded.push(("--blend", settings.blend.to_string()));
        recorded.push(("--normals", settings.normals.name().to_string()));
        if settings.prepass {
            recorded.push(("--prepass", String::new()));
        }
        recorded.push(("--full64-path", settings.full_path.to_string()));
    }
    if options.paused {
        recorded.push(("--paused", String::new()));
    }
    recorded
        .into_iter()
        .map(|(name, value)| crate::interact::RecordedOption {
            name: name.to_string(),
            value,
            line: 0,
        })
        .collect()
}

/// The blend modes `B` steps through: every mode the scene allows, from `settings` (its
/// normals kept where the mode can compute them).
fn blend_cycle(settings: DeformSettings, skinned: bool) -> Vec<DeformSettings> {
    let mut cycle: Vec<DeformSettings> = BlendMode::viewer_cycle(skinned)
        .into_iter()
        .map(|blend| {
            let mut candidate = DeformSettings { blend, ..settings };
            if candidate.check().is_err() {
                candidate.normals = NormalMode::Rest;
            }
            candidate
        })
        .filter(|s| s.check().is_ok())
        .collect();
    match cycle.iter().position(|s| s.blend == settings.blend) {
        Some(i) => cycle[i] = settings,
        None => cycle.insert(0, settings),
    }
    cycle
}

fn modified(path: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Replays `script` headless for `frames` frames (default: through its last event) and
/// returns the last frame's image.
pub fn replay(
    ctx: &Arc<Context>,
    options: LiveOptions,
    script: &Script,
    frames: Option<u64>,
) -> Result<(LiveSession, image::RgbaImage)> {
    let mut session = LiveSession::new(ctx, options)?;
    let count = frames.unwrap_or(script.last_frame() + 1);
    if count == 0 {
        return Err(Error::Invalid(
            "--exit-after 0: draw at least one frame".into(),
        ));
    }
    let mut last = None;
    for frame in 0..count {
        let time = session.apply_script(script)?;
        let is_last = frame + 1 == count || session.quit_requested();
        let readback = if is_last {
            Readback::Image
        } else {
            Readback::Skip
        };
        let drawn = session.draw(time, None, readback)?;
        if is_last {
            last = drawn.image;
            break;
        }
    }
    let image = last.ok_or_else(|| Error::Invalid("the replay drew no frame".into()))?;
    Ok((session, image))
}
