//! `crusher view` in a real window: the test starts its own Xvfb, runs the viewer on the
//! lander scene, drives it with xdotool (pick a CV at its projected pixel, drag it, press
//! keys), and checks the screen, the log, the recording and the screenshot: the CV moved
//! the way the drag went, `B` changed the blend mode, the window shows the rendered frame,
//! the headless replay of the recording equals the window's last frame byte for byte, and
//! validation (with synchronisation validation) stayed silent.
//!
//! Needs `Xvfb`, `xdotool` and `xwd` (Debian: xvfb, xdotool, x11-apps); without them the test
//! skips, except in CI (`CI` set), where it fails.
#![cfg(feature = "view")]
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crusher::interact::{Button, Input, Script, ScriptEvent};
use crusher::live::{LiveOptions, LiveSession, replay};
use crusher::render::Readback;

const SIZE: [u32; 2] = [626, 428];

/// One X session at a time: two Xvfbs started at once with `-displayfd` were seen to race for
/// a display, and two viewers would fight over the two cores anyway.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(tool).is_file()))
}

/// Whether Xvfb, xdotool and xwd are here; without them a test skips, except in CI, where it
/// fails.
fn window_tools() -> bool {
    let Some(missing) = ["Xvfb", "xdotool", "xwd"].into_iter().find(|t| !on_path(t)) else {
        return true;
    };
    assert!(
        !common::in_ci(),
        "{missing} is missing; .ci/run installs xvfb xdotool x11-apps"
    );
    eprintln!("skipping the window test: {missing} is not installed");
    false
}

/// An Xvfb on a free display, stopped by PID (SIGTERM, so it removes its socket).
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Self {
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "1024x768x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let number = line.trim();
        assert!(!number.is_empty(), "Xvfb printed no display number");
        Self {
            child,
            display: format!(":{number}"),
        }
    }

    fn xdotool(&self, args: &[&str]) -> String {
        let output = Command::new("xdotool")
            .env("DISPLAY", &self.display)
            .args(args)
            .output()
            .unwrap();
        String::from_utf8_lossy(&output.stdout).into_owned()
    }
}

impl Xvfb {
    /// The viewer's window once it is up, focused (keys need focus, and there is no window
    /// manager to give it).
    fn focused_viewer(&self) -> String {
        let mut found = String::new();
        wait_for("the window", || {
            found = self.xdotool(&["search", "--name", "^crusher"]);
            !found.trim().is_empty()
        });
        let window = found.lines().next().unwrap().trim().to_string();
        self.xdotool(&["windowfocus", "--sync", &window]);
        window
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
    }
}

/// A root-window dump as RGB rows (xwd's ZPixmap at depth 24: 32-bit pixels, blue first).
struct Screen {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

fn screenshot(x: &Xvfb) -> Screen {
    let output = Command::new("xwd")
        .env("DISPLAY", &x.display)
        .args(["-root", "-silent"])
        .output()
        .unwrap();
    let data = output.stdout;
    let field = |i: usize| u32::from_be_bytes(data[i * 4..i * 4 + 4].try_into().unwrap()) as usize;
    let (header, width, height, byte_order, bpp, stride, ncolors) = (
        field(0),
        field(4),
        field(5),
        field(7),
        field(11),
        field(12),
        field(19),
    );
    assert_eq!((bpp, byte_order), (32, 0), "an LSB-first 32-bit dump");
    let start = header + ncolors * 12;
    let mut rgb = Vec::with_capacity(width * height);
    for row in 0..height {
        for col in 0..width {
            let p = start + row * stride + col * 4;
            rgb.push([data[p + 2], data[p + 1], data[p]]);
        }
    }
    Screen { width, height, rgb }
}

fn options(paused: bool) -> LiveOptions {
    common::lander_live(SIZE, paused, false)
}

/// Polls `done` every 50 ms for up to 20 s.
fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "timed out: {what}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_window_pulls_a_cv_changes_mode_and_replays_exactly() {
    if !window_tools() {
        return;
    }
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(ctx) = common::gpu() else { return };
    // Where the CV to pick is on frame 0 (paused: the lattice at rest).
    let mut probe = LiveSession::new(&ctx, options(true)).unwrap();
    probe.draw(None, None, Readback::Skip).unwrap();
    let projected = probe.pick_context().projected;
    drop(probe);
    let (cv, at) = projected
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .find(|(i, p)| {
            p.x > 60.0
                && p.x < SIZE[0] as f32 - 60.0
                && p.y > 60.0
                && p.y < SIZE[1] as f32 - 20.0
                && projected
                    .iter()
                    .enumerate()
                    .all(|(j, q)| j == *i || q.is_none_or(|q| q.distance(*p) > 10.0))
        })
        .unwrap_or_else(|| panic!("a CV clear of the others among {projected:?}"));

    let dir = common::temp_dir("xvfb", "session");
    let recording = dir.join("session.script");
    let shot = dir.join("last.png");
    let x = Xvfb::start();
    let viewer = common::crusher_command()
        .env("DISPLAY", &x.display)
        .args(["view", "--scene", "lander", "--paused", "--fps-cap", "120"])
        .arg("--record")
        .arg(&recording)
        .arg("--screenshot")
        .arg(&shot)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let window = x.focused_viewer();
    let geometry = x.xdotool(&["getwindowgeometry", &window]);
    let origin: Vec<usize> = geometry
        .split("Position: ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .map(|s| s.split(',').map(|n| n.parse().unwrap()).collect())
        .unwrap();
    let (px, py) = (at.x.round() as i32, at.y.round() as i32);
    let pointer = |dx: i32| {
        x.xdotool(&[
            "mousemove",
            "--window",
            &window,
            &(px + dx).to_string(),
            &py.to_string(),
        ]);
        std::thread::sleep(Duration::from_millis(60));
    };
    pointer(0);
    x.xdotool(&["mousedown", "1"]);
    std::thread::sleep(Duration::from_millis(60));
    for step in 1..=5 {
        pointer(step * 30);
    }
    // Run with the CV held, let go, change the mode, pause again.
    x.xdotool(&["key", "space"]);
    std::thread::sleep(Duration::from_millis(800));
    x.xdotool(&["mouseup", "1"]);
    std::thread::sleep(Duration::from_millis(60));
    x.xdotool(&["key", "b"]);
    std::thread::sleep(Duration::from_millis(60));
    x.xdotool(&["key", "space"]);
    std::thread::sleep(Duration::from_millis(400));
    let screen = screenshot(&x);
    x.xdotool(&["key", "Escape"]);
    let output = viewer.wait_with_output().unwrap();
    drop(x);
    common::assert_clean_run(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("validation 0 errors 0 warnings"),
        "{stdout}"
    );

    // The recording has what was done, and replays to the window's last frame exactly.
    let script = Script::load(&recording).unwrap();
    let has = |wanted: &dyn Fn(&Input) -> bool| {
        script
            .events
            .iter()
            .any(|(_, e)| matches!(e, ScriptEvent::Input(i) if wanted(i)))
    };
    assert!(has(&|i| matches!(
        i,
        Input::Press {
            button: Button::Left,
            ..
        }
    )));
    assert!(has(&|i| matches!(
        i,
        Input::Key {
            key: crusher::interact::Key::B,
            ..
        }
    )));
    let frames = script.last_frame() + 1;
    let (session, replayed) = replay(&ctx, options(true), &script, Some(frames)).unwrap();
    let last = image::open(&shot).unwrap().to_rgba8();
    assert!(
        last == replayed,
        "the headless replay differs from the window's last frame"
    );
    assert_ne!(
        session.settings().blend,
        session.player().scene.settings.blend
    );

    // The CV went the way the drag went: against the same session without the left button.
    let mut undragged = script.clone();
    undragged.events.retain(|(_, e)| {
        !matches!(
            e,
            ScriptEvent::Input(
                Input::Press {
                    button: Button::Left,
                    ..
                } | Input::Release {
                    button: Button::Left,
                    ..
                }
            )
        )
    });
    let (still, _) = replay(&ctx, options(true), &undragged, Some(frames)).unwrap();
    let lattice = &session.player().scene.lattice;
    let moved = session.player().palette().positions(lattice)[cv]
        - still.player().palette().positions(lattice)[cv];
    let view_x = crusher::interact::controls::view_axes(&session.player().view().camera)[0];
    // 150 pixels pull the target 4.5 units; in 0.8 s against the lattice's springs the CV
    // itself goes a few tenths.
    assert!(
        moved.dot(view_x) > 0.1,
        "CV {cv} moved {moved}, not along the drag ({view_x})"
    );

    // The window showed the frame: below the HUD box, the screen equals the screenshot.
    let [ox, oy] = [origin[0], origin[1]];
    assert!(ox + SIZE[0] as usize <= screen.width && oy + SIZE[1] as usize <= screen.height);
    let mut differing = 0;
    for row in 200..SIZE[1] as usize {
        for col in 0..SIZE[0] as usize {
            let shown = screen.rgb[(oy + row) * screen.width + ox + col];
            let pixel = last.get_pixel(col as u32, row as u32).0;
            if shown != [pixel[0], pixel[1], pixel[2]] {
                differing += 1;
            }
        }
    }
    assert_eq!(differing, 0, "pixels on screen differ from the screenshot");
    drop((session, still));
    common::finish_clean(ctx);
}

#[test]
fn a_storm_of_resizes_hiding_and_destroying_the_window_end_cleanly() {
    if !window_tools() {
        return;
    }
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("xvfb", "resize");
    let shot = dir.join("last.png");
    let recording = dir.join("resize.script");
    let x = Xvfb::start();
    let viewer = common::crusher_command()
        .env("DISPLAY", &x.display)
        .args(["view", "--scene", "lander", "--fps-cap", "200"])
        .arg("--screenshot")
        .arg(&shot)
        .arg("--record")
        .arg(&recording)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let window = x.focused_viewer();
    for (width, height) in [
        (800, 600),
        (320, 200),
        (1, 1),
        (700, 300),
        (640, 480),
        (333, 517),
    ] {
        x.xdotool(&[
            "windowsize",
            &window,
            &width.to_string(),
            &height.to_string(),
        ]);
        std::thread::sleep(Duration::from_millis(40));
    }
    std::thread::sleep(Duration::from_millis(300));
    // Hidden and shown again, then destroyed under the viewer (no window manager sends a
    // close request here): the surface is lost and the view ends as if closed.
    x.xdotool(&["windowunmap", &window]);
    std::thread::sleep(Duration::from_millis(200));
    x.xdotool(&["windowmap", &window]);
    std::thread::sleep(Duration::from_millis(200));
    x.xdotool(&["windowclose", &window]);
    let output = viewer.wait_with_output().unwrap();
    drop(x);
    common::assert_clean_run(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("validation 0 errors 0 warnings"),
        "{stdout}"
    );
    let last = image::open(&shot).unwrap().to_rgba8();
    assert_eq!(last.dimensions(), (333, 517));
    // The resizes are in the recording, and its replay draws the same last frame.
    let script = Script::load(&recording).unwrap();
    let ctx = common::gpu().unwrap();
    let (_, replayed) = replay(&ctx, options(false), &script, None).unwrap();
    assert!(
        replayed == last,
        "the replay of the resized session differs"
    );
    common::finish_clean(ctx);
}

/// The resident set of process `pid` in KiB, from `/proc` (`None` once it has exited).
fn resident_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

#[test]
fn the_window_keeps_its_memory_flat_over_thousands_of_frames() {
    if !window_tools() {
        return;
    }
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if common::gpu().is_none() {
        return;
    }
    let x = Xvfb::start();
    // Without validation: its layer keeps its own records, which are not the viewer's.
    let frames = 5000;
    let mut viewer = common::crusher_command()
        .env_remove("CRUSHER_VALIDATE")
        .env("DISPLAY", &x.display)
        .args([
            "view",
            "--scene",
            "lander",
            "--size",
            "160x120",
            "--fps-cap",
            "0",
        ])
        // The HUD's text image is remade at its own width, which steps the heap now and then;
        // the statistics are kept with or without it.
        .arg("--no-hud")
        .args(["--exit-after", &frames.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = viewer.id();
    let started = Instant::now();
    let mut samples: Vec<(Duration, u64)> = Vec::new();
    while let Some(kib) = resident_kib(pid) {
        if viewer.try_wait().unwrap().is_some() {
            break;
        }
        samples.push((started.elapsed(), kib));
        std::thread::sleep(Duration::from_millis(100));
    }
    let output = viewer.wait_with_output().unwrap();
    drop(x);
    common::assert_clean_run(&output);
    // After the first 30% of the run (device, swapchain, glyphs and pipelines are made by
    // then), the resident set must not grow: the old per-frame statistics grew ~40 bytes a
    // frame, about 140 KiB over the rest of this run. The last 5% are left out too: the
    // viewer may already be past its last frame and shutting down there (a CI run's final
    // sample once rose by one 128 KiB heap extension, every sample before it equal).
    let total = samples.last().map_or(Duration::ZERO, |s| s.0);
    let settled: Vec<u64> = samples
        .iter()
        .filter(|(at, _)| *at >= total.mul_f64(0.3) && *at <= total.mul_f64(0.95))
        .map(|s| s.1)
        .collect();
    assert!(settled.len() >= 10, "too few samples: {samples:?}");
    let growth = settled.iter().max().unwrap() - settled[0];
    assert!(
        growth <= 48,
        "the resident set grew {growth} KiB from 30% to 95% of {frames} frames: {settled:?}"
    );
}

#[test]
fn on_a_bare_x_server_the_window_takes_the_keyboard_focus_itself() {
    if !window_tools() {
        return;
    }
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if common::gpu().is_none() {
        return;
    }
    let x = Xvfb::start();
    let mut viewer = common::crusher_command()
        .env("DISPLAY", &x.display)
        .args([
            "view",
            "--scene",
            "lander",
            "--size",
            "160x120",
            "--fps-cap",
            "60",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Nobody focuses the window (no window manager, no `xdotool windowfocus`): a key typed at
    // the server reaches it all the same, and `q` ends the view.
    wait_for("the window", || {
        !x.xdotool(&["search", "--name", "^crusher"])
            .trim()
            .is_empty()
    });
    let started = Instant::now();
    while viewer.try_wait().unwrap().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "`q` never reached the window"
        );
        x.xdotool(&["key", "q"]);
        std::thread::sleep(Duration::from_millis(250));
    }
    let output = viewer.wait_with_output().unwrap();
    drop(x);
    common::assert_clean_run(&output);
}

#[test]
fn an_injected_device_loss_reaches_the_windows_own_submissions() {
    if !window_tools() {
        return;
    }
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if common::gpu().is_none() {
        return;
    }
    // Three frames are three renderer submissions: a headless replay never reaches the
    // fourth. The window submits each frame's copy into the swapchain through the same
    // command ring, so its fourth submission (frame 1's copy) is lost.
    let dir = common::temp_dir("xvfb", "fault");
    let script = dir.join("s.txt");
    std::fs::write(&script, "0 key v\n").unwrap();
    let headless = common::crusher_command()
        .env("CRUSHER_INJECT_FAULT", "submit:4")
        .args([
            "view",
            "--headless",
            "--scene",
            "lander",
            "--size",
            "160x120",
        ])
        .args(["--exit-after", "3", "--script"])
        .arg(&script)
        .output()
        .unwrap();
    common::assert_clean_run(&headless);
    let x = Xvfb::start();
    let windowed = common::crusher_command()
        .env("DISPLAY", &x.display)
        .env("CRUSHER_INJECT_FAULT", "submit:4")
        .args(["view", "--scene", "lander", "--size", "160x120"])
        .args(["--exit-after", "3"])
        .output()
        .unwrap();
    drop(x);
    let stderr = String::from_utf8_lossy(&windowed.stderr);
    assert_eq!(windowed.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("the Vulkan device was lost"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
