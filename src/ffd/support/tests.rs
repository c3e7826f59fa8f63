//! The windowed kernel against the f64 reference, and its independence of batching and threads.

use glam::{DQuat, DVec3, Vec3};

use crate::ffd::FastDeformer;
use crate::ffd::NormalMode;
use crate::ffd::deform::deform_reference;
use crate::ffd::lattice::{Basis, Lattice, LatticeBox, OutsidePolicy};
use crate::ffd::palette::Palette;
use crate::mesh::SurfaceVertex;

/// A small deterministic generator (no dependency for tests).
fn sequence(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed.wrapping_mul(6364136223846793005) | 1;
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) * 2.0 - 1.0
    }
}

fn rotated_lattice(dims: [usize; 3], bases: [Basis; 3], outside: OutsidePolicy) -> Lattice {
    let bounds = LatticeBox {
        min: DVec3::new(-1.0, -2.0, -0.5),
        max: DVec3::new(1.5, 2.0, 3.0),
        rotation: DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 0.2),
    };
    Lattice::new_with_bases(dims, bounds, outside, bases).unwrap()
}

/// Points in the box and up to 40% beyond it on every side, where the index clamp, the
/// outside rules and the far-outside windows differ.
fn points(lattice: &Lattice, count: usize, seed: u64) -> Vec<DVec3> {
    let mut next = sequence(seed);
    let axes = lattice.axes();
    (0..count)
        .map(|_| {
            let s = DVec3::new(next(), next(), next()) * 0.9 + 0.5;
            axes * (lattice.min + lattice.extent * s)
        })
        .collect()
}

fn palette(lattice: &Lattice, seed: u64, rigid: bool) -> Palette {
    let mut next = sequence(seed);
    let mut palette = Palette::identity(lattice);
    for t in &mut palette.transforms {
        t.translate = DVec3::new(next(), next(), next()) * 0.3;
        if !rigid {
            t.rotate = DQuat::from_axis_angle(
                DVec3::new(next(), next(), next()).normalize_or(DVec3::Y),
                next() * 0.5,
            );
            t.scale = DVec3::new(1.0 + 0.3 * next(), 1.0 + 0.3 * next(), 1.0 + 0.3 * next());
        }
    }
    palette
}

fn surface(points: &[DVec3]) -> (Vec<DVec3>, Vec<SurfaceVertex>) {
    let normals: Vec<DVec3> = points
        .iter()
        .map(|p| (*p + DVec3::new(0.1, 0.2, 0.3)).normalize_or(DVec3::Y))
        .collect();
    let rest = SurfaceVertex::from_f64(points, &normals);
    (normals, rest)
}

/// Every basis (alone, one-point, mixed with Bézier axes up to 16 and local ones up to
/// 64), a strength and the fixed rule, translation-only and affine palettes, every normal
/// mode and both builds of the kernel: within 1e-5 of the diagonal of the f64 reference.
#[test]
fn every_basis_matches_the_reference_in_both_builds() {
    use Basis::*;
    let cases: [([usize; 3], [Basis; 3], OutsidePolicy, f64); 12] = [
        ([4, 4, 4], [Bspline; 3], OutsidePolicy::Clamp, 1.0),
        ([5, 3, 6], [CatmullRom; 3], OutsidePolicy::Clamp, 1.0),
        ([4, 7, 2], [Cardinal; 3], OutsidePolicy::Clamp, 1.0),
        ([2, 2, 2], [Linear; 3], OutsidePolicy::Clamp, 1.0),
        ([3, 6, 2], [Linear; 3], OutsidePolicy::Fixed, 1.0),
        ([1, 5, 3], [Bspline; 3], OutsidePolicy::Clamp, 1.0),
        ([10, 10, 10], [Bspline; 3], OutsidePolicy::Clamp, 0.6),
        (
            [64, 3, 2],
            [Bspline, CatmullRom, Linear],
            OutsidePolicy::Clamp,
            1.0,
        ),
        (
            [6, 3, 4],
            [Bezier, Bspline, Bezier],
            OutsidePolicy::Clamp,
            1.0,
        ),
        (
            [16, 5, 16],
            [Bezier, Cardinal, Bezier],
            OutsidePolicy::Fixed,
            1.0,
        ),
        ([4, 4, 4], [Bezier; 3], OutsidePolicy::Fixed, 1.0),
        ([3, 4, 5], [Bezier; 3], OutsidePolicy::Lander, -0.7),
    ];
    for (dims, bases, outside, strength) in cases {
        let lattice = rotated_lattice(dims, bases, outside)
            .with_strength(strength)
            .unwrap();
        assert!(!lattice.is_plain_bezier());
        let points = points(&lattice, 301, dims.iter().sum::<usize>() as u64);
        let (normals, rest) = surface(&points);
        for (seed, rigid) in [(7, true), (8, false)] {
            let palette = palette(&lattice, seed, rigid);
            let mut fast = FastDeformer::new(&lattice, &palette).unwrap();
            let builds = if fast.wide {
                vec![true, false]
            } else {
                vec![false]
            };
            for wide in builds {
                fast.wide = wide;
                for mode in [NormalMode::Rest, NormalMode::Blended, NormalMode::Jacobian] {
                    let (reference, reference_normals) =
                        deform_reference(&lattice, &palette, &points, &normals, mode).unwrap();
                    let mut out = vec![SurfaceVertex::default(); rest.len()];
                    fast.deform_into(&rest, mode, &mut out).unwrap();
                    let case = format!(
                        "{dims:?} {bases:?} {outside:?} ×{strength} seed {seed} wide {wide} {mode:?}"
                    );
                    for (v, ((o, r), rn)) in out
                        .iter()
                        .zip(&reference)
                        .zip(&reference_normals)
                        .enumerate()
                    {
                        let error =
                            (Vec3::from(o.position).as_dvec3() - *r).length() / lattice.diagonal();
                        assert!(error < 1e-5, "{case}: vertex {v} off by {error:.2e}");
                        let angle = Vec3::from(o.normal)
                            .as_dvec3()
                            .dot(*rn)
                            .clamp(-1.0, 1.0)
                            .acos();
                        assert!(angle < 2e-3, "{case}: normal {v} off by {angle} rad");
                    }
                }
            }
        }
    }
}

/// A vertex deforms to the same bits alone, in any batch, on any number of threads: the
/// window grouping never leaks one lane's window into another's result.
#[test]
fn each_vertex_is_computed_alone() {
    let lattice = rotated_lattice([6, 5, 4], [Basis::Bspline; 3], OutsidePolicy::Clamp);
    let palette = palette(&lattice, 3, false);
    // Consecutive vertices in different cells, so batches mix windows.
    let points = points(&lattice, 5003, 11);
    let (_, rest) = surface(&points);
    let fast = FastDeformer::new(&lattice, &palette).unwrap();
    for mode in [NormalMode::Rest, NormalMode::Jacobian] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![SurfaceVertex::default(); rest.len()];
            pool.install(|| fast.deform_into(&rest, mode, &mut out))
                .unwrap();
            out
        };
        let together = run(1);
        assert!(
            together == run(3),
            "{mode:?}: thread count changed the output"
        );
        for v in (0..rest.len()).step_by(97) {
            let mut alone = [SurfaceVertex::default()];
            fast.deform_into(&rest[v..=v], mode, &mut alone).unwrap();
            assert!(
                alone[0] == together[v],
                "{mode:?}: vertex {v} differs alone"
            );
        }
    }
}

/// The padded grid repeats each local axis's end points (three beyond a cubic axis, one
/// beyond a linear one, none on Bézier or one-point axes), and a palette without one
/// transform per CV is an error, not a panic.
#[test]
fn the_grid_repeats_each_local_axis_end_points() {
    use crate::ffd::support::SupportLattice;
    use Basis::*;
    let lattice = rotated_lattice([4, 3, 2], [Bspline, Bezier, Linear], OutsidePolicy::Clamp);
    let windowed = SupportLattice::<f32>::new(&lattice);
    let ids: Vec<usize> = (0..lattice.cv_count()).collect();
    let grid = windowed.grid(&ids).unwrap();
    let (g0, g1, g2) = (4 + 6, 3, 2 + 2);
    assert_eq!(grid.len(), g0 * g1 * g2);
    for k in 0..g2 {
        for j in 0..g1 {
            for i in 0..g0 {
                let source = [i.saturating_sub(3).min(3), j, k.saturating_sub(1).min(1)];
                let expected = source[0] + 4 * (source[1] + 3 * source[2]);
                assert_eq!(grid[i + g0 * (j + g1 * k)], expected, "({i}, {j}, {k})");
            }
        }
    }
    assert!(windowed.grid(&ids[1..]).is_none());
    let bezier = rotated_lattice([4, 3, 2], [Bezier; 3], OutsidePolicy::Fixed);
    assert_eq!(SupportLattice::<f32>::new(&bezier).grid(&ids).unwrap(), ids);
    let mut short = palette(&lattice, 1, true);
    short.transforms.pop();
    let error = FastDeformer::new(&lattice, &short).unwrap_err().to_string();
    assert!(
        error.contains("23 transforms for a lattice of 24 CVs"),
        "{error}"
    );
}
