//! crusher against the FFD peers themselves: reference deformations produced by Blender's own
//! Lattice modifier (`tests/data/peers/blender/`, made by `tests/data/peers/blender_lattice.py`
//! with Blender 3.4.1), every basis, rotated boxes, points inside and outside the box, a
//! strength and Blender's "Outside" rule; and by PyGeM's own FFD from `.prm` files
//! (`tests/data/peers/pygem/`, made by `tests/data/peers/pygem_ffd.py`). Each case must match on
//! the CPU (the f64 reference and the `cpu` mode's deformer) and on the GPU (`full64` with all
//! stored weights, 64 with their indices past 64 CVs, with and without the pre-pass; and `exact`, which evaluates the basis per vertex in the vertex shader and
//! in the compute pre-pass) to 1e-5 of the box diagonal.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

use crusher::ffd::file::LatticeFile;
use crusher::ffd::{FastDeformer, NormalMode, deform_reference};
use crusher::mesh::SurfaceVertex;
use glam::{DVec3, Vec3};

/// The tolerance the issue sets: 1e-5 of the box diagonal (Blender computes in f32).
const TOLERANCE: f64 = 1e-5;

struct Case {
    name: String,
    lattice: String,
    points: Vec<DVec3>,
    deformed: Vec<DVec3>,
}

fn cases(dir: &str) -> Vec<Case> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/peers")
        .join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no reference data in {}", dir.display());
    files
        .iter()
        .map(|path| {
            let value = common::json(path);
            let vectors = |key: &str| -> Vec<DVec3> {
                value[key]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| {
                        let c: Vec<f64> = p
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|x| x.as_f64().unwrap())
                            .collect();
                        DVec3::new(c[0], c[1], c[2])
                    })
                    .collect()
            };
            Case {
                name: value["name"].as_str().unwrap().to_string(),
                lattice: value["lattice"].to_string(),
                points: vectors("points"),
                deformed: vectors("deformed"),
            }
        })
        .collect()
}

fn worst(a: &[DVec3], b: &[DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max)
}

#[test]
fn the_cpu_deformers_match_blenders_lattice_modifier() {
    for case in cases("blender") {
        let (lattice, palette) = LatticeFile::parse(&case.name, &case.lattice)
            .unwrap()
            .resolve(&case.name, &case.points)
            .unwrap();
        let diagonal = lattice.diagonal();
        let normals = vec![DVec3::Z; case.points.len()];
        let (reference, _) =
            deform_reference(&lattice, &palette, &case.points, &normals, NormalMode::Rest).unwrap();
        let error = worst(&reference, &case.deformed) / diagonal;
        eprintln!("{}: reference {error:.2e} of the diagonal", case.name);
        assert!(
            error <= TOLERANCE,
            "{}: reference off by {error:.2e} of the diagonal",
            case.name
        );

        let rest: Vec<SurfaceVertex> = case
            .points
            .iter()
            .map(|p| SurfaceVertex {
                position: p.as_vec3().to_array(),
                normal: [0.0, 0.0, 1.0],
            })
            .collect();
        let mut out = rest.clone();
        FastDeformer::new(&lattice, &palette)
            .unwrap()
            .deform_into(&rest, NormalMode::Rest, &mut out)
            .unwrap();
        let fast: Vec<DVec3> = out
            .iter()
            .map(|v| Vec3::from(v.position).as_dvec3())
            .collect();
        let error = worst(&fast, &case.deformed) / diagonal;
        eprintln!("{}: cpu mode {error:.2e}", case.name);
        assert!(
            error <= TOLERANCE,
            "{}: cpu mode off by {error:.2e} of the diagonal",
            case.name
        );
        // The peer really moved the points: a test that cannot fail proves nothing.
        assert!(
            worst(&case.points, &case.deformed) / diagonal > 1e-3,
            "{}",
            case.name
        );
    }
}

/// The points as an OBJ (a triangle per three points) for `crusher deform`.
fn write_obj(points: &[DVec3], path: &Path) {
    let mut text = String::new();
    for p in points {
        text.push_str(&format!("v {:?} {:?} {:?}\n", p.x, p.y, p.z));
    }
    for t in 0..points.len() / 3 {
        text.push_str(&format!("f {} {} {}\n", 3 * t + 1, 3 * t + 2, 3 * t + 3));
    }
    std::fs::write(path, text).unwrap();
}

fn read_obj_positions(path: &Path) -> Vec<DVec3> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            DVec3::new(c[0], c[1], c[2])
        })
        .collect()
}

/// `crusher deform --backend gpu` of `model` by `lattice` with `blend` options (a clean run),
/// and the deformed positions it wrote to `out`.
fn gpu_deform(model: &Path, lattice: &Path, blend: &[&str], out: &Path) -> Vec<DVec3> {
    let output = common::crusher_command()
        .args(["deform", "--backend", "gpu"])
        .args(blend)
        .arg("--model")
        .arg(model)
        .arg("--lattice")
        .arg(lattice)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    read_obj_positions(out)
}

#[test]
fn the_gpu_matches_blenders_lattice_modifier_with_all_weights() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("peers", "blender-gpu");
    for case in cases("blender") {
        let (lattice, _) = LatticeFile::parse(&case.name, &case.lattice)
            .unwrap()
            .resolve(&case.name, &case.points)
            .unwrap();
        let model = dir.join(format!("{}.obj", case.name));
        let lattice_file = dir.join(format!("{}.json", case.name));
        let out = dir.join(format!("{}-gpu.obj", case.name));
        write_obj(&case.points, &model);
        std::fs::write(&lattice_file, &case.lattice).unwrap();
        // Sixteen attributes hold 64 weights; bigger lattices keep theirs in a storage buffer.
        let path = if lattice.cv_count() <= 64 {
            "attributes"
        } else {
            "storage"
        };
        for blend in [
            vec!["--blend", "full64", "--full64-path", path],
            vec!["--blend", "full64", "--full64-path", path, "--prepass"],
            vec!["--blend", "exact"],
            vec!["--blend", "exact", "--prepass"],
        ] {
            let gpu = gpu_deform(&model, &lattice_file, &blend, &out);
            let error = worst(&gpu, &case.deformed) / lattice.diagonal();
            eprintln!("{}: gpu {} {error:.2e}", case.name, blend.join(" "));
            assert!(
                error <= TOLERANCE,
                "{}: GPU {} off by {error:.2e} of the diagonal",
                case.name,
                blend.join(" ")
            );
        }
    }
}

#[test]
fn prm_files_load_directly_and_deform_as_pygem_does() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/peers/pygem");
    for case in cases("pygem") {
        let prm = dir.join(format!("{}.prm", case.name));
        let file = LatticeFile::load(&prm).unwrap();
        let (lattice, palette) = file.resolve(&case.name, &case.points).unwrap();
        let normals = vec![DVec3::Z; case.points.len()];
        let (reference, _) =
            deform_reference(&lattice, &palette, &case.points, &normals, NormalMode::Rest).unwrap();
        let diagonal = lattice.diagonal();
        let error = worst(&reference, &case.deformed) / diagonal;
        eprintln!("{}: reference {error:.2e} of the diagonal", case.name);
        assert!(
            error <= TOLERANCE,
            "{}: off by {error:.2e} of the diagonal",
            case.name
        );
        assert!(
            worst(&case.points, &case.deformed) / diagonal > 1e-3,
            "{}",
            case.name
        );
    }
}

#[test]
fn the_gpu_matches_pygem_from_its_prm_files() {
    if common::gpu().is_none() {
        return;
    }
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/peers/pygem");
    let dir = common::temp_dir("peers", "pygem-gpu");
    for case in cases("pygem") {
        let prm = data.join(format!("{}.prm", case.name));
        let (lattice, _) = LatticeFile::load(&prm)
            .unwrap()
            .resolve(&case.name, &case.points)
            .unwrap();
        let model = dir.join(format!("{}.obj", case.name));
        let out = dir.join(format!("{}-gpu.obj", case.name));
        write_obj(&case.points, &model);
        for blend in ["full64", "exact"] {
            let gpu = gpu_deform(&model, &prm, &["--blend", blend], &out);
            let error = worst(&gpu, &case.deformed) / lattice.diagonal();
            eprintln!("{}: gpu {blend} {error:.2e}", case.name);
            assert!(
                error <= TOLERANCE,
                "{}: GPU {blend} off by {error:.2e}",
                case.name
            );
        }
    }
}
