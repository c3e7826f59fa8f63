//! The viewer without a window: scripted sessions through the real live session and renderer
//! on lavapipe. A replay with no input equals `render --scene --frame`; a recording replays
//! to the same frame; a scripted drag pulls the picked CV the way the drag went; `B` changes
//! the blend mode.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::Path;

use crusher::interact::{Button, Input, Key, Script, ScriptEvent};
use crusher::live::{LiveOptions, LiveSession, replay};
use crusher::player::{Player, PlayerOverrides};
use crusher::render::Readback;
use crusher::scene::Scene;

const SIZE: [u32; 2] = [200, 140];

fn options(paused: bool, record: bool) -> LiveOptions {
    common::lander_live(SIZE, paused, record)
}

#[test]
fn a_replay_without_input_equals_render_of_the_same_frame() {
    let Some(ctx) = common::gpu() else { return };
    let (_, replayed) = replay(&ctx, options(false, false), &Script::default(), Some(12)).unwrap();
    let scene = Scene::load("lander").unwrap();
    let mut player = Player::new(
        &ctx,
        scene,
        PlayerOverrides {
            size: Some(SIZE),
            ..PlayerOverrides::default()
        },
    )
    .unwrap();
    player.advance(11).unwrap();
    let rendered = player.render(Readback::Image).unwrap().image;
    assert!(
        replayed == rendered,
        "frame 11 differs from render --frame 11"
    );
    drop(player);
    common::finish_clean(ctx);
}

/// The pixel of a CV near the middle of the lattice's front face in the first frame, with no
/// other CV within 8 pixels.
fn pickable_cv(session: &LiveSession) -> (usize, [f32; 2]) {
    pickable_cv_where(session, |_| true)
}

/// [`pickable_cv`] among the CVs (numbered across every object) that `wanted` takes.
fn pickable_cv_where(session: &LiveSession, wanted: impl Fn(usize) -> bool) -> (usize, [f32; 2]) {
    let context = session.pick_context();
    let projected = &context.projected;
    let size = session.player().size();
    let (cv, at) = projected
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .find(|(i, p)| {
            wanted(*i)
                && p.x > 20.0
                && p.y > 20.0
                && p.x < size[0] as f32 - 20.0
                && p.y < size[1] as f32 - 20.0
                && projected
                    .iter()
                    .enumerate()
                    .all(|(j, q)| j == *i || q.is_none_or(|q| q.distance(*p) > 8.0))
        })
        .expect("a CV to pick");
    (cv, [at.x, at.y])
}

fn drag_script(at: [f32; 2], drag_x: f32) -> Script {
    let mut script = Script::default();
    let input = |i| ScriptEvent::Input(i);
    script.push(1, input(Input::Move { x: at[0], y: at[1] }));
    script.push(
        1,
        input(Input::Press {
            button: Button::Left,
            shift: false,
        }),
    );
    script.push(
        2,
        input(Input::Move {
            x: at[0] + drag_x,
            y: at[1],
        }),
    );
    // Run while holding, then let go.
    script.push(
        2,
        input(Input::Key {
            key: Key::Space,
            shift: false,
        }),
    );
    script.push(
        60,
        input(Input::Release {
            button: Button::Left,
            shift: false,
        }),
    );
    script.push(
        61,
        input(Input::Key {
            key: Key::B,
            shift: false,
        }),
    );
    script
}

#[test]
fn the_hud_vertex_error_is_compares_number_for_the_same_frame() {
    let Some(ctx) = common::gpu() else { return };
    // Frames 0..=20 replayed: the session stands at frame 20, as `compare --frame 20` does.
    let mut top4 = options(false, false);
    let scene = Scene::load("lander").unwrap();
    top4.overrides.settings = Some(crusher::ffd::DeformSettings {
        blend: crusher::ffd::BlendMode::TOP4,
        ..scene.settings
    });
    let (session, _) = replay(&ctx, top4, &Script::default(), Some(21)).unwrap();
    let hud = session.vertex_error().unwrap();
    let dir = common::temp_dir("view", "hud-error");
    let cli_session = crusher::cli::Session::with_context(ctx.clone());
    let out = dir.join("cmp");
    common::run_cli(
        &cli_session,
        &[
            "compare",
            "--scene",
            "lander",
            "--frame",
            "20",
            "--size",
            "96x72",
            "--modes",
            "top4",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let metrics = common::json(&out.join("metrics.json"));
    let vertex = &metrics["modes"][0]["vertex"];
    let (max, mean) = (
        vertex["max"].as_f64().unwrap(),
        vertex["mean"].as_f64().unwrap(),
    );
    // The same normalisation (the lattice box's diagonal) and the same surface, computed on the
    // CPU for the HUD and captured from the GPU for compare: equal to within the f32 rounding
    // of the two (the model's own diagonal, the HUD's old measure, reads 1.11 times larger here).
    assert!(max > 1e-6, "top4 has an error to compare: {max}");
    for (what, ours, theirs) in [("max", hud.max, max), ("mean", hud.mean, mean)] {
        assert!(
            (ours - theirs).abs() <= 0.02 * theirs,
            "the HUD's {what} {ours:e} against compare's {theirs:e}"
        );
    }
    drop(session);
    drop(cli_session);
    common::finish_clean(ctx);
}

#[test]
fn a_scripted_drag_pulls_the_picked_cv_and_a_recording_replays_exactly() {
    let Some(ctx) = common::gpu() else { return };
    let mut probe = LiveSession::new(&ctx, options(true, false)).unwrap();
    probe.draw(None, None, Readback::Skip).unwrap();
    let (cv, at) = pickable_cv(&probe);
    drop(probe);

    // The same script with a 150-pixel drag to the right and with no drag at all.
    let (dragged, dragged_image) =
        replay(&ctx, options(true, true), &drag_script(at, 150.0), Some(70)).unwrap();
    let (still, _) = replay(&ctx, options(true, false), &drag_script(at, 0.0), Some(70)).unwrap();
    let moved = dragged
        .player()
        .palette()
        .positions(&dragged.player().scene.lattice)[cv]
        - still
            .player()
            .palette()
            .positions(&still.player().scene.lattice)[cv];
    // The demo's camera looks along -x (yawed 90 degrees): screen right is world -z.
    let view_x = crusher::interact::controls::view_axes(&dragged.player().view().camera)[0];
    assert!(
        moved.dot(view_x) > 0.3,
        "CV {cv} moved {moved} against the drag's direction {view_x}"
    );
    // `B` moved on from the scene's mode.
    assert_ne!(
        dragged.settings().blend,
        dragged.player().scene.settings.blend
    );

    // The session's own recording replays to the same last frame, byte for byte.
    let recording = dragged.recording().unwrap().clone();
    let text = recording.to_text();
    let reparsed = Script::parse(&text, Path::new("recording")).unwrap();
    let (_, again) = replay(&ctx, options(true, false), &reparsed, Some(70)).unwrap();
    assert!(again == dragged_image, "the recording replays differently");
    drop((dragged, still));
    common::finish_clean(ctx);
}

#[test]
fn a_held_cv_is_drawn_with_a_line_to_its_target() {
    let Some(ctx) = common::gpu() else { return };
    let mut probe = LiveSession::new(&ctx, options(true, false)).unwrap();
    probe.draw(None, None, Readback::Skip).unwrap();
    let (_, at) = pickable_cv(&probe);
    drop(probe);
    // Paused, pressed on a CV and dragged: only the target moves, drawn in the grab's green.
    let held = |drag_x: f32| {
        let mut script = Script::default();
        let input = |i| ScriptEvent::Input(i);
        script.push(1, input(Input::Move { x: at[0], y: at[1] }));
        script.push(
            1,
            input(Input::Press {
                button: Button::Left,
                shift: false,
            }),
        );
        script.push(
            2,
            input(Input::Move {
                x: at[0] + drag_x,
                y: at[1],
            }),
        );
        let (session, image) = replay(&ctx, options(true, false), &script, Some(5)).unwrap();
        drop(session);
        let green = crusher::view::rgba8(crusher::live::GRAB_COLORS[0]);
        image.pixels().filter(|p| p.0[..3] == green[..3]).count()
    };
    let (dragged, still) = (held(150.0), held(0.0));
    assert!(
        dragged > still + 30,
        "the line to the target: {dragged} green pixels against {still} without a drag"
    );
    common::finish_clean(ctx);
}

#[test]
fn the_cli_replays_a_script_headless_to_a_screenshot() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("view", "cli");
    let script = dir.join("s.txt");
    std::fs::write(&script, "0 key v\n3 key o\n5 key b\n").unwrap();
    let shot = dir.join("shot.png");
    let output = common::crusher_command()
        .args([
            "view",
            "--headless",
            "--scene",
            "lander",
            "--size",
            "160x120",
        ])
        .arg("--script")
        .arg(&script)
        .arg("--screenshot")
        .arg(&shot)
        .arg("--record")
        .arg(dir.join("rec.txt"))
        .args(["--blend", "top8", "--paused"])
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    let image = image::open(&shot).unwrap().to_rgba8();
    assert_eq!(image.dimensions(), (160, 120));

    // The recording carries its scene, size and options: replayed alone it draws the same.
    let recording = std::fs::read_to_string(dir.join("rec.txt")).unwrap();
    for line in [
        "option --scene lander",
        "option --size 160x120",
        "option --blend top8",
        "option --paused",
    ] {
        assert!(recording.contains(line), "no `{line}` in\n{recording}");
    }
    let alone = dir.join("alone.png");
    let output = common::crusher_command()
        .args(["view", "--headless", "--script"])
        .arg(dir.join("rec.txt"))
        .arg("--screenshot")
        .arg(&alone)
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    assert!(
        image == image::open(&alone).unwrap().to_rgba8(),
        "the replay differs"
    );
    // An option the command line gives differently wins, with a warning naming both.
    let output = common::crusher_command()
        .args(["view", "--headless", "--size", "80x60", "--script"])
        .arg(dir.join("rec.txt"))
        .arg("--screenshot")
        .arg(&alone)
        .output()
        .unwrap();
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("recorded with --size 160x120; replaying with --size 80x60"),
        "{stderr}"
    );
    assert_eq!(
        image::open(&alone).unwrap().to_rgba8().dimensions(),
        (80, 60)
    );
}

#[test]
fn a_changed_scene_file_reloads_and_a_bad_edit_keeps_the_last_good_scene() {
    let Some(ctx) = common::gpu() else { return };
    let dir = common::temp_dir("view", "reload");
    let scene = dir.join("live.toml");
    let write = |text: &str, stamp: u64| {
        std::fs::write(&scene, text).unwrap();
        let file = std::fs::File::options().write(true).open(&scene).unwrap();
        file.set_modified(std::time::UNIX_EPOCH + std::time::Duration::from_secs(stamp))
            .unwrap();
    };
    write("name = \"first\"\nmodel = \"builtin:taxi\"\n", 1_000);
    let mut live_options = options(false, false);
    live_options.scene = scene.to_string_lossy().into_owned();
    let mut session = LiveSession::new(&ctx, live_options).unwrap();
    session.draw(None, None, Readback::Skip).unwrap();
    assert!(!session.reload_if_changed(), "nothing changed yet");

    write(
        "name = \"second\"\nmodel = \"builtin:taxi\"\n[animation]\nframes = 0\n",
        2_000,
    );
    assert!(!session.reload_if_changed());
    let error = session
        .reload_error
        .clone()
        .expect("the bad edit is reported");
    assert!(error.contains("live.toml"), "{error}");
    session.draw(None, None, Readback::Skip).unwrap();
    assert_eq!(session.player().scene.name, "first");

    write("name = \"third\"\nmodel = \"builtin:taxi\"\n", 3_000);
    assert!(session.reload_if_changed());
    assert!(session.reload_error.is_none());
    session.draw(None, None, Readback::Image).unwrap();
    assert_eq!(session.player().scene.name, "third");
    drop(session);
    common::finish_clean(ctx);
}

#[test]
fn every_key_of_the_table_works_in_a_scripted_session() {
    let Some(ctx) = common::gpu() else { return };
    let dir = common::temp_dir("view", "keys");
    let mut script = Script::default();
    let keys = [
        (1, Key::P),
        (2, Key::J),
        (3, Key::Space),
        (4, Key::N),
        (5, Key::N),
        (6, Key::V),
        (7, Key::V),
        (8, Key::E),
        (9, Key::L),
        (10, Key::G),
        (11, Key::F),
        (12, Key::O),
        (13, Key::H),
        (14, Key::Home),
        (15, Key::R),
        (16, Key::V),
        (17, Key::B),
    ];
    for (frame, key) in keys {
        script.push(frame, ScriptEvent::Input(Input::Key { key, shift: false }));
    }
    script.push(
        18,
        ScriptEvent::Input(Input::Key {
            key: Key::B,
            shift: true,
        }),
    );
    script.push(19, ScriptEvent::Input(Input::Wheel { lines: 2.0 }));
    script.push(
        20,
        ScriptEvent::Input(Input::Key {
            key: Key::Q,
            shift: false,
        }),
    );
    let mut live_options = options(false, false);
    live_options.out_dir = dir.clone();
    let (session, _) = replay(&ctx, live_options, &script, Some(100)).unwrap();
    // Q ended the replay at its frame.
    assert_eq!(session.frame(), 21);
    let controls = &session.controls;
    assert!(controls.paused && controls.show_error && controls.show_help);
    assert!(!(controls.show_lattice || controls.gravity || controls.friction || controls.outlines));
    // Two N steps while paused, then R: back at 0 and on from there.
    assert!(session.time() < 0.2, "{}", session.time());
    // B then Shift+B: back to the scene's mode; three V: shaded again.
    assert_eq!(session.settings(), session.player().scene.settings);
    assert_eq!(session.view(), crusher::live::LiveView::Shaded);
    let hud = session
        .hud_lines(
            1.0,
            0.1,
            Some(&crusher::report::metrics::VertexMetrics {
                max: 1e-6,
                mean: 1e-7,
                ..Default::default()
            }),
        )
        .join("\n");
    assert!(
        hud.contains("vertex error") && hud.contains("escape"),
        "{hud}"
    );
    // The last message (Shift+B's mode) shows for a few seconds, then goes.
    let now = std::time::Instant::now();
    let message = session.message_at(now).unwrap_or_default().to_string();
    assert!(message.starts_with("blend "), "{message:?}");
    let later = now + std::time::Duration::from_secs_f64(crusher::live::MESSAGE_SECONDS + 0.1);
    assert_eq!(session.message_at(later), None);
    // Back from the influence view, its "influence of CV N" is over.
    let mut views = Script::default();
    for frame in 1..=3 {
        views.push(
            frame,
            ScriptEvent::Input(Input::Key {
                key: Key::V,
                shift: false,
            }),
        );
    }
    let (viewed, _) = replay(&ctx, options(false, false), &views, Some(5)).unwrap();
    assert_eq!(viewed.view(), crusher::live::LiveView::Shaded);
    assert_eq!(viewed.message_at(std::time::Instant::now()), None);
    drop(viewed);
    let written: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        written
            .iter()
            .any(|n| n.starts_with("crusher-screenshot-") && n.ends_with(".png")),
        "{written:?}"
    );
    let lattice = written
        .iter()
        .find(|n| n.starts_with("crusher-lattice-"))
        .unwrap();
    // `J` wrote a lattice that `deform --lattice` reads.
    crusher::ffd::file::LatticeFile::load(&dir.join(lattice)).unwrap();
    drop(session);
    common::finish_clean(ctx);
}

/// Two taxis side by side, weightless, their lattices drawn.
const TWO_TAXIS: &str = r#"
name = "two-taxis"
[lattice]
dims = [4, 4, 4]
[simulation]
gravity = [0.0, 0.0, 0.0]
[world]
floor = -10.0
[[object]]
name = "near"
model = "builtin:taxi"
position = [0.0, 0.0, -6.0]
[[object]]
name = "far"
model = "builtin:taxi"
position = [0.0, 0.0, 6.0]
[camera]
eye = [13.0, 8.0, 3.0]
target = [0.0, 0.0, 0.0]
[render]
lattice = true
"#;

#[test]
fn picking_takes_a_cv_of_any_object_and_the_hud_names_its_object() {
    let Some(ctx) = common::gpu() else { return };
    let dir = common::temp_dir("view", "two-taxis");
    let path = dir.join("two-taxis.toml");
    std::fs::write(&path, TWO_TAXIS).unwrap();
    let two = || LiveOptions {
        scene: path.to_str().unwrap().into(),
        ..common::lander_live([320, 240], true, false)
    };
    let mut probe = LiveSession::new(&ctx, two()).unwrap();
    probe.draw(None, None, Readback::Skip).unwrap();
    let first = probe.player().scene.lattice.cv_count();
    let (cv, at) = pickable_cv_where(&probe, |cv| cv >= first);
    drop(probe);

    // Dragged left, away from the other taxi (screen left is toward +z here).
    let (dragged, _) = replay(&ctx, two(), &drag_script(at, -150.0), Some(70)).unwrap();
    let (still, _) = replay(&ctx, two(), &drag_script(at, 0.0), Some(70)).unwrap();
    let (moved_cvs, still_cvs) = (
        dragged.player().every_cv_position(),
        still.player().every_cv_position(),
    );
    let view_x = crusher::interact::controls::view_axes(&dragged.player().view().camera)[0];
    let moved = moved_cvs[cv] - still_cvs[cv];
    assert!(
        moved.dot(view_x) < -0.3,
        "CV {cv} (object far's {}) moved {moved} against the drag {view_x}",
        cv - first
    );
    // The pull is the second object's alone: the first's CVs did not move.
    let first_moved = moved_cvs[..first]
        .iter()
        .zip(&still_cvs[..first])
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    assert!(
        first_moved == 0.0,
        "object near moved {first_moved}, far {moved}"
    );

    // While held, the HUD names the object and its own CV number.
    let mut held = drag_script(at, 40.0);
    held.events.retain(|(frame, _)| *frame < 5);
    let (session, _) = replay(&ctx, two(), &held, Some(5)).unwrap();
    let lines = session.hud_lines(1.0, 0.1, None).join("\n");
    assert!(
        lines.contains(&format!("far CV {} (green) pulled", cv - first)),
        "{lines}"
    );
    assert!(lines.contains("2 objects"), "{lines}");
    drop((dragged, still, session));
    common::finish_clean(ctx);
}
