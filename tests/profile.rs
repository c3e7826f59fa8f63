//! `crusher profile` end to end on lavapipe: every mode runs interleaved, the table, CSV, JSON
//! and charts agree with each other and with the requested frames, vertex-shader counts come
//! from pipeline statistics, and bad options fail before anything is written.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use common::run_cli as run;

use crusher::cli::Session;

const MODES: [&str; 8] = [
    "rest",
    "rest-merged",
    "top4",
    "top4+prepass",
    "full64",
    "full64+storage",
    "exact",
    "cpu",
];

#[test]
fn profile_writes_consistent_csv_json_and_chart() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_path("profile", "all");
        let modes = MODES.join(",");
        run(
            &session,
            &[
                "profile",
                "--scene",
                "taxi-anvil",
                "--modes",
                &modes,
                "--frames",
                "3",
                "--warmup",
                "1",
                "--size",
                "160x120",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .unwrap();

        // CSV: one row per measured frame and mode, frames after the warm-up, interleaved.
        let csv = std::fs::read_to_string(dir.join("profile.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(&header[..2], &["frame", "mode"]);
        for phase in [
            "simulate_ms",
            "upload_ms",
            "record_ms",
            "wait_ms",
            "readback_ms",
            "encode_ms",
            "total_ms",
        ] {
            assert!(header.contains(&phase), "CSV lacks {phase}: {header:?}");
        }
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 3 * MODES.len());
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row.len(), header.len());
            assert_eq!(row[0], (1 + i / MODES.len()).to_string(), "frame order");
            assert_eq!(row[1], MODES[i % MODES.len()], "modes interleave");
            let total: f64 = row[header.iter().position(|h| *h == "total_ms").unwrap()]
                .parse()
                .unwrap();
            assert!(total > 0.0 && total.is_finite());
            // Pipeline statistics are on lavapipe: every frame counts its vertex shaders.
            let vs: u64 = row[header.iter().position(|h| *h == "vs_invocations").unwrap()]
                .parse()
                .unwrap();
            assert!(vs > 0);
        }

        // JSON: the same modes, medians between min and max, the environment named.
        let profile = common::json(&dir.join("profile.json"));
        assert_eq!(profile["scene"], "taxi-anvil");
        assert_eq!(profile["frames"], 3);
        assert_eq!(profile["width"], 160);
        let env = &profile["environment"];
        for field in ["cpu", "device", "driver"] {
            assert!(
                env[field].as_str().is_some_and(|s| !s.is_empty()),
                "environment.{field} missing: {env}"
            );
        }
        let modes = profile["modes"].as_array().unwrap();
        // The meshes each surface pass draws: the taxicab and the anvil.
        let scene = crusher::scene::Scene::load("taxi-anvil").unwrap();
        let (_, world) = scene.simulation.as_ref().unwrap();
        let anvil =
            crusher::mesh::generate::anvil(glam::Vec3::ZERO, world.anvils[0].half_extent.as_vec3());
        let indices_per_vertex = (scene.mesh.indices.len() + anvil.indices.len()) as f64
            / (scene.mesh.vertex_count() + anvil.vertex_count()) as f64;
        assert_eq!(modes.len(), MODES.len());
        for (m, name) in modes.iter().zip(MODES) {
            assert_eq!(m["mode"], name);
            let phases = m["phases"].as_array().unwrap();
            let total = phases.iter().find(|p| p[0] == "total").unwrap();
            let (min, median, max) = (
                total[1]["min"].as_f64().unwrap(),
                total[1]["median"].as_f64().unwrap(),
                total[1]["max"].as_f64().unwrap(),
            );
            assert!(
                min <= median && median <= max,
                "{name}: {min} {median} {max}"
            );
            // Each unique vertex runs the vertex shader at least once per surface pass, and
            // each index at most once (the post-transform cache only saves invocations).
            let per_vertex = m["invocations_per_vertex"].as_f64().unwrap();
            assert!(
                (1.0..=indices_per_vertex).contains(&per_vertex),
                "{name}: {per_vertex} (at most {indices_per_vertex})"
            );
        }
        let (before, after) = (
            profile["cache_before"].as_f64().unwrap(),
            profile["cache_after"].as_f64().unwrap(),
        );
        assert!(
            after <= before,
            "vertex-cache ordering made it worse: {before} -> {after}"
        );

        let chart = image::open(dir.join("profile.png")).unwrap();
        assert!(chart.width() >= 640 && chart.height() >= 300);
        let _ = std::fs::remove_dir_all(&dir);
    }
    common::finish_clean(ctx);
}

#[test]
fn sweep_measures_each_vertex_count() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let dir = common::temp_path("profile", "sweep");
        run(
            &session,
            &[
                "profile",
                "--scene",
                "taxi-anvil",
                "--modes",
                "top4,exact",
                "--frames",
                "2",
                "--warmup",
                "0",
                "--size",
                "96x72",
                "--shape",
                "ellipsoid",
                "--sweep-vertices",
                "1000,5000",
                "--no-readback",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .unwrap();
        let sweep = common::json(&dir.join("sweep.json"));
        let points = sweep.as_array().unwrap();
        assert_eq!(points.len(), 2);
        let counts: Vec<u64> = points
            .iter()
            .map(|p| p["vertices"].as_u64().unwrap())
            .collect();
        // An ellipsoid of at least N vertices, and not far above it.
        assert!(counts[0] >= 1000 && counts[0] < 1500, "{counts:?}");
        assert!(counts[1] >= 5000 && counts[1] < 6500, "{counts:?}");
        for p in points {
            let medians = p["median_ms"].as_array().unwrap();
            assert_eq!(medians.len(), 2);
            assert!(medians.iter().all(|m| m[1].as_f64().unwrap() > 0.0));
        }
        assert!(image::open(dir.join("sweep.png")).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
    common::finish_clean(ctx);
}

#[test]
fn bad_options_fail_before_writing() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        // `--modes` is parsed by clap: a bad list is an argument error, before anything runs.
        for (modes, needle) in [("top5", "top5"), ("top4+turbo", "+turbo"), (",", "--modes")] {
            let dir = common::temp_path("profile", "bad-modes");
            let argv = [
                "crusher",
                "profile",
                "--scene",
                "taxi-anvil",
                "--modes",
                modes,
                "--out",
                dir.to_str().unwrap(),
            ];
            let err = <crusher::cli::Cli as clap::Parser>::try_parse_from(argv)
                .expect_err(needle)
                .to_string();
            assert!(
                err.contains(needle),
                "--modes {modes}: `{err}` does not name `{needle}`"
            );
            assert!(!dir.exists(), "--modes {modes} left {}", dir.display());
        }
        let cases: [(&[&str], &str); 3] = [
            (&["--frames", "0"], "--frames 0"),
            (&["--vertices", "0"], "--vertices 0"),
            (&["--sweep-vertices", "100,0"], "--sweep-vertices 0"),
        ];
        for (i, (extra, needle)) in cases.iter().enumerate() {
            let dir = common::temp_path("profile", &format!("bad-{i}"));
            let mut args = vec![
                "profile",
                "--scene",
                "taxi-anvil",
                "--out",
                dir.to_str().unwrap(),
            ];
            args.extend_from_slice(extra);
            let err = run(&session, &args).expect_err(needle).to_string();
            assert!(
                err.contains(needle),
                "{extra:?}: `{err}` does not name `{needle}`"
            );
            assert!(!dir.exists(), "{extra:?} left {}", dir.display());
        }
        let dir = common::temp_path("profile", "no-scene");
        let err = run(
            &session,
            &[
                "profile",
                "--scene",
                "no-such-scene",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
        .expect_err("unknown scene")
        .to_string();
        assert!(err.contains("no-such-scene"), "{err}");
        assert!(!dir.exists());
    }
    common::finish_clean(ctx);
}

/// A short soak in its own process (other tests' threads would move this one's memory): after
/// the warm-up, resident memory stays flat, and validation and the allocator stay silent.
#[test]
fn resident_memory_stays_flat_through_a_long_profile() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_path("profile", "soak");
    let output = common::crusher_command()
        .args([
            "-q",
            "profile",
            "--scene",
            "lander",
            "--modes",
            "top4,exact",
            "--frames",
            "1500",
            "--warmup",
            "50",
            "--size",
            "96x72",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    let profile = common::json(&dir.join("profile.json"));
    let memory = &profile["memory"];
    let after_warmup = memory["after_warmup_kib"].as_f64().unwrap();
    let end = memory["end_kib"].as_f64().unwrap();
    let growth = (end / after_warmup - 1.0) * 100.0;
    assert!(growth < 5.0, "resident memory grew {growth:.2}%: {memory}");
    let _ = std::fs::remove_dir_all(&dir);
}
