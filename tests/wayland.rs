//! `crusher view` in a Wayland window: the test starts its own headless weston (no GPU, no
//! seat; lavapipe presents through wl_shm), plays a scripted session in the window with
//! validation on, and checks that the window's last frame equals the headless replay of its
//! recording, byte for byte, at output scale 1 and at HiDPI scale 2 (where the compositor makes
//! the window twice as many pixels across, and the frame follows).
//!
//! Needs `weston` (Debian: weston); without it the test skips, except in CI (`CI` set), where
//! it fails.
#![cfg(feature = "view")]
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(tool).is_file()))
}

/// A headless weston on its own socket and runtime folder, stopped by PID.
struct Weston {
    child: Child,
    runtime_dir: PathBuf,
    socket: String,
}

impl Weston {
    fn start(scale: u32) -> Self {
        let runtime_dir = common::temp_dir("wayland", &format!("runtime-{scale}"));
        // Wayland refuses a runtime folder others can read.
        std::fs::set_permissions(&runtime_dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        let socket = format!("crusher-test-{}-{scale}", std::process::id());
        let child = Command::new("weston")
            .env("XDG_RUNTIME_DIR", &runtime_dir)
            .args([
                "--backend=headless-backend.so",
                &format!("--socket={socket}"),
                "--width=800",
                "--height=600",
                &format!("--scale={scale}"),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let started = Instant::now();
        while !runtime_dir.join(&socket).exists() {
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "weston made no socket"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Self {
            child,
            runtime_dir,
            socket,
        }
    }

    /// Runs `crusher ARGS` as a client of this compositor (and of no X server).
    fn crusher(&self, args: &[&str]) -> std::process::Output {
        common::crusher_command()
            .env_remove("DISPLAY")
            .env("WAYLAND_DISPLAY", &self.socket)
            .env("XDG_RUNTIME_DIR", &self.runtime_dir)
            .args(args)
            .output()
            .unwrap()
    }
}

impl Drop for Weston {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_scripted_wayland_session_replays_exactly_at_scale_1_and_2() {
    if !on_path("weston") {
        assert!(!common::in_ci(), "weston is missing");
        return;
    }
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("wayland", "session");
    let input = dir.join("input.txt");
    std::fs::write(&input, "0 key v\n3 key o\n5 key b\n9 key l\n").unwrap();
    let mut sizes = Vec::new();
    for scale in [1, 2] {
        let weston = Weston::start(scale);
        let (shot, recording, replayed) = (
            dir.join(format!("window-{scale}.png")),
            dir.join(format!("rec-{scale}.txt")),
            dir.join(format!("replay-{scale}.png")),
        );
        let output = weston.crusher(&[
            "view",
            "--scene",
            "lander",
            "--size",
            "160x120",
            "--script",
            path(&input),
            "--record",
            path(&recording),
            "--exit-after",
            "20",
            "--screenshot",
            path(&shot),
        ]);
        drop(weston);
        common::assert_clean_run(&output);
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            stdout.contains("validation 0 errors 0 warnings"),
            "{stdout}"
        );
        let output = common::crusher_command()
            .args(["view", "--headless", "--script", path(&recording)])
            .args(["--screenshot", path(&replayed)])
            .output()
            .unwrap();
        common::assert_clean_run(&output);
        let window = image::open(&shot).unwrap().to_rgba8();
        let replay = image::open(&replayed).unwrap().to_rgba8();
        assert!(
            window == replay,
            "scale {scale}: the window's last frame differs from its replay"
        );
        sizes.push(window.dimensions());
    }
    // The same logical window: at scale 2 the compositor gives it twice the pixels across.
    assert_eq!(sizes, [(160, 120), (320, 240)]);
}
