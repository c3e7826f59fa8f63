//! Mesh loading on the real test models (`tests/data/models`, the built-in car) and on broken files.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

use crusher::mesh::load_obj;

#[test]
fn lander_car_loads_as_the_scene_notes_describe() {
    let path = common::test_model("lander-car.obj");
    let loaded = load_obj(&path).unwrap();
    let mesh = &loaded.mesh;
    assert_eq!(loaded.scan.positions.len(), 508);
    assert_eq!(loaded.scan.normals.len(), 787);
    assert_eq!(mesh.triangle_count(), 1003);
    assert_eq!(mesh.materials.len(), 3);
    let colors: Vec<[f32; 3]> = mesh.materials.iter().map(|m| m.color).collect();
    assert!(colors.contains(&[1.0, 1.0, 0.0]), "{colors:?}");
    let b = mesh.bounds();
    assert!(
        (b.min.x + 2.6006).abs() < 1e-3 && (b.max.z - 5.4434).abs() < 1e-3,
        "{b:?}"
    );
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
}

#[test]
fn beetle_with_missing_mtl_warns_and_loads() {
    let path = common::test_model("beetle.obj");
    let loaded = load_obj(&path).unwrap();
    assert!(
        loaded.warnings.iter().any(|w| w.contains("not found")),
        "{:?}",
        loaded.warnings
    );
    assert_eq!(
        loaded.mesh.materials.last().unwrap().color,
        crusher::mesh::DEFAULT_COLOR
    );
    assert!(loaded.mesh.triangle_count() >= 2000);
}

#[test]
fn models_without_normals_get_unit_smooth_normals() {
    for name in ["spot.obj", "teapot.obj"] {
        let path = common::test_model(name);
        let mesh = load_obj(&path).unwrap().mesh;
        assert!(mesh.triangle_count() > 5000, "{name}");
        for n in &mesh.normals {
            assert!((n.length() - 1.0).abs() < 1e-4, "{name}: normal {n}");
        }
        // Smooth normals point outwards on these closed-ish models: on average they agree
        // with the direction from the centre.
        let center = mesh.bounds().center();
        let agreement: f32 = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .map(|(p, n)| (*p - center).normalize_or_zero().dot(*n))
            .sum::<f32>()
            / mesh.vertex_count() as f32;
        assert!(
            agreement > 0.3,
            "{name}: normals point inwards? ({agreement})"
        );
    }
}

#[test]
fn broken_files_give_errors_that_name_file_and_line() {
    let dir = common::temp_dir("mesh", "broken");
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let cases: Vec<(PathBuf, &str)> = vec![
        (write("empty.obj", ""), "no triangles"),
        (
            write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
            "nan.obj:2",
        ),
        (
            write("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 -inf 0\nf 1 2 3\n"),
            "inf.obj:3",
        ),
        (
            write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"),
            "range.obj:4",
        ),
        (
            write(
                "normal.obj",
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n",
            ),
            "normal 1",
        ),
        (write("word.obj", "v 0 0 zero\n"), "word.obj:1"),
        (write("binary.obj", "v 0 0 0\n\u{0}\u{ff}"), "binary.obj"),
    ];
    // A file that is not UTF-8.
    std::fs::write(dir.join("latin1.obj"), b"v 0 0 0 # caf\xe9\n").unwrap();
    for (path, expected) in &cases {
        let error = load_obj(path).unwrap_err().to_string();
        assert!(
            error.contains(expected),
            "{}: `{error}` should mention `{expected}`",
            path.display()
        );
    }
    let error = load_obj(&dir.join("latin1.obj")).unwrap_err().to_string();
    assert!(error.contains("not UTF-8"), "{error}");
    let error = load_obj(Path::new("/nonexistent/x.obj"))
        .unwrap_err()
        .to_string();
    assert!(error.contains("/nonexistent/x.obj"), "{error}");
}

#[test]
fn tobj_panic_input_is_an_error() {
    let dir = common::temp_dir("mesh", "mtl");
    std::fs::write(dir.join("m.mtl"), "newmtl a\nKa 1 0\n").unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    )
    .unwrap();
    let error = load_obj(&dir.join("m.obj")).unwrap_err().to_string();
    assert!(error.contains("m.mtl:2"), "{error}");
}

#[test]
fn short_faces_are_dropped_with_a_warning() {
    let dir = common::temp_dir("mesh", "short");
    let path = dir.join("s.obj");
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nf 1 2 3\n").unwrap();
    let loaded = load_obj(&path).unwrap();
    assert_eq!(loaded.mesh.triangle_count(), 1);
    assert!(
        loaded.warnings.iter().any(|w| w.contains("line 4")),
        "{:?}",
        loaded.warnings
    );
}
