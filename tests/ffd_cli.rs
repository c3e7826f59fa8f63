//! `crusher deform` and `crusher analyze` end to end, on the test models, against the
//! exact f64 reference.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

use clap::Parser as _;
use crusher::cli::{Cli, GpuArgs, Session};
use crusher::ffd::file::LatticeFile;
use crusher::ffd::{NormalMode, deform_reference};
use glam::DVec3;

fn run(args: &[&str]) -> crusher::Result<()> {
    let mut argv = vec!["crusher"];
    argv.extend_from_slice(args);
    let cli = Cli::try_parse_from(argv).expect("valid arguments");
    // Validated like every GPU test: a command that opens the device must leave validation and
    // the allocator silent, teardown included.
    let session = Session::new(GpuArgs {
        validate: true,
        device: None,
    });
    let result = crusher::cli::run_in(&session, cli.command);
    let report = session.opened_context().map(|ctx| ctx.validation_report());
    drop(session);
    if let Some(report) = report {
        assert_eq!(report.problems(), 0, "validation reported {report:?}");
    }
    result
}

/// A lattice file with translations, rotations and scales on many CVs (deterministic).
fn random_lattice_file(dir: &Path) -> PathBuf {
    let mut cvs = Vec::new();
    for i in 0..64 {
        let t = i as f64;
        let angle = (t * 0.7).sin() * 0.3;
        let axis = DVec3::new((t * 1.3).cos(), 1.0, (t * 0.4).sin()).normalize();
        let q = glam::DQuat::from_axis_angle(axis, angle);
        cvs.push(serde_json::json!({
            "translate": [(t * 0.9).sin() * 0.4, (t * 1.7).cos() * 0.3, (t * 0.3).sin() * 0.5],
            "rotate": q.to_array(),
            "scale": [1.0 + 0.2 * (t * 0.5).sin(), 1.0 + 0.2 * (t * 0.8).cos(), 1.0],
        }));
    }
    let path = dir.join("random.json");
    std::fs::write(
        &path,
        serde_json::json!({"padding": 0.02, "cvs": cvs}).to_string(),
    )
    .unwrap();
    path
}

fn v_lines(text: &str) -> Vec<DVec3> {
    text.lines()
        .filter(|l| l.starts_with("v "))
        .map(|l| {
            let n: Vec<f64> = l
                .split_whitespace()
                .skip(1)
                .take(3)
                .map(|w| w.parse().unwrap())
                .collect();
            DVec3::new(n[0], n[1], n[2])
        })
        .collect()
}

fn vn_lines(text: &str) -> Vec<DVec3> {
    text.lines()
        .filter(|l| l.starts_with("vn "))
        .map(|l| {
            let n: Vec<f64> = l
                .split_whitespace()
                .skip(1)
                .take(3)
                .map(|w| w.parse().unwrap())
                .collect();
            DVec3::new(n[0], n[1], n[2])
        })
        .collect()
}

#[test]
fn deform_reproduces_the_exact_bezier_deformation_in_file_order() {
    let car = common::test_model("lander-car.obj");
    let dir = common::temp_dir("ffd", "exact");
    let lattice_path = random_lattice_file(&dir);
    let input = std::fs::read_to_string(&car).unwrap();
    let rest = v_lines(&input);
    let (lattice, palette) = LatticeFile::load(&lattice_path)
        .unwrap()
        .resolve("random.json", &rest)
        .unwrap();
    let (expected, _) = deform_reference(
        &lattice,
        &palette,
        &rest,
        &vec![DVec3::Z; rest.len()],
        NormalMode::Rest,
    )
    .unwrap();
    for reference in [false, true] {
        let out = dir.join(format!("car-{reference}.obj"));
        let mut args = vec![
            "deform",
            "--model",
            car.to_str().unwrap(),
            "--lattice",
            lattice_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if reference {
            args.push("--reference");
        }
        run(&args).unwrap();
        let output = std::fs::read_to_string(&out).unwrap();
        let deformed = v_lines(&output);
        assert_eq!(
            deformed.len(),
            rest.len(),
            "the count of v lines is the input's"
        );
        let worst = deformed
            .iter()
            .zip(&expected)
            .map(|(a, b)| (*a - *b).length() / lattice.diagonal())
            .fold(0.0, f64::max);
        // f32 precision: the fast path computes in f32, the reference is printed as f32.
        let bound = if reference { 1e-7 } else { 1e-5 };
        assert!(
            worst < bound,
            "reference {reference}: worst error {worst} of the diagonal"
        );
        // Everything but the v values is byte-identical.
        let strip = |t: &str| {
            t.lines()
                .filter(|l| !l.starts_with("v "))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(strip(&input), strip(&output));
    }
}

#[test]
fn deform_writes_jacobian_normals_and_pruned_modes_differ_from_exact() {
    let car = common::test_model("lander-car.obj");
    let dir = common::temp_dir("ffd", "modes");
    let lattice_path = random_lattice_file(&dir);
    let input = std::fs::read_to_string(&car).unwrap();
    let deform = |blend: &str, normals: &str| {
        let out = dir.join(format!("car-{blend}-{normals}.obj"));
        run(&[
            "deform",
            "--model",
            car.to_str().unwrap(),
            "--lattice",
            lattice_path.to_str().unwrap(),
            "--blend",
            blend,
            "--normals",
            normals,
            "--out",
            out.to_str().unwrap(),
        ])
        .unwrap();
        std::fs::read_to_string(out).unwrap()
    };
    let exact = deform("exact", "jacobian");
    let rest_normals = vn_lines(&input);
    let new_normals = vn_lines(&exact);
    assert_eq!(rest_normals.len(), new_normals.len());
    assert!(new_normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
    assert!(
        rest_normals
            .iter()
            .zip(&new_normals)
            .any(|(a, b)| (*a - *b).length() > 0.01)
    );
    let full = deform("full64", "rest");
    let top4 = deform("top4", "blended");
    let top4_cont = deform("top4-cont", "rest");
    let error = |a: &str, b: &str| {
        v_lines(a)
            .iter()
            .zip(v_lines(b))
            .map(|(p, q)| (*p - q).length())
            .fold(0.0, f64::max)
    };
    assert!(
        error(&exact, &full) < 1e-4,
        "full64 equals exact on the CPU"
    );
    assert!(error(&exact, &top4) > 1e-3, "top-4 pruning costs accuracy");
    assert!(
        error(&top4, &top4_cont) > 1e-4,
        "continuous pruning differs from renormalised"
    );
    assert_eq!(
        vn_lines(&full),
        rest_normals,
        "rest normals leave vn lines alone"
    );
}

#[test]
fn deform_handles_every_test_model() {
    let dir = common::temp_dir("ffd", "models");
    let lattice_path = random_lattice_file(&dir);
    for name in ["beetle.obj", "spot.obj", "teapot.obj"] {
        let model = common::test_model(name);
        let out = dir.join(name);
        run(&[
            "deform",
            "--model",
            model.to_str().unwrap(),
            "--lattice",
            lattice_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .unwrap();
        let before = v_lines(&std::fs::read_to_string(&model).unwrap());
        let after = v_lines(&std::fs::read_to_string(&out).unwrap());
        assert_eq!(before.len(), after.len(), "{name}");
        // Every vertex where the f64 reference puts it (the default exact blend is the fast
        // f32 deformer, written at OBJ precision).
        let points: Vec<DVec3> = before.clone();
        let (lattice, palette) = crusher::ffd::file::LatticeFile::load(&lattice_path)
            .unwrap()
            .resolve("random.json", &points)
            .unwrap();
        let normals = vec![DVec3::Z; points.len()];
        let (expected, _) = crusher::ffd::deform_reference(
            &lattice,
            &palette,
            &points,
            &normals,
            crusher::ffd::NormalMode::Rest,
        )
        .unwrap();
        let worst = after
            .iter()
            .zip(&expected)
            .map(|(a, e)| (*a - *e).length())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-5 * lattice.diagonal(),
            "{name}: {worst} from the reference"
        );
        assert!(
            before
                .iter()
                .zip(&after)
                .any(|(a, b)| (*a - *b).length() > 1e-3),
            "{name} moved"
        );
    }
}

#[test]
fn deform_rejects_bad_input_clearly() {
    let car = common::test_model("lander-car.obj");
    let dir = common::temp_dir("ffd", "bad");
    let nan = dir.join("nan.json");
    std::fs::write(
        &nan,
        r#"{"cvs": [{"translate": [0, 1, 0]}, {"scale": [1, 1e999, 1]}]}"#,
    )
    .unwrap();
    let unknown = dir.join("unknown.json");
    std::fs::write(&unknown, r#"{"dims": [4, 4, 4], "extra": 1}"#).unwrap();
    let car = car.to_str().unwrap();
    let out = dir.join("out.obj");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                nan.to_str().unwrap(),
                "--out",
                out,
            ],
            "cvs[1].scale",
        ),
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                unknown.to_str().unwrap(),
                "--out",
                out,
            ],
            "extra",
        ),
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                "/nonexistent.json",
                "--out",
                out,
            ],
            "/nonexistent.json",
        ),
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                "lander",
                "--out",
                "x.txt",
            ],
            "must end in .obj",
        ),
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                "lander",
                "--blend",
                "top4",
                "--reference",
                "--out",
                out,
            ],
            "--reference",
        ),
        (
            vec![
                "deform",
                "--model",
                car,
                "--lattice",
                "lander",
                "--blend",
                "top4",
                "--normals",
                "jacobian",
                "--out",
                out,
            ],
            "jacobian",
        ),
    ];
    for (args, expected) in cases {
        let error = run(&args).unwrap_err().to_string();
        assert!(
            error.contains(expected),
            "{args:?}: `{error}` should mention `{expected}`"
        );
    }
    assert!(!Path::new(out).exists(), "no output for a failed deform");
    for bad in [
        ["--blend", "top0"],
        ["--blend", "fast"],
        ["--normals", "recompute"],
    ] {
        let argv = [
            "crusher",
            "deform",
            "--model",
            car,
            "--lattice",
            "lander",
            "--out",
            out,
            bad[0],
            bad[1],
        ];
        assert!(Cli::try_parse_from(argv).is_err(), "{bad:?}");
    }
}

#[test]
fn analyze_prints_the_pruning_table_for_the_lander_car() {
    let car = common::test_model("lander-car.obj");
    let dir = common::temp_dir("ffd", "analyze");
    run(&[
        "analyze",
        "--model",
        car.to_str().unwrap(),
        "--lattice",
        "lander",
        "--out",
        dir.to_str().unwrap(),
    ])
    .unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("analysis.json")).unwrap()).unwrap();
    assert_eq!(json["vertices"], 508);
    let top4 = json["mass"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["k"] == 4)
        .unwrap();
    // lander-scene / DESIGN.md: on the demo car top-4 keeps ~54% (min ~26%).
    let mean = top4["mean"].as_f64().unwrap();
    let min = top4["min"].as_f64().unwrap();
    assert!(
        (mean - 0.54).abs() < 0.02 && (min - 0.26).abs() < 0.02,
        "top-4 mean {mean} min {min}"
    );
    let chart = image::open(dir.join("pruning.png")).unwrap();
    assert!(chart.width() > 600);
}

#[test]
fn generate_writes_meshes_that_load_back_at_the_requested_size() {
    let dir = common::temp_dir("ffd", "generate");
    let ellipsoid = dir.join("ellipsoid.obj");
    run(&[
        "generate",
        "--vertices",
        "5000",
        "--out",
        ellipsoid.to_str().unwrap(),
    ])
    .unwrap();
    let loaded = crusher::assets::load_model(&ellipsoid).unwrap().mesh;
    assert!(
        loaded.vertex_count() >= 5000 && loaded.vertex_count() < 5400,
        "{}",
        loaded.vertex_count()
    );
    assert!(dir.join("ellipsoid.mtl").exists());

    let car = common::test_model("lander-car.obj");
    let original = crusher::assets::load_model(&car).unwrap().mesh;
    let dense = dir.join("dense-car.obj");
    run(&[
        "generate",
        "--vertices",
        "20000",
        "--shape",
        "subdivide",
        "--like",
        car.to_str().unwrap(),
        "--out",
        dense.to_str().unwrap(),
    ])
    .unwrap();
    let subdivided = crusher::assets::load_model(&dense).unwrap().mesh;
    // The fewest levels (each quadruples the triangles) that give at least 20k vertices.
    let levels = (1..=8)
        .find(|&l| {
            crusher::mesh::generate::subdivide(&original, l).triangle_count()
                == subdivided.triangle_count()
        })
        .expect("a whole number of levels");
    let vertices = |l| crusher::mesh::generate::subdivide(&original, l).vertex_count();
    assert!(
        vertices(levels) >= 20_000 && vertices(levels - 1) < 20_000,
        "{levels} levels: {} vertices, one fewer {}",
        vertices(levels),
        vertices(levels - 1)
    );
    let (a, b) = (original.bounds(), subdivided.bounds());
    assert!((a.min - b.min).length() < 1e-4 && (a.max - b.max).length() < 1e-4);

    let err = run(&[
        "generate",
        "--vertices",
        "10",
        "--out",
        dir.join("x.ply").to_str().unwrap(),
    ])
    .unwrap_err()
    .to_string();
    assert!(err.contains("x.ply") && err.contains(".obj"), "{err}");
    let err = run(&[
        "generate",
        "--vertices",
        "0",
        "--out",
        dir.join("y.obj").to_str().unwrap(),
    ])
    .unwrap_err()
    .to_string();
    assert!(err.contains("--vertices 0"), "{err}");
    assert!(!dir.join("y.obj").exists());
}

/// `--repeat N` deforms N times after warm-up on every backend, says so, reports the GPU's
/// one-time setup apart, and writes what one deformation writes.
#[test]
fn deform_repeat_times_every_backend_and_changes_no_output() {
    let car = common::test_model("lander-car.obj");
    let dir = common::temp_dir("ffd", "repeat");
    let lattice_path = random_lattice_file(&dir);
    let gpu_here = common::gpu().is_some();
    for (backend, blend) in [
        ("cpu", "exact"),
        ("cpu", "top4"),
        ("gpu", "exact"),
        ("gpu", "top4"),
    ] {
        if backend == "gpu" && !gpu_here {
            continue;
        }
        let mut outputs = Vec::new();
        for repeat in ["1", "3"] {
            let out = dir.join(format!("car-{backend}-{blend}-{repeat}.obj"));
            let output = common::crusher_command()
                .args([
                    "deform",
                    "--backend",
                    backend,
                    "--blend",
                    blend,
                    "--repeat",
                    repeat,
                ])
                .args(["--model", car.to_str().unwrap()])
                .args(["--lattice", lattice_path.to_str().unwrap()])
                .args(["--out", out.to_str().unwrap()])
                .output()
                .unwrap();
            common::assert_clean_run(&output);
            let log = String::from_utf8_lossy(&output.stderr).into_owned();
            let line = log.lines().find(|l| l.contains("deformed")).unwrap();
            assert_eq!(
                line.contains("median of 3 after warm-up"),
                repeat == "3",
                "{backend} {blend} --repeat {repeat}: {line}"
            );
            assert_eq!(
                line.contains("one-time setup"),
                backend == "gpu",
                "{backend} {blend}: {line}"
            );
            outputs.push(std::fs::read(&out).unwrap());
        }
        assert!(
            outputs[0] == outputs[1],
            "{backend} {blend}: --repeat changed the output"
        );
    }
}

#[test]
fn deform_writes_the_mtl_its_obj_refers_to() {
    let dir = common::temp_dir("ffd_cli", "mtl");
    // A built-in's MTL lives in the binary: it is written beside the deformed OBJ.
    let out = dir.join("car.obj");
    run(&[
        "deform",
        "--model",
        "builtin:lander-car",
        "--lattice",
        "lander",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let obj = std::fs::read_to_string(&out).unwrap();
    assert!(obj.contains("mtllib lander-car.mtl"));
    let mtl = std::fs::read_to_string(dir.join("lander-car.mtl")).unwrap();
    assert!(mtl.contains("newmtl"), "{mtl}");
    // The copy loads with the same colours as the built-in.
    let copy = crusher::assets::load_model(&out).unwrap();
    let builtin = crusher::assets::load_model(Path::new("builtin:lander-car")).unwrap();
    assert_eq!(copy.mesh.materials, builtin.mesh.materials);
    // A different file of that name is the user's: it is left as it is.
    std::fs::write(dir.join("lander-car.mtl"), "newmtl mine\nKd 1 0 0\n").unwrap();
    run(&[
        "deform",
        "--model",
        "builtin:lander-car",
        "--lattice",
        "lander",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.join("lander-car.mtl")).unwrap(),
        "newmtl mine\nKd 1 0 0\n"
    );
    // Without a lattice, an OBJ has nothing to be deformed by.
    let error = run(&[
        "deform",
        "--model",
        "builtin:taxi",
        "--out",
        dir.join("t.obj").to_str().unwrap(),
    ])
    .unwrap_err()
    .to_string();
    assert!(error.contains("--lattice: give a lattice file"), "{error}");
    assert!(!dir.join("t.obj").exists());
}
