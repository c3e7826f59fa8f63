//! crusher on its own: the article's scene plays from any folder with nothing beside the
//! checkout, models are found by one rule, any model drops into any scene (`--model`), the
//! default camera frames any mesh, debug views work on scenes, and `--vertices N` means at
//! least N.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::Path;

use common::run_cli as run;
use crusher::cli::Session;
use crusher::scene::Scene;

fn png(path: &Path) -> image::RgbImage {
    image::open(path).unwrap().into_rgb8()
}

#[test]
fn the_lander_scene_plays_from_an_empty_folder() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("any", "empty-cwd");
    let output = common::crusher_command()
        .current_dir(&dir)
        .env_remove("CRUSHER_MODEL_PATH")
        .args([
            "animate", "--scene", "lander", "--frames", "3", "--size", "96x64", "--no-gif",
            "--out", "frames",
        ])
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    for k in 0..3 {
        assert!(dir.join(format!("frames/frame_{k:04}.png")).is_file());
    }
}

#[test]
fn scene_models_are_found_beside_the_scene_then_on_the_model_path_then_built_in() {
    let dir = common::temp_dir("any", "lookup");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/models");
    std::fs::copy(models.join("teapot.obj"), dir.join("pot.obj")).unwrap();
    let scene = |model: &str| format!("model = \"{model}\"\n[simulation]\nenabled = false\n");
    std::fs::write(dir.join("beside.toml"), scene("pot.obj")).unwrap();
    std::fs::write(dir.join("on-path.toml"), scene("spot.obj")).unwrap();
    std::fs::write(dir.join("builtin.toml"), scene("lander-car.obj")).unwrap();
    let elsewhere = common::temp_dir("any", "lookup-cwd");
    // The binary, so that CRUSHER_MODEL_PATH is set for that process only.
    let render_scene = |scene: &str, model_path: Option<&Path>| {
        let mut command = common::crusher_command();
        command
            .current_dir(&elsewhere)
            .env_remove("CRUSHER_MODEL_PATH");
        if let Some(path) = model_path {
            command.env(
                "CRUSHER_MODEL_PATH",
                format!("/nonexistent:{}", path.display()),
            );
        }
        let out = dir.join(format!("{scene}.png"));
        command
            .args(["render", "--scene"])
            .arg(dir.join(scene))
            .args(["--size", "64x48", "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    if common::gpu().is_none() {
        return;
    }
    common::assert_clean_run(&render_scene("beside.toml", None));
    common::assert_clean_run(&render_scene("on-path.toml", Some(&models)));
    common::assert_clean_run(&render_scene("builtin.toml", None));
    // Without the model path, spot.obj is nowhere: the error lists where it looked.
    let failed = render_scene("on-path.toml", None);
    assert_eq!(failed.status.code(), Some(2));
    let problems = common::problem_lines(&failed.stderr);
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].contains(&dir.join("spot.obj").display().to_string())
            && problems[0].contains("CRUSHER_MODEL_PATH"),
        "{}",
        problems[0]
    );
}

/// The share of pixels that are not the background, and the share of the width and height the
/// drawn pixels span.
fn coverage(image: &image::RgbImage) -> (f64, f64, f64) {
    let background = image.get_pixel(0, 0);
    let (mut lo, mut hi) = ([u32::MAX; 2], [0u32; 2]);
    let mut drawn = 0usize;
    for (x, y, p) in image.enumerate_pixels() {
        if p != background {
            drawn += 1;
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
    }
    let (w, h) = (image.width() as f64, image.height() as f64);
    (
        drawn as f64 / (w * h),
        (hi[0].saturating_sub(lo[0]) + 1) as f64 / w,
        (hi[1].saturating_sub(lo[1]) + 1) as f64 / h,
    )
}

/// A star-shaped sheet in the plane normal to `axis`, fan-triangulated, wound so that it faces
/// away from the default camera when `flip` (its back is what is seen).
fn star_obj(axis: usize, flip: bool) -> String {
    let mut text = String::new();
    let mut vertex = |a: f32, b: f32| {
        let mut p = [0.0f32; 3];
        p[(axis + 1) % 3] = a;
        p[(axis + 2) % 3] = b;
        p[axis] = 5.0;
        text.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    };
    vertex(0.0, 0.0);
    for i in 0..10 {
        let r = if i % 2 == 0 { 2.0 } else { 0.9 };
        let a = std::f32::consts::TAU * i as f32 / 10.0;
        vertex(r * a.cos(), r * a.sin());
    }
    for i in 0..10 {
        let (b, c) = (i + 2, (i + 1) % 10 + 2);
        text.push_str(&if flip {
            format!("f 1 {c} {b}\n")
        } else {
            format!("f 1 {b} {c}\n")
        });
    }
    text
}

/// A thin closed rod from the origin to 30 units along `axis` (an ellipsoid filling that box).
fn rod_obj(axis: usize) -> String {
    let mut bounds = crusher::mesh::Bounds {
        min: glam::Vec3::splat(-0.2),
        max: glam::Vec3::splat(0.2),
    };
    bounds.max[axis] = 30.0;
    let rod = crusher::mesh::generate::ellipsoid(&bounds, 400, [0.8, 0.3, 0.2]);
    crusher::mesh::obj_text::write_obj(&rod, "rod.mtl").0
}

#[test]
fn the_default_camera_frames_flat_and_long_models_on_every_axis() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_dir("any", "framing");
        let mut cases = Vec::new();
        for axis in 0..3 {
            for flip in [false, true] {
                cases.push((format!("star-{axis}-{flip}"), star_obj(axis, flip), true));
            }
            cases.push((format!("rod-{axis}"), rod_obj(axis), false));
        }
        for (name, obj, flat) in cases {
            let model = dir.join(format!("{name}.obj"));
            std::fs::write(&model, obj).unwrap();
            let out = dir.join(format!("{name}.png"));
            run(
                &session,
                &[
                    "render",
                    "--model",
                    model.to_str().unwrap(),
                    "--size",
                    "160x120",
                    "--out",
                    out.to_str().unwrap(),
                ],
            )
            .unwrap();
            let image = png(&out);
            let (drawn, across, high) = coverage(&image);
            // Most of the frame one way; a flat sheet is not edge-on and shows a real area,
            // lit from either side.
            assert!(across.max(high) >= 0.8, "{name}: spans {across} x {high}");
            if flat {
                assert!(drawn >= 0.08, "{name}: {drawn} of the frame drawn");
                let background = *image.get_pixel(0, 0);
                let centre = *image.get_pixel(80, 60);
                assert_ne!(
                    centre, background,
                    "{name}: the sheet's centre is not drawn"
                );
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn the_anvil_crushes_a_model_that_is_not_the_taxicab() {
    let cow = common::test_model("spot.obj");
    let scene =
        Scene::load_with_model("taxi-anvil", Some(&cow), crusher::assets::Fit::Place).unwrap();
    let taxi = Scene::load("taxi-anvil").unwrap();
    assert!(scene.mesh.name.ends_with("spot.obj"), "{}", scene.mesh.name);
    // Fitted into the taxicab's place: same largest extent, same bottom, same centre.
    let (a, b) = (scene.mesh.bounds(), taxi.mesh.bounds());
    assert!(((a.max - a.min).max_element() - (b.max - b.min).max_element()).abs() < 1e-4);
    assert!((a.min.y - b.min.y).abs() < 1e-4);
    assert!(((a.center() - b.center()) * glam::Vec3::new(1.0, 0.0, 1.0)).length() < 1e-4);

    let (_, world) = scene.simulation.as_ref().unwrap();
    let anvil = world.anvils[0];
    let anvil_bottom = |t: f64| anvil.motion(t).0.y - anvil.half_extent.y;
    // Only what lies under the anvil can meet it (the cow's head sticks out in front).
    let (centre, half) = (anvil.start, anvil.half_extent);
    let under = |p: &glam::DVec3| {
        (p.x - centre.x).abs() < half.x * 0.8 && (p.z - centre.z).abs() < half.z * 0.8
    };
    let top_under = |points: &[glam::DVec3]| {
        points
            .iter()
            .filter(|p| under(p))
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let points: Vec<glam::DVec3> = scene.mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let rest_top = top_under(&points);
    assert!(
        rest_top > anvil.stop_bottom + 0.3,
        "the cow's back ({rest_top}) must stand above where the anvil stops"
    );
    let normals: Vec<glam::DVec3> = scene.mesh.normals.iter().map(|n| n.as_dvec3()).collect();
    let mut sim = scene.new_simulation().unwrap().unwrap();
    let last = scene.frames - 1;
    for k in 1..=last {
        sim.advance_to(k as f64 / scene.fps).unwrap();
    }
    let t = last as f64 / scene.fps;
    let (deformed, _) = crusher::ffd::deform_reference(
        &scene.lattice,
        &sim.palette().unwrap(),
        &points,
        &normals,
        crusher::ffd::NormalMode::Rest,
    )
    .unwrap();
    let top = top_under(&deformed);
    // The anvil has come down to its stop and the cow is pressed flat against it: its back
    // no higher than the anvil's base (a little slack for the proxies' contact radius), and
    // not fallen away below it either.
    assert!((anvil_bottom(t) - anvil.stop_bottom).abs() < 1e-9);
    assert!(
        top < anvil.stop_bottom + 0.15 && top > anvil.stop_bottom - 0.5,
        "the cow's back is at {top}, the anvil's base at {}",
        anvil.stop_bottom
    );
}

#[test]
fn model_replaces_the_scene_model_on_the_four_scene_commands() {
    let Some(ctx) = common::gpu() else { return };
    let beetle = common::test_model("beetle.obj");
    let beetle = beetle.to_str().unwrap();
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_dir("any", "four");
        let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
        let small = ["--size", "96x72"];
        let mut commands: Vec<Vec<String>> = vec![
            vec![
                "animate",
                "--frames",
                "2",
                "--no-gif",
                "--out",
                &out("animate"),
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["render", "--frame", "3", "--out", &out("render.png")]
                .into_iter()
                .map(String::from)
                .collect(),
            vec![
                "compare",
                "--frame",
                "3",
                "--modes",
                "top4,exact",
                "--out",
                &out("cmp"),
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec![
                "profile",
                "--frames",
                "2",
                "--warmup",
                "0",
                "--modes",
                "top4",
                "--out",
                &out("prof"),
            ]
            .into_iter()
            .map(String::from)
            .collect(),
        ];
        for command in &mut commands {
            command.extend(
                ["--scene", "taxi-anvil", "--model", beetle]
                    .into_iter()
                    .chain(small)
                    .map(String::from),
            );
            let args: Vec<&str> = command.iter().map(String::as_str).collect();
            run(&session, &args).unwrap_or_else(|e| panic!("{args:?}: {e}"));
        }
        assert!(dir.join("animate/frame_0001.png").is_file());
        assert!(dir.join("render.png").is_file());
        assert!(dir.join("cmp/metrics.json").is_file());
        assert!(dir.join("prof/profile.json").is_file());
        // The frame is the beetle's, not the taxicab's.
        let taxi = out("taxi.png");
        run(
            &session,
            &[
                "render",
                "--scene",
                "taxi-anvil",
                "--frame",
                "3",
                "--size",
                "96x72",
                "--out",
                &taxi,
            ],
        )
        .unwrap();
        assert_ne!(png(&dir.join("render.png")), png(Path::new(&taxi)));
    }
    common::finish_clean(ctx);
    // The binary says how it fitted the model.
    let dir = common::temp_dir("any", "scale");
    let cow = common::test_model("spot.obj");
    let output = common::crusher_command()
        .args(["render", "--scene", "lander", "--model"])
        .arg(&cow)
        // Turned, the cow fits the lander's preset box (placed, it sticks out: a warning).
        .args(["--fit", "rotate", "--size", "64x48", "--out"])
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("spot.obj fitted into the place of builtin:lander-car: scale"),
        "{stderr}"
    );
}

#[test]
fn debug_views_work_on_scenes() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_dir("any", "views");
        let mut images = Vec::new();
        for view in ["toon", "normals", "influence", "lattice"] {
            let out = dir.join(format!("{view}.png"));
            run(
                &session,
                &[
                    "render",
                    "--scene",
                    "arm",
                    "--frame",
                    "55",
                    "--size",
                    "96x72",
                    "--view",
                    view,
                    "--out",
                    out.to_str().unwrap(),
                ],
            )
            .unwrap();
            images.push((view, png(&out)));
        }
        for (i, (a, image_a)) in images.iter().enumerate() {
            for (b, image_b) in &images[i + 1..] {
                assert_ne!(image_a, image_b, "--view {a} and --view {b} draw the same");
            }
        }
        let frames = dir.join("anim");
        run(
            &session,
            &[
                "animate",
                "--scene",
                "lander",
                "--frames",
                "2",
                "--size",
                "96x72",
                "--view",
                "influence",
                "--cv",
                "0",
                "--no-gif",
                "--out",
                frames.to_str().unwrap(),
            ],
        )
        .unwrap();
        assert!(frames.join("frame_0001.png").is_file());
    }
    common::finish_clean(ctx);
}

#[test]
fn vertices_means_at_least_that_many() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let car = crusher::assets::load_model(Path::new("builtin:lander-car"))
            .unwrap()
            .mesh;
        let counts: Vec<usize> = (0..3)
            .map(|levels| crusher::mesh::generate::subdivide(&car, levels).vertex_count())
            .collect();
        // Just past one level: the next level is the smallest that reaches it.
        let target = counts[1] + 1;
        let dir = common::temp_dir("any", "vertices");
        run(
            &session,
            &[
                "profile",
                "--scene",
                "lander",
                "--vertices",
                &target.to_string(),
                "--frames",
                "1",
                "--warmup",
                "0",
                "--modes",
                "top4",
                "--size",
                "64x48",
                "--no-readback",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .unwrap();
        let profile: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("profile.json")).unwrap())
                .unwrap();
        let vertices = profile["vertices"].as_u64().unwrap() as usize;
        assert_eq!(vertices, counts[2], "asked for at least {target}");
    }
    common::finish_clean(ctx);
}
