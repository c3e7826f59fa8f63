//! The `arm` scene: a lattice riding the upper-arm bone of a skeleton. The GPU draws what the
//! layered CPU reference computes in every blend mode, the muscle really bulges the biceps, the
//! lattice deforms the joints in the `joints` mode, and goldens pin its frames.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use crusher::ffd::{BlendMode, NormalMode, PruneMode};
use crusher::ffd::{DeformSettings, FullPath};
use crusher::player::{Player, PlayerOverrides};
use crusher::render::Readback;
use crusher::scene::Scene;
use glam::DVec3;

fn small() -> PlayerOverrides {
    PlayerOverrides {
        size: Some([96, 72]),
        ..PlayerOverrides::default()
    }
}

#[test]
fn gpu_matches_the_layered_cpu_reference_in_every_mode() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::load("arm").unwrap();
        let diagonal = scene.lattice.diagonal();
        let mut player = Player::new(&ctx, scene, small()).unwrap();
        // Elbow curled, biceps bulged, shoulder turned.
        player.advance(55).unwrap();
        let rest = player.deformable().source.rest.clone();
        let top = |k, mode| BlendMode::Top { k, mode };
        let renormalized = PruneMode::Renormalized;
        let continuous = PruneMode::Continuous;
        let pruned_normals = [NormalMode::Rest, NormalMode::Blended];
        let all_normals = [NormalMode::Rest, NormalMode::Blended, NormalMode::Jacobian];
        // Recomputed normals deform in the compute pre-pass first, skin step included.
        let recompute = [NormalMode::Recompute];
        let cases: Vec<(BlendMode, FullPath, &[NormalMode], &[bool])> = vec![
            (
                top(4, renormalized),
                FullPath::Auto,
                &pruned_normals,
                &[false, true],
            ),
            (
                top(8, renormalized),
                FullPath::Auto,
                &pruned_normals,
                &[false, true],
            ),
            (
                top(4, continuous),
                FullPath::Auto,
                &pruned_normals,
                &[false],
            ),
            (
                top(8, continuous),
                FullPath::Auto,
                &pruned_normals,
                &[false],
            ),
            (
                BlendMode::Joints,
                FullPath::Auto,
                &pruned_normals,
                &[false, true],
            ),
            (
                BlendMode::Full64,
                FullPath::Attributes,
                &pruned_normals,
                &[false, true],
            ),
            (
                BlendMode::Full64,
                FullPath::Storage,
                &pruned_normals,
                &[false],
            ),
            (BlendMode::Full64, FullPath::Auto, &recompute, &[false]),
            (
                BlendMode::Exact,
                FullPath::Auto,
                &all_normals,
                &[false, true],
            ),
            (BlendMode::Exact, FullPath::Auto, &recompute, &[false]),
            (
                BlendMode::Cpu,
                FullPath::Auto,
                &[
                    NormalMode::Rest,
                    NormalMode::Blended,
                    NormalMode::Jacobian,
                    NormalMode::Recompute,
                ],
                &[false],
            ),
        ];
        for (blend, full_path, normals_list, prepasses) in cases {
            for &normals in normals_list {
                for &prepass in prepasses {
                    let (settings, context) =
                        common::blend_case(blend, full_path, normals, prepass);
                    common::assert_gpu_equals_cpu(
                        &mut player,
                        settings,
                        &rest,
                        diagonal,
                        0.1,
                        &context,
                    );
                }
            }
        }
    }
    common::finish_clean(ctx);
}

/// The upper arm's vertices (those the upper-arm bone owns alone), deformed by the lattice in
/// the bone's space: how far their top rises at `frame`.
fn biceps_rise(scene: &Scene, frame: usize) -> f64 {
    let spec = scene.skeleton.as_ref().unwrap();
    let rig = spec.rig_for(&scene.mesh).unwrap();
    let mut simulation = scene.new_simulation().unwrap().unwrap();
    for k in 1..=frame {
        simulation.advance_to(k as f64 / scene.fps).unwrap();
    }
    let palette = simulation.palette().unwrap();
    let points: Vec<DVec3> = scene.mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let normals = vec![DVec3::Y; points.len()];
    let (moved, _) = crusher::ffd::deform_reference(
        &scene.lattice,
        &palette,
        &points,
        &normals,
        NormalMode::Rest,
    )
    .unwrap();
    let owned: Vec<usize> = (0..points.len())
        .filter(|&v| rig.lattice_share(v) == 1.0 && points[v].x > 1.0 && points[v].x < 2.6)
        .collect();
    assert!(owned.len() > 50);
    let top = |ys: &mut dyn Iterator<Item = f64>| ys.fold(f64::MIN, f64::max);
    top(&mut owned.iter().map(|&v| moved[v].y)) - top(&mut owned.iter().map(|&v| points[v].y))
}

#[test]
fn the_muscle_bulges_the_biceps_as_the_elbow_bends() {
    let scene = Scene::load("arm").unwrap();
    // Straight arm: no bulge; curled (frame 55, about 110 degrees): a big one.
    let straight = biceps_rise(&scene, 10);
    let curled = biceps_rise(&scene, 55);
    assert!(
        straight.abs() < 0.02,
        "the straight arm bulges by {straight}"
    );
    assert!(curled > 0.3, "the curled arm's biceps rises only {curled}");
    // Without the muscle the same curl leaves the biceps alone.
    let text = include_str!("../assets/scenes/arm.toml")
        .replace("amplitude = 0.95", "amplitude = 0.0")
        .replace("amplitude = 0.4", "amplitude = 0.0");
    let relaxed = Scene::from_text("arm-relaxed.toml", None, &text).unwrap();
    assert!(biceps_rise(&relaxed, 55).abs() < 0.02);
}

#[test]
fn joints_mode_draws_a_smooth_approximation_and_its_golden() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::load("arm").unwrap();
        let diagonal = scene.lattice.diagonal();
        let overrides = PlayerOverrides {
            size: Some([160, 120]),
            settings: Some(DeformSettings {
                blend: BlendMode::Joints,
                normals: NormalMode::Blended,
                ..DeformSettings::default()
            }),
            ..PlayerOverrides::default()
        };
        let mut player = Player::new(&ctx, scene, overrides).unwrap();
        player.advance(55).unwrap();
        let output = player.render(Readback::Image).unwrap();
        let rgb = image::DynamicImage::ImageRgba8(output.image).into_rgb8();
        // Like the other arm frames: one smooth body, its outline and one band edge.
        common::assert_golden(
            "scene-arm-joints-0055-160x120",
            &rgb,
            common::Tolerance::new(24, 0.005),
        );
        // Close to the per-vertex FFD, but not equal: the lattice only moves eight joints.
        let joints = player.cpu_surface(&player.settings.clone()).unwrap();
        let exact = player.exact_surface().unwrap();
        let (error, _) = common::max_vertex_error(&joints, &exact, diagonal);
        assert!(
            error > 1e-3 && error < 0.05,
            "joints against exact: {error}"
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn joints_need_a_skeleton() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::load("taxi-anvil").unwrap();
        let settings = DeformSettings {
            blend: BlendMode::Joints,
            ..DeformSettings::default()
        };
        let overrides = PlayerOverrides {
            size: Some([32, 24]),
            settings: Some(settings),
            ..PlayerOverrides::default()
        };
        let mut player = Player::new(&ctx, scene, overrides).unwrap();
        player.advance(1).unwrap();
        let error = player
            .render(Readback::Skip)
            .err()
            .expect("joints without a skeleton");
        assert!(error.to_string().contains("skeleton"), "{error}");
    }
    common::finish_clean(ctx);
}
