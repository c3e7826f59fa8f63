//! Hardware vertex blending against the CPU deformers with the same semantics: every blend mode,
//! every normal mode it supports, vertex-shader and compute pre-pass paths, on the demo car,
//! spot and a generated 100k-vertex mesh, for random lattices that translate, rotate and scale
//! CVs. Positions must agree within 1e-5 of the box diagonal; validation must stay silent.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use crusher::ffd::basis::Basis;
use crusher::ffd::{
    BlendMode, BoxFit, CvTransform, Lattice, NormalMode, OutsidePolicy, Palette, PruneMode,
};
use crusher::ffd::{DeformSettings, FullPath};
use crusher::mesh::Mesh;
use crusher::render::{DeformableMesh, Renderer, TargetDesc, capture_with};
use glam::{DQuat, DVec3, Vec3};

fn random_palette(lattice: &Lattice, seed: u64, rigid_only: bool) -> Palette {
    let mut random = common::Random::new(seed);
    let mut next = || random.next();
    let scale = lattice.diagonal() * 0.05;
    let mut palette = Palette::identity(lattice);
    for t in &mut palette.transforms {
        *t = CvTransform {
            translate: DVec3::new(next(), next(), next()) * scale,
            rotate: if rigid_only {
                DQuat::IDENTITY
            } else {
                DQuat::from_axis_angle(
                    DVec3::new(next(), next(), next()).normalize_or(DVec3::Y),
                    next() * 0.4,
                )
            },
            scale: if rigid_only {
                DVec3::ONE
            } else {
                DVec3::new(1.0 + 0.2 * next(), 1.0 + 0.2 * next(), 1.0 + 0.2 * next())
            },
        };
    }
    palette
}

/// A renderer for capturing deformed vertices: the 1x1 image is never looked at.
fn capture_renderer(ctx: &std::sync::Arc<crusher::gpu::Context>) -> Renderer {
    Renderer::new(
        ctx,
        TargetDesc {
            width: 1,
            height: 1,
            samples: 1,
        },
    )
    .unwrap()
}

fn check_mesh(name: &str, mesh: &Mesh, seeds: &[(u64, bool)], full: bool) {
    check_mesh_in(name, mesh, seeds, full, [4, 4, 4], [Basis::Bezier; 3], 1.0);
}

/// As [`check_mesh`] in a lattice of `dims` with `bases` and `strength`.
fn check_mesh_in(
    name: &str,
    mesh: &Mesh,
    seeds: &[(u64, bool)],
    full: bool,
    dims: [usize; 3],
    bases: [Basis; 3],
    strength: f64,
) {
    let Some(ctx) = common::gpu() else { return };
    {
        let points: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let lattice = Lattice::around(
            &points,
            dims,
            BoxFit {
                padding: 0.02,
                principal_axes: false,
            },
            OutsidePolicy::Clamp,
        )
        .unwrap()
        .with_bases(bases)
        .unwrap()
        .with_strength(strength)
        .unwrap();
        let mut renderer = capture_renderer(&ctx);
        let mut deformable = DeformableMesh::new(&ctx, mesh, &lattice).unwrap();
        for &(seed, rigid) in seeds {
            let palette = random_palette(&lattice, seed, rigid);
            for (blend, full_path) in common::blend_paths() {
                // Sixteen attributes hold 64 weights at most.
                if full_path == FullPath::Attributes && lattice.cv_count() > 64 {
                    continue;
                }
                let normals_list = if full {
                    common::normal_modes(blend)
                } else if matches!(blend, BlendMode::Exact | BlendMode::Cpu) {
                    vec![NormalMode::Jacobian]
                } else {
                    vec![NormalMode::Blended]
                };
                for normals in normals_list {
                    for prepass in [false, true] {
                        if blend == BlendMode::Cpu && prepass {
                            continue;
                        }
                        let (settings, _) = common::blend_case(blend, full_path, normals, prepass);
                        let gpu =
                            capture_with(&mut renderer, &mut deformable, &palette, &[], settings)
                                .unwrap();
                        let cpu = deformable.source.surface(&palette, &[], &settings).unwrap();
                        let (position, angle) =
                            common::max_vertex_error(&gpu, &cpu, lattice.diagonal());
                        // The comparison means something only if the surface really moved.
                        let (moved, turned) = common::max_vertex_error(
                            &gpu,
                            &deformable.source.rest,
                            lattice.diagonal(),
                        );
                        assert!(
                            moved > 1e-3,
                            "{name} {blend}: the GPU output did not move ({moved:e})"
                        );
                        if normals != NormalMode::Rest && !(rigid && normals == NormalMode::Blended)
                        {
                            assert!(
                                turned > 1e-3,
                                "{name} {blend} {}: normals did not turn",
                                normals.name()
                            );
                        }
                        let context = format!(
                            "{name} seed {seed} {blend} {full_path:?} normals {} prepass {prepass}",
                            normals.name()
                        );
                        assert!(
                            position < 1e-5,
                            "{context}: position error {position:e} of the diagonal"
                        );
                        // Normals: f32 on both sides; recompute sums in f32 on the GPU, f64 here.
                        assert!(angle < 2e-3, "{context}: normal error {angle:e} rad");
                    }
                }
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn lander_car_matches_the_cpu_in_every_mode() {
    let path = common::test_model("lander-car.obj");
    let mesh = crusher::mesh::load_obj(&path).unwrap().mesh;
    check_mesh("lander-car", &mesh, &[(1, false), (2, true)], true);
}

#[test]
fn exact_displacements_in_the_demo_lattice_match_the_cpu() {
    // The demo's lattice skips negative weights, and the car's roof pokes out of its box, so
    // the vertex shader's axis-by-axis sums must keep exactly the non-negative terms.
    let Some(ctx) = common::gpu() else { return };
    {
        let path = common::test_model("lander-car.obj");
        let mesh = crusher::mesh::load_obj(&path).unwrap().mesh;
        let lattice = Lattice::lander();
        let outside = mesh.positions.iter().filter(|p| p.y > 4.2).count();
        assert!(outside > 0, "some of the car is outside the box");
        let mut renderer = capture_renderer(&ctx);
        let mut deformable = DeformableMesh::new(&ctx, &mesh, &lattice).unwrap();
        for seed in [5, 6] {
            let palette = random_palette(&lattice, seed, true);
            assert!(palette.is_translation_only());
            for prepass in [false, true] {
                let settings = DeformSettings {
                    blend: BlendMode::Exact,
                    normals: NormalMode::Rest,
                    prepass,
                    ..DeformSettings::default()
                };
                let gpu =
                    capture_with(&mut renderer, &mut deformable, &palette, &[], settings).unwrap();
                let cpu = deformable.source.surface(&palette, &[], &settings).unwrap();
                let (error, _) = common::max_vertex_error(&gpu, &cpu, lattice.diagonal());
                assert!(error < 1e-5, "seed {seed}, prepass {prepass}: {error}");
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn spot_matches_the_cpu_in_every_mode() {
    let path = common::test_model("spot.obj");
    let mesh = crusher::mesh::load_obj(&path).unwrap().mesh;
    check_mesh("spot", &mesh, &[(3, false)], true);
}

#[test]
fn spot_in_blenders_local_bases_matches_the_cpu_in_every_mode() {
    let mesh = crusher::mesh::load_obj(&common::test_model("spot.obj"))
        .unwrap()
        .mesh;
    // 64 CVs (the attribute path too), mixed bases with a strength, every normal mode.
    check_mesh_in(
        "spot local 4x4x4",
        &mesh,
        &[(21, false)],
        true,
        [4, 4, 4],
        [Basis::Bspline, Basis::CatmullRom, Basis::Linear],
        0.7,
    );
    // Past 64 CVs: full64 keeps 64 weights with their indices; exact walks the support.
    check_mesh_in(
        "spot bspline 7x5x9",
        &mesh,
        &[(22, true)],
        false,
        [7, 5, 9],
        [Basis::Bspline, Basis::Cardinal, Basis::Bspline],
        1.0,
    );
}

#[test]
fn generated_100k_mesh_matches_the_cpu() {
    let bounds = crusher::mesh::Bounds {
        min: Vec3::new(-2.6, 0.0, -5.3),
        max: Vec3::new(2.6, 4.3, 5.4),
    };
    let mesh = crusher::mesh::generate::ellipsoid(&bounds, 100_000, [1.0, 0.8, 0.0]);
    assert!(mesh.vertex_count() >= 100_000);
    check_mesh("ellipsoid-100k", &mesh, &[(4, false)], false);
}

#[test]
fn meaningless_combinations_are_refused() {
    let refused = [
        DeformSettings {
            blend: BlendMode::TOP4,
            normals: NormalMode::Jacobian,
            ..DeformSettings::default()
        },
        DeformSettings {
            blend: BlendMode::Full64,
            normals: NormalMode::Jacobian,
            ..DeformSettings::default()
        },
        DeformSettings {
            blend: BlendMode::Top {
                k: 6,
                mode: PruneMode::Renormalized,
            },
            ..DeformSettings::default()
        },
    ];
    for settings in refused {
        assert!(settings.check().is_err(), "{settings:?}");
    }
}
