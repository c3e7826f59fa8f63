//! The `crusher view` window (feature `view`): a winit event loop around a [`LiveSession`],
//! on X11 or Wayland as winit picks (Wayland where `WAYLAND_DISPLAY` is set).
//! Window events become the viewer's [`Input`]s, each frame is drawn offscreen by the same
//! renderer as every headless command and presented through the GPU layer's swapchain, with the HUD
//! copied over its corner.
//!
//! Ownership: the event loop's state holds the swapchain before the window, so the surface is
//! destroyed while its window still exists; the live session (and its GPU resources) drops
//! after both, and the context last.
//!
//! Presenting follows drawing: showing frame k while the device draws frame k+1 was measured
//! slower on a 2-core machine (docs/PERFORMANCE.md), where lavapipe's threads and the X
//! server already share the cores.
//!
//! Frames: events that arrive between two redraws are queued in order and applied at the
//! start of the next frame (a click's press and release may land in one frame; both apply).
//! The simulated time follows the wall clock (at most 0.1 s per frame), or the script's
//! recorded times when replaying.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

use crate::gpu::Context;
use crate::gpu::swapchain::{HudBox, Pacing, Presented, Swapchain};
use crate::interact::hud::{Hud, HudImage};
use crate::interact::{Button, Input, Key, Script};
use crate::live::{LiveOptions, LiveSession};
use crate::render::Readback;
use crate::report::metrics::VertexMetrics;
use crate::{Error, Result};

/// The longest simulated step one frame takes, however long the frame took.
const MAX_FRAME_SECONDS: f64 = 0.1;
/// How often the HUD text and the vertex error are recomputed.
const HUD_REFRESH: Duration = Duration::from_millis(250);
/// How often the scene file's modification time is looked at (live reload).
const RELOAD_POLL: Duration = Duration::from_millis(500);

/// How the window runs.
#[derive(Debug, Clone)]
pub struct WindowOptions {
    /// What to play.
    pub live: LiveOptions,
    /// At most this many frames per second (0: as fast as it goes).
    pub fps_cap: f64,
    /// Pace presents by the display (FIFO).
    pub vsync: bool,
    /// Events to replay at their frames, besides the window's own.
    pub script: Option<Script>,
    /// Quit after this many frames.
    pub exit_after: Option<u64>,
    /// Draw the HUD.
    pub hud: bool,
}

/// What a window session did.
pub struct WindowSummary {
    /// Frames drawn.
    pub frames: u64,
    /// Wall seconds from the first frame to the last.
    pub seconds: f64,
    /// Swapchain rebuilds after the first.
    pub recreations: u32,
    /// The last frame, read back (`None` when the window closed before a frame).
    pub last_image: Option<image::RgbaImage>,
    /// The recording, when asked for.
    pub recording: Option<Script>,
    /// Median frame time over the run, in ms (within 1%: see `MedianMs`).
    pub median_frame_ms: f64,
}

/// The instance extensions a window on this display needs, and the event loop. Fails with
/// [`Error::NoDisplay`] where there is no display.
pub fn open_display() -> Result<(EventLoop<()>, Vec<&'static std::ffi::CStr>)> {
    let unset = |name: &str| std::env::var_os(name).is_none_or(|d| d.is_empty());
    if unset("DISPLAY") && unset("WAYLAND_DISPLAY") {
        return Err(Error::NoDisplay(
            "DISPLAY is not set (nor WAYLAND_DISPLAY): run under X or Wayland (for example `xvfb-run -a -s '-screen 0 1024x768x24' crusher view ...`), or replay with --headless".into(),
        ));
    }
    let event_loop = EventLoop::new().map_err(|e| Error::NoDisplay(e.to_string()))?;
    let display = event_loop
        .display_handle()
        .map_err(|e| Error::NoDisplay(e.to_string()))?;
    let names = ash_window::enumerate_required_extensions(display.as_raw()).map_err(Error::vk(
        "vkEnumerateInstanceExtensionProperties (surface)",
    ))?;
    let extensions = names
        .iter()
        // SAFETY: ash-window returns pointers to its static, NUL-terminated extension names.
        .map(|&p| unsafe { std::ffi::CStr::from_ptr(p) })
        .collect();
    Ok((event_loop, extensions))
}

/// Runs the window until it is closed, `Q`/`Escape`, or `exit_after` frames.
pub fn run(
    event_loop: EventLoop<()>,
    ctx: &Arc<Context>,
    options: WindowOptions,
) -> Result<WindowSummary> {
    let live = LiveSession::new(ctx, options.live.clone())?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = WindowApp {
        swapchain: None,
        window: None,
        swapchain_stale: false,
        size: PhysicalSize::new(0, 0),
        input: InputState::default(),
        hud: Hud::new()?,
        hud_image: None,
        clocks: Clocks::default(),
        stats: FrameStats::new()?,
        last_image: None,
        failure: None,
        options,
        live,
        ctx: ctx.clone(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::NoDisplay(e.to_string()))?;
    if let Some(e) = app.failure.take() {
        return Err(e);
    }
    let recreations = app.swapchain.as_ref().map_or(0, Swapchain::recreations);
    // The surface goes before its window.
    app.swapchain = None;
    app.window = None;
    let last_image = match app.last_image.take() {
        Some(image) => Some(image),
        None if app.live.frame() > 0 => Some(app.live.redraw_last()?),
        None => None,
    };
    let seconds = match (app.clocks.first_frame_at, app.clocks.last_frame_at) {
        (Some(first), Some(last)) => (last - first).as_secs_f64(),
        _ => 0.0,
    };
    log::debug!(
        "median ms per frame: draw {:.3}, staging the copy {:.3}, present {:.3}",
        app.stats.draw_ms.median(),
        app.stats.stage_ms.median(),
        app.stats.present_ms.median()
    );
    Ok(WindowSummary {
        frames: app.live.frame(),
        seconds,
        recreations,
        last_image,
        recording: app.live.recording().cloned(),
        median_frame_ms: app.stats.all_frame_ms.median(),
    })
}

/// The median of millisecond times, kept in constant memory however long the window runs (a
/// viewer left open for a day must not grow): a histogram of microseconds to 1 minute with two
/// significant digits, so the median is within 1% of the exact one.
struct MedianMs(hdrhistogram::Histogram<u64>);

impl MedianMs {
    fn new() -> Result<Self> {
        hdrhistogram::Histogram::new_with_bounds(1, 60_000_000, 2)
            .map(Self)
            .map_err(|e| Error::Invalid(format!("frame-time histogram: {e}")))
    }

    /// Counts one time; past a minute counts as a minute.
    fn push(&mut self, ms: f64) {
        self.0.saturating_record((ms * 1e3).round().max(1.0) as u64);
    }

    /// 0 before the first time.
    fn median(&self) -> f64 {
        if self.0.is_empty() {
            return 0.0;
        }
        self.0.value_at_quantile(0.5) as f64 / 1e3
    }
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(0.0)
}

/// The keyboard and pointer as the window last reported them, and the inputs not yet applied.
#[derive(Default)]
struct InputState {
    pending: Vec<Input>,
    shift: bool,
    /// Whether the window has the keyboard focus (winit's `Focused`).
    focused: bool,
}

/// When things last happened: the clocks the event loop paces and refreshes by.
#[derive(Default)]
struct Clocks {
    hud_refreshed: Option<Instant>,
    last_frame_at: Option<Instant>,
    /// When the previous frame's draw began: the simulation advances by the wall time from
    /// one draw's start to the next, drawing and presenting included (measured from the end
    /// of the previous present it froze whenever frames took longer than the cap's interval).
    last_draw_at: Option<Instant>,
    /// When the frame cap let the current frame start.
    frame_started_at: Option<Instant>,
    first_frame_at: Option<Instant>,
    title_refreshed: Option<Instant>,
    reload_checked: Option<Instant>,
}

/// What the window measures of its frames, for the HUD, the title and the summary.
struct FrameStats {
    /// (when, ms) of the frames of the last second.
    frame_times: VecDeque<(Instant, f64)>,
    all_frame_ms: MedianMs,
    /// Per frame: ms drawing (simulation and render), ms staging the copy into the swapchain
    /// image, ms presenting.
    draw_ms: MedianMs,
    present_ms: MedianMs,
    stage_ms: MedianMs,
    sim_ms: f64,
    vertex_error: Option<VertexMetrics>,
}

impl FrameStats {
    fn new() -> Result<Self> {
        Ok(Self {
            frame_times: VecDeque::new(),
            all_frame_ms: MedianMs::new()?,
            draw_ms: MedianMs::new()?,
            present_ms: MedianMs::new()?,
            stage_ms: MedianMs::new()?,
            sim_ms: 0.0,
            vertex_error: None,
        })
    }
}

/// The event loop's state. Field order is drop order: swapchain, window, session.
struct WindowApp {
    swapchain: Option<Swapchain>,
    window: Option<Window>,
    swapchain_stale: bool,
    /// The window's drawable size, as the last resize event gave it.
    size: PhysicalSize<u32>,
    input: InputState,
    hud: Hud,
    hud_image: Option<HudImage>,
    clocks: Clocks,
    stats: FrameStats,
    last_image: Option<image::RgbaImage>,
    failure: Option<Error>,
    options: WindowOptions,
    live: LiveSession,
    ctx: Arc<Context>,
}

impl WindowApp {
    fn fail(&mut self, event_loop: &ActiveEventLoop, error: Error) {
        if self.failure.is_none() {
            self.failure = Some(error);
        }
        event_loop.exit();
    }

    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let [width, height] = self.live.player().size();
        let attributes = Window::default_attributes()
            .with_title(format!("crusher: {}", self.live.player().scene.name))
            .with_inner_size(PhysicalSize::new(width, height));
        let window = event_loop
            .create_window(attributes)
            .map_err(|e| Error::NoDisplay(format!("cannot open a window: {e}")))?;
        let display = window
            .display_handle()
            .map_err(|e| Error::NoDisplay(e.to_string()))?
            .as_raw();
        let handle = window
            .window_handle()
            .map_err(|e| Error::NoDisplay(e.to_string()))?
            .as_raw();
        let pacing = if self.options.vsync {
            Pacing::Vsync
        } else {
            Pacing::Uncapped
        };
        // The renderer draws in either byte order (`set_blue_first` below): blue first preferred,
        // as X servers and compositors offer it.
        let sources = [
            crate::render::target::BLUE_FIRST_FORMAT,
            crate::render::target::COLOR_FORMAT,
        ];
        let swapchain = Swapchain::new(
            &self.ctx,
            display,
            handle,
            [width, height],
            pacing,
            &sources,
        )?;
        log::info!(
            "window {width}x{height} on {}: {}",
            self.ctx.info.name,
            swapchain.describe()
        );
        // Frames drawn in the window's byte order present with a plain copy.
        self.live.set_blue_first(swapchain.is_bgra())?;
        self.swapchain = Some(swapchain);
        self.size = window.inner_size();
        self.window = Some(window);
        Ok(())
    }

    /// Applies the frame's events, draws, presents; returns whether the session ends.
    fn frame(&mut self) -> Result<bool> {
        let Some(window) = &self.window else {
            return Ok(false);
        };
        // A window manager focuses a new window; a bare X server (Xvfb in CI, a kiosk) has
        // none, and keys would go nowhere. A few frames in (the window is mapped by then)
        // a window still without focus takes it.
        if !self.input.focused && self.live.frame() == FOCUS_AFTER_FRAMES {
            take_x11_focus(window);
        }
        if self
            .clocks
            .reload_checked
            .is_none_or(|at| at.elapsed() >= RELOAD_POLL)
        {
            self.clocks.reload_checked = Some(Instant::now());
            // A bad edit keeps the running scene; its error shows in the HUD and the log.
            if self.live.reload_if_changed() || self.live.reload_error.is_some() {
                self.clocks.hud_refreshed = None;
            }
        }
        // From the resize events, not `inner_size()`: asking the X server for the geometry of
        // a window destroyed under us panics inside winit 0.30.
        let size = self.size;
        let frame = self.live.frame();
        let time = match &self.options.script {
            Some(script) => self.live.apply_script(script)?,
            None => None,
        };
        let had_input = !self.input.pending.is_empty();
        for input in std::mem::take(&mut self.input.pending) {
            self.live.apply(&input)?;
        }
        if size.width == 0 || size.height == 0 {
            // Minimised: nothing to draw into; the clock keeps going.
            return Ok(self.live.quit_requested());
        }
        let now = Instant::now();
        let elapsed = self
            .clocks
            .last_draw_at
            .map(|at| (now - at).as_secs_f64().min(MAX_FRAME_SECONDS));
        self.clocks.last_draw_at = Some(now);
        let last =
            self.live.quit_requested() || self.options.exit_after.is_some_and(|n| frame + 1 >= n);
        let draw_started = Instant::now();
        let readback = if last {
            Readback::Image
        } else {
            Readback::Skip
        };
        let drawn = self.live.draw(time, elapsed, readback)?;
        let draw_ms = draw_started.elapsed().as_secs_f64() * 1e3;
        self.stats.sim_ms = (drawn.played.simulate + drawn.played.contacts).as_secs_f64() * 1e3;
        if last {
            self.last_image = drawn.image;
        }
        self.refresh_hud(had_input)?;
        let Some(swapchain) = self.swapchain.as_mut() else {
            return Ok(last);
        };
        if self.swapchain_stale {
            swapchain.recreate([size.width, size.height])?;
            self.swapchain_stale = false;
        }
        let (image, access) = self.live.player().renderer().finished_image(drawn.readback);
        let hud = self.hud_image.as_ref().map(|h| HudBox {
            pixels: &h.pixels,
            width: h.width,
            height: h.height,
        });
        let stage_started = Instant::now();
        let mut presented = swapchain.stage(image, access, hud, [size.width, size.height])?;
        let show_started = Instant::now();
        if presented == Presented::Shown {
            presented = swapchain.show()?;
        }
        if presented == Presented::SurfaceLost {
            // The window was destroyed under us: the session ends as if it were closed.
            log::info!("the window's surface is gone; ending the view");
            return Ok(true);
        }
        self.stats
            .stage_ms
            .push((show_started - stage_started).as_secs_f64() * 1e3);
        self.stats
            .present_ms
            .push(show_started.elapsed().as_secs_f64() * 1e3);
        let done = Instant::now();
        self.stats.draw_ms.push(draw_ms);
        if let Some(at) = self.clocks.last_frame_at {
            let ms = (done - at).as_secs_f64() * 1e3;
            self.stats.frame_times.push_back((done, ms));
            self.stats.all_frame_ms.push(ms);
        }
        while self
            .stats
            .frame_times
            .front()
            .is_some_and(|(at, _)| done - *at > Duration::from_secs(1))
        {
            self.stats.frame_times.pop_front();
        }
        self.clocks.first_frame_at.get_or_insert(done);
        self.clocks.last_frame_at = Some(done);
        Ok(last)
    }

    fn median_frame_ms(&self) -> f64 {
        median(self.stats.frame_times.iter().map(|(_, ms)| *ms).collect())
    }

    fn refresh_hud(&mut self, forced: bool) -> Result<()> {
        let now = Instant::now();
        let due = self
            .clocks
            .hud_refreshed
            .is_none_or(|at| now - at >= HUD_REFRESH);
        if !(due || forced) {
            return Ok(());
        }
        self.clocks.hud_refreshed = Some(now);
        let frame_ms = self.median_frame_ms();
        if self
            .clocks
            .title_refreshed
            .is_none_or(|at| now - at >= Duration::from_millis(500))
            && let Some(window) = &self.window
        {
            self.clocks.title_refreshed = Some(now);
            let fps = if frame_ms > 0.0 {
                1000.0 / frame_ms
            } else {
                0.0
            };
            window.set_title(&format!(
                "crusher: {} | {} | {frame_ms:.2} ms {fps:.0} fps",
                self.live.player().scene.name,
                self.live.settings().blend
            ));
        }
        if !self.options.hud {
            self.hud_image = None;
            return Ok(());
        }
        self.stats.vertex_error = if self.live.controls.show_error {
            Some(self.live.vertex_error()?)
        } else {
            None
        };
        let lines = self.live.hud_lines(
            frame_ms,
            self.stats.sim_ms,
            self.stats.vertex_error.as_ref(),
        );
        let bgra = self.swapchain.as_ref().is_none_or(Swapchain::is_bgra);
        let width = self.live.player().size()[0];
        self.hud_image = Some(self.hud.draw(&lines, width, bgra));
        Ok(())
    }

    fn queue(&mut self, input: Input) {
        self.input.pending.push(input);
    }
}

impl ApplicationHandler for WindowApp {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none()
            && self.failure.is_none()
            && let Err(e) = self.open(event_loop)
        {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if self.failure.is_some() {
            // winit keeps delivering events after a failed start: ignore them.
            return;
        }
        match event {
            WindowEvent::CloseRequested | WindowEvent::Destroyed => event_loop.exit(),
            WindowEvent::Resized(size) => {
                self.size = size;
                self.swapchain_stale = true;
                self.queue(Input::Resize {
                    width: size.width,
                    height: size.height,
                });
            }
            WindowEvent::Focused(focused) => self.input.focused = focused,
            WindowEvent::ModifiersChanged(modifiers) => {
                self.input.shift = modifiers.state().shift_key();
            }
            WindowEvent::CursorMoved { position, .. } => self.queue(Input::Move {
                x: position.x as f32,
                y: position.y as f32,
            }),
            WindowEvent::MouseInput { state, button, .. } => {
                let button = match button {
                    MouseButton::Left => Button::Left,
                    MouseButton::Right => Button::Right,
                    MouseButton::Middle => Button::Middle,
                    _ => return,
                };
                let shift = self.input.shift;
                self.queue(match state {
                    ElementState::Pressed => Input::Press { button, shift },
                    ElementState::Released => Input::Release { button, shift },
                });
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
                };
                if lines != 0.0 {
                    self.queue(Input::Wheel { lines });
                }
            }
            WindowEvent::KeyboardInput { event, .. } => {
                if event.state == ElementState::Pressed
                    && !event.repeat
                    && let PhysicalKey::Code(code) = event.physical_key
                    && let Some(key) = key_of(code)
                {
                    let shift = self.input.shift;
                    self.queue(Input::Key { key, shift });
                }
            }
            WindowEvent::RedrawRequested => {
                self.pace();
                match self.frame() {
                    Ok(true) => event_loop.exit(),
                    Ok(false) => {}
                    Err(e) => self.fail(event_loop, e),
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(window) = &self.window {
            window.request_redraw();
        }
    }
}

impl WindowApp {
    /// Sleeps until the frame cap allows the next frame.
    fn pace(&mut self) {
        if self.options.fps_cap <= 0.0 {
            return;
        }
        let now = Instant::now();
        let interval = Duration::from_secs_f64(1.0 / self.options.fps_cap);
        let next = self.clocks.frame_started_at.map_or(now, |at| at + interval);
        if next > now {
            std::thread::sleep(next - now);
        }
        // A late frame starts the schedule afresh rather than rushing to catch up.
        self.clocks.frame_started_at = Some(next.max(now));
    }
}

/// The frame at which a window that was given no focus takes it.
const FOCUS_AFTER_FRAMES: u64 = 5;

/// Gives `window` the keyboard focus with `XSetInputFocus` (X11 only; elsewhere, or where
/// Xlib does not load, nothing: focus is then the desktop's to give).
fn take_x11_focus(window: &Window) {
    use raw_window_handle::{RawDisplayHandle, RawWindowHandle};
    let (Ok(display), Ok(handle)) = (window.display_handle(), window.window_handle()) else {
        return;
    };
    let (RawDisplayHandle::Xlib(display), RawWindowHandle::Xlib(handle)) =
        (display.as_raw(), handle.as_raw())
    else {
        return;
    };
    let Some(display) = display.display else {
        return;
    };
    let Ok(xlib) = x11_dl::xlib::Xlib::open() else {
        return;
    };
    // SAFETY: `display` is winit's open Xlib connection and `handle.window` its mapped window,
    // both alive while `window` is; the calls only queue and flush a focus request.
    unsafe {
        let display = display.as_ptr().cast::<x11_dl::xlib::Display>();
        (xlib.XSetInputFocus)(
            display,
            handle.window,
            x11_dl::xlib::RevertToParent,
            x11_dl::xlib::CurrentTime,
        );
        (xlib.XFlush)(display);
    }
    log::debug!("no window manager gave the window focus: took it");
}

/// The viewer's key for a physical key, if it has one.
fn key_of(code: KeyCode) -> Option<Key> {
    Some(match code {
        KeyCode::Space => Key::Space,
        KeyCode::KeyN => Key::N,
        KeyCode::KeyR => Key::R,
        KeyCode::KeyB => Key::B,
        KeyCode::KeyV => Key::V,
        KeyCode::KeyL => Key::L,
        KeyCode::KeyG => Key::G,
        KeyCode::KeyF => Key::F,
        KeyCode::KeyO => Key::O,
        KeyCode::KeyP => Key::P,
        KeyCode::KeyJ => Key::J,
        KeyCode::Home => Key::Home,
        KeyCode::BracketRight => Key::StiffenGrab,
        KeyCode::BracketLeft => Key::SoftenGrab,
        KeyCode::KeyE => Key::E,
        KeyCode::KeyH => Key::H,
        KeyCode::KeyQ => Key::Q,
        KeyCode::Escape => Key::Escape,
        _ => return None,
    })
}
