//! CPU FFD benchmarks, one thing each: per-vertex weights, top-K pruning, the deformers, and the
//! deformers on every basis (f32 and the f64 `PreciseDeformer`), at 10k, 100k and 1M vertices
//! of a 4x4x4 lattice.
//!
//! `cargo bench --bench ffd` runs all sizes. For a quick, CI-sized run:
//! `CRUSHER_BENCH_QUICK=1 cargo bench --bench ffd -- --quick` (10k vertices only, few samples).
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use std::hint::black_box;

use crusher::ffd::lattice::Basis;
use crusher::ffd::{
    BoxFit, CvTransform, FastDeformer, FastPalette, Lattice, NormalMode, OutsidePolicy, Palette,
    PreciseDeformer, PruneMode, PrunedWeights, deform_pruned,
};
use crusher::mesh::SurfaceVertex;

fn sizes() -> Vec<usize> {
    if std::env::var_os("CRUSHER_BENCH_QUICK").is_some() {
        vec![10_000]
    } else {
        vec![10_000, 100_000, 1_000_000]
    }
}

/// Deterministic points filling a car-sized box.
fn points(count: usize) -> Vec<DVec3> {
    (0..count)
        .map(|i| {
            let t = i as f64;
            DVec3::new(
                2.6 * (t * 0.618_034).sin(),
                2.1 + 2.1 * (t * 0.414_213).cos(),
                5.3 * (t * 0.732_05).sin(),
            )
        })
        .collect()
}

fn surface(points: &[DVec3]) -> Vec<SurfaceVertex> {
    points
        .iter()
        .map(|p| SurfaceVertex {
            position: p.as_vec3().to_array(),
            normal: [0.0, 1.0, 0.0],
        })
        .collect()
}

fn lattice(points: &[DVec3]) -> Lattice {
    Lattice::around(points, [4, 4, 4], BoxFit::default(), OutsidePolicy::Clamp).unwrap()
}

fn palettes(lattice: &Lattice) -> [(&'static str, Palette); 2] {
    let mut translate = Palette::identity(lattice);
    let mut affine = Palette::identity(lattice);
    for (i, (t, a)) in translate
        .transforms
        .iter_mut()
        .zip(&mut affine.transforms)
        .enumerate()
    {
        let s = i as f64;
        *t = CvTransform::translation(DVec3::new(s.sin(), s.cos(), (s * 0.5).sin()) * 0.3);
        *a = CvTransform {
            translate: t.translate,
            rotate: DQuat::from_rotation_y(0.2 * s.sin()),
            scale: DVec3::splat(1.0 + 0.1 * s.cos()),
        };
    }
    [("translate", translate), ("affine", affine)]
}

fn weights(c: &mut Criterion) {
    let mut group = c.benchmark_group("weights");
    for n in sizes() {
        let p = points(n);
        let l = lattice(&p);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("f64-all-64", n), &p, |b, p| {
            let mut w = vec![0.0; 64];
            b.iter(|| {
                let mut sum = 0.0;
                for &x in p {
                    l.weights(x, &mut w);
                    sum += w[21];
                }
                black_box(sum)
            })
        });
    }
    group.finish();
}

fn pruning(c: &mut Criterion) {
    let mut group = c.benchmark_group("prune");
    group.sample_size(10);
    for n in sizes() {
        let p = points(n);
        let l = lattice(&p);
        group.throughput(Throughput::Elements(n as u64));
        for (name, mode) in [
            ("top4", PruneMode::Renormalized),
            ("top4-cont", PruneMode::Continuous),
        ] {
            group.bench_with_input(BenchmarkId::new(name, n), &p, |b, p| {
                b.iter(|| black_box(PrunedWeights::new(&l, p, 4, mode).unwrap()))
            });
        }
    }
    group.finish();
}

fn deformers(c: &mut Criterion) {
    let mut group = c.benchmark_group("deform");
    for n in sizes() {
        let p = points(n);
        let rest = surface(&p);
        let l = lattice(&p);
        let mut out = vec![SurfaceVertex::default(); n];
        group.throughput(Throughput::Elements(n as u64));
        for (palette_name, palette) in palettes(&l) {
            let fast = FastDeformer::new(&l, &palette).unwrap();
            for mode in [NormalMode::Rest, NormalMode::Jacobian] {
                group.bench_function(
                    BenchmarkId::new(format!("fast-{palette_name}-{}", mode.name()), n),
                    |b| b.iter(|| fast.deform_into(black_box(&rest), mode, &mut out).unwrap()),
                );
            }
            let fast_palette = FastPalette::new(&l, &palette).unwrap();
            let mut pruned = PrunedWeights::new(&l, &p, 4, PruneMode::Renormalized).unwrap();
            pruned.pack(64);
            group.bench_function(BenchmarkId::new(format!("top4-{palette_name}"), n), |b| {
                b.iter(|| {
                    deform_pruned(
                        &fast_palette,
                        &pruned,
                        black_box(&rest),
                        NormalMode::Rest,
                        &mut out,
                    )
                    .unwrap()
                })
            });
        }
    }
    group.finish();
}

/// The f32 deformer on every basis, and the f64 one on the article's Bézier (with PyGeM's
/// `fixed` rule) and on Blender's B-spline: translation-only palettes, rest normals.
fn bases(c: &mut Criterion) {
    let mut group = c.benchmark_group("basis");
    for n in sizes() {
        let p = points(n);
        let rest = surface(&p);
        let input: Vec<[f64; 3]> = p.iter().map(|p| p.to_array()).collect();
        let mut out = vec![SurfaceVertex::default(); n];
        let mut out64 = vec![[0.0; 3]; n];
        group.throughput(Throughput::Elements(n as u64));
        for basis in [
            Basis::Bezier,
            Basis::Bspline,
            Basis::CatmullRom,
            Basis::Cardinal,
            Basis::Linear,
        ] {
            let l = lattice(&p).with_bases([basis; 3]).unwrap();
            let [(_, palette), _] = palettes(&l);
            let fast = FastDeformer::new(&l, &palette).unwrap();
            group.bench_function(BenchmarkId::new(format!("f32-{}", basis.name()), n), |b| {
                b.iter(|| {
                    fast.deform_into(black_box(&rest), NormalMode::Rest, &mut out)
                        .unwrap()
                })
            });
            let precise_lattice = if basis == Basis::Bezier {
                let mut fixed = l;
                fixed.outside = OutsidePolicy::Fixed;
                fixed
            } else {
                l
            };
            if matches!(basis, Basis::Bezier | Basis::Bspline) {
                let precise = PreciseDeformer::new(&precise_lattice, &palette).unwrap();
                group.bench_function(BenchmarkId::new(format!("f64-{}", basis.name()), n), |b| {
                    b.iter(|| {
                        precise
                            .deform_points(black_box(&input), &mut out64)
                            .unwrap()
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, weights, pruning, deformers, bases);
criterion_main!(benches);
