//! `crusher compare` end to end: every output exists and parses, identical images give zero
//! error, a size mismatch is a clear error, and pruned-against-exact vertex error on the demo car
//! agrees with `analyze` for the same lattice.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use common::run_cli as run;

use crusher::cli::Session;
use crusher::player::{Player, PlayerOverrides};
use crusher::render::Readback;
use crusher::scene::Scene;

#[test]
fn scene_compare_writes_every_output() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_dir("compare", "scene");
        run(
            &session,
            &[
                "compare",
                "--scene",
                "taxi-anvil",
                "--frame",
                "70",
                "--modes",
                "top4,top4-cont,full64,exact",
                "--size",
                "200x150",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .unwrap();
        for mode in ["top4", "top4-cont", "full64", "exact"] {
            for suffix in ["", "-vertex-error"] {
                let image = image::open(dir.join(format!("{mode}{suffix}.png"))).unwrap();
                assert!(image.width() == 200, "{mode}{suffix}");
            }
            if mode != "top4" {
                for suffix in ["-absdiff", "-signed"] {
                    image::open(dir.join(format!("{mode}{suffix}.png"))).unwrap();
                }
            }
        }
        let montage = image::open(dir.join("montage.png")).unwrap();
        assert!(montage.width() == 800 && montage.height() > 3 * 150);
        let metrics = common::json(&dir.join("metrics.json"));
        let modes = metrics["modes"].as_array().unwrap();
        assert_eq!(modes.len(), 4);
        assert!(
            modes[0]["image"].is_null(),
            "the first mode is the reference"
        );
        let vertex = |i: usize| modes[i]["vertex"]["max"].as_f64().unwrap();
        assert!(vertex(0) > 1e-3, "top4 is not exact");
        assert!(vertex(2) < 1e-5 && vertex(3) < 1e-5, "full64 and exact are");
        assert!(modes[3]["image"]["rmse"].as_f64().unwrap() > 0.0);
        // A sweep over frames writes CSV and a chart.
        let sweep = common::temp_dir("compare", "sweep");
        run(
            &session,
            &[
                "compare",
                "--scene",
                "taxi-anvil",
                "--frames",
                "40..43",
                "--modes",
                "top4,exact",
                "--size",
                "120x90",
                "--out",
                sweep.to_str().unwrap(),
            ],
        )
        .unwrap();
        let csv = std::fs::read_to_string(sweep.join("metrics.csv")).unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 4 * 2,
            "a header and a row per frame and mode"
        );
        assert!(csv.lines().skip(1).all(|l| l.split(',').count() == 13));
        image::open(sweep.join("error-over-time.png")).unwrap();
        assert_eq!(
            common::json(&sweep.join("metrics.json"))
                .as_array()
                .unwrap()
                .len(),
            4
        );
        // A second comparison into the first's folder leaves none of the first's modes: the
        // folder is this run's (a file of another name stays).
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        run(
            &session,
            &[
                "compare",
                "--scene",
                "taxi-anvil",
                "--frame",
                "70",
                "--modes",
                "top8,exact",
                "--size",
                "120x90",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                "exact-absdiff.png",
                "exact-signed.png",
                "exact-vertex-error.png",
                "exact.png",
                "metrics.json",
                "montage.png",
                "notes.txt",
                "top8-vertex-error.png",
                "top8.png"
            ]
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn image_compare_of_identical_images_is_zero_and_sizes_must_match() {
    let session = Session::new(crusher::cli::GpuArgs {
        validate: true,
        device: None,
    });
    let dir = common::temp_dir("compare", "images");
    let a = dir.join("a.png");
    let b = dir.join("b.png");
    let small = dir.join("small.png");
    let mut picture = image::RgbImage::from_pixel(40, 30, image::Rgb([200, 180, 20]));
    picture.put_pixel(5, 5, image::Rgb([0, 0, 0]));
    picture.save(&a).unwrap();
    picture.save(&b).unwrap();
    image::RgbImage::new(20, 30).save(&small).unwrap();
    let out = dir.join("same");
    run(
        &session,
        &[
            "compare",
            "--images",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let m = &common::json(&out.join("metrics.json"))["modes"][0]["image"];
    assert_eq!(m["rmse"], 0.0);
    assert!(m["psnr_db"].is_null(), "infinite PSNR is written as null");
    assert_eq!(m["flip_mean"], 0.0);
    for file in ["absdiff.png", "signed.png", "montage.png"] {
        image::open(out.join(file)).unwrap();
    }
    let error = run(
        &session,
        &[
            "compare",
            "--images",
            a.to_str().unwrap(),
            small.to_str().unwrap(),
            "--out",
            dir.join("bad").to_str().unwrap(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("40x30") && error.contains("20x30") && error.contains("same size"),
        "{error}"
    );
    let error = run(
        &session,
        &[
            "compare",
            "--images",
            a.to_str().unwrap(),
            "/nonexistent.png",
            "--out",
            dir.join("bad").to_str().unwrap(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("/nonexistent.png"), "{error}");
    let error = run(
        &session,
        &["compare", "--out", dir.join("bad").to_str().unwrap()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("--scene") && error.contains("--images"),
        "{error}"
    );
}

#[test]
fn pruned_vertex_error_on_the_lander_car_matches_analyze() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::load("lander").unwrap();
        let mut player = Player::new(
            &ctx,
            scene,
            PlayerOverrides {
                size: Some([64, 48]),
                ..PlayerOverrides::default()
            },
        )
        .unwrap();
        player.advance(40).unwrap();
        let exact = player.exact_surface().unwrap();
        let settings = crusher::ffd::DeformSettings {
            capture: true,
            ..crusher::ffd::DeformSettings::default()
        };
        let style = player.style;
        let captured = player
            .render_with(settings, &style, Readback::Skip)
            .unwrap()
            .captured
            .unwrap();
        let diagonal = player.scene.lattice.diagonal();
        let (_, gpu) = crusher::report::metrics::vertex_metrics(&captured, &exact, diagonal);
        assert!(
            gpu.max > 1e-4,
            "top-4 pruning costs something mid-bounce: {}",
            gpu.max
        );
        // `analyze`, on the same vertices and this frame's lattice, with f64 pruned weights.
        let points: Vec<glam::DVec3> = player
            .mesh()
            .positions
            .iter()
            .map(|p| p.as_dvec3())
            .collect();
        let report = crusher::report::pruning::analyze(
            "car",
            &player.scene.lattice,
            &points,
            Some(("frame", player.palette())),
        )
        .unwrap();
        let row = report
            .errors
            .iter()
            .find(|r| r.deformation == "frame" && r.k == 4 && r.mode == "renormalized")
            .unwrap();
        // They differ only by the GPU's UNORM16 weights and f32 arithmetic.
        let relative = (gpu.max - row.max).abs() / row.max;
        assert!(
            relative < 0.01,
            "compare {} vs analyze {}",
            gpu.max,
            row.max
        );
    }
    common::finish_clean(ctx);
}
