//! CPU deformers: the exact f64 reference, the fast f32 multi-threaded one, and the pruned one
//! with the GPU top-K path's semantics.
//!
//! All three compute x' = x + Σ wᵢ·(Mᵢ·x − x) (see [`super::palette`]) and, for normals:
//! - [`NormalMode::Rest`]: the undeformed normal (the article's behaviour);
//! - [`NormalMode::Blended`]: cof(B)·n with B = I + Σ wᵢ(Aᵢ − I), the blended linear part, as
//!   skinning does; for translation-only CVs B = I and normals do not change;
//! - [`NormalMode::Jacobian`]: cof(J)·n with J = ∂x'/∂x = B + Σ (Mᵢ·x − x) ⊗ ∇wᵢ, the exact normal
//!   of the deformed surface. cof(J) = det(J)·J⁻ᵀ needs no division, so a singular J gives no NaN;
//! - [`NormalMode::Recompute`]: face normals averaged after deformation; a mesh-level step
//!   ([`recompute_normals`]), so the per-vertex deformers leave rest normals for it.
//!
//! Normals are unit length; where cof(·)·n vanishes (a collapsed neighbourhood) the vertex
//! keeps its rest normal. The fast deformer is deterministic and independent of thread count:
//! each vertex is computed alone, with a fixed summation order.

use glam::{DMat3, DVec3, Mat3, Vec3};
use rayon::prelude::*;

use super::fast::CHUNK;
pub use super::fast::{FastDeformer, FastPalette};
use super::lattice::Lattice;
use super::normal_mode::NormalMode;
use super::palette::{Affine, Palette};
use super::prune::PrunedWeights;
use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// cof(m)·n, the transformed normal without division.
#[must_use]
pub fn cofactor_times(m: DMat3, n: DVec3) -> DVec3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    b.cross(c) * n.x + c.cross(a) * n.y + a.cross(b) * n.z
}

fn cofactor_times_f32(m: Mat3, n: Vec3) -> Vec3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    b.cross(c) * n.x + c.cross(a) * n.y + a.cross(b) * n.z
}

/// `n` normalised, or `fallback` where `n` has (almost) no length.
#[must_use]
pub fn unit_or(n: DVec3, fallback: DVec3) -> DVec3 {
    let length = n.length();
    if length > 1e-300 && length.is_finite() {
        n / length
    } else {
        fallback
    }
}

fn unit_or_f32(n: Vec3, fallback: Vec3) -> Vec3 {
    let length = n.length();
    if length > 1e-30 && length.is_finite() {
        n / length
    } else {
        fallback
    }
}

/// What [`ffd_at`] computes at one point.
pub struct PointFfd {
    /// F(x), the deformed point.
    pub position: DVec3,
    /// Σ wᵢ(Aᵢ − I): the blended linear part minus the identity.
    pub linear_minus_identity: DMat3,
    /// Σ dᵢ ⊗ ∇wᵢ: the weights' gradients times the CV displacements (zero unless asked for).
    pub gradient_term: DMat3,
}

/// The FFD of one point with explicit CV maps: F(x), Σ wᵢ(Aᵢ − I) and Σ dᵢ ⊗ ∇wᵢ (the last
/// only `with_gradients`). The one per-point core of the f64 reference deformers: the lattice's
/// own ([`deform_reference`]) and the layered one ([`crate::skeleton::layer`]). A CV with no
/// weight and no gradient at `x` adds nothing and is skipped.
#[must_use]
pub fn ffd_at(
    affines: &[Affine],
    x: DVec3,
    weights: &[f64],
    gradients: &[DVec3],
    with_gradients: bool,
) -> PointFfd {
    let mut out = PointFfd::at_rest(x);
    for ((affine, &w), &g) in affines.iter().zip(weights).zip(gradients) {
        out.add(affine, x, w, g, with_gradients);
    }
    out
}

impl PointFfd {
    /// The undeformed point `x`: no CV has added anything yet.
    #[must_use]
    pub fn at_rest(x: DVec3) -> Self {
        Self {
            position: x,
            linear_minus_identity: DMat3::ZERO,
            gradient_term: DMat3::ZERO,
        }
    }

    /// Adds the CV mapped by `affine`, with weight `w` and weight gradient `g` at `x` (a CV
    /// with neither adds nothing and is skipped).
    pub fn add(&mut self, affine: &Affine, x: DVec3, w: f64, g: DVec3, with_gradients: bool) {
        if w == 0.0 && g == DVec3::ZERO {
            return;
        }
        let d = affine.apply(x) - x;
        self.position += d * w;
        self.linear_minus_identity += (affine.linear - DMat3::IDENTITY) * w;
        if with_gradients {
            self.gradient_term += DMat3::from_cols(d * g.x, d * g.y, d * g.z);
        }
    }
}

/// Exact f64 deformation with every weight: positions and normals of `points`.
pub fn deform_reference(
    lattice: &Lattice,
    palette: &Palette,
    points: &[DVec3],
    normals: &[DVec3],
    mode: NormalMode,
) -> Result<(Vec<DVec3>, Vec<DVec3>)> {
    palette.validate()?;
    check_lengths(points.len(), normals.len())?;
    let affines = palette.affines(lattice);
    let chunk = 1024;
    let results: Vec<(DVec3, DVec3)> = points
        .par_chunks(chunk)
        .zip(normals.par_chunks(chunk))
        .flat_map_iter(|(points, normals)| {
            points
                .iter()
                .zip(normals)
                .map(|(&x, &normal)| {
                    // Only the CVs that weight x, in index order: what `ffd_at` sums over all
                    // weights, skipping the zero ones, in the same order.
                    let mut local = PointFfd::at_rest(x);
                    lattice.visit_weights(x, |index, w, g| {
                        local.add(&affines[index], x, w, g, true);
                    });
                    let position = local.position;
                    let blended = DMat3::IDENTITY + local.linear_minus_identity;
                    let jacobian_extra = local.gradient_term;
                    let deformed_normal = match mode {
                        NormalMode::Rest | NormalMode::Recompute => normal,
                        NormalMode::Blended => unit_or(cofactor_times(blended, normal), normal),
                        NormalMode::Jacobian => {
                            unit_or(cofactor_times(blended + jacobian_extra, normal), normal)
                        }
                    };
                    (position, deformed_normal)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let (positions, normals): (Vec<DVec3>, Vec<DVec3>) = results.into_iter().unzip();
    if positions.iter().any(|p| !p.is_finite()) {
        return Err(Error::Invalid(
            "the deformation produced a non-finite position".into(),
        ));
    }
    Ok((positions, normals))
}

fn check_lengths(points: usize, normals: usize) -> Result<()> {
    if points != normals {
        return Err(Error::Invalid(format!(
            "{points} positions but {normals} normals"
        )));
    }
    Ok(())
}

/// Deforms with pruned weights: x' = x + Σₖ wₖ·(M·x − x) over each vertex's kept CVs.
/// Normal modes: rest, blended (and recompute, left to the caller); the pruned path has no
/// weight gradients, so jacobian is refused.
pub fn deform_pruned(
    palette: &FastPalette,
    pruned: &PrunedWeights,
    rest: &[SurfaceVertex],
    mode: NormalMode,
    out: &mut [SurfaceVertex],
) -> Result<()> {
    if mode == NormalMode::Jacobian {
        return Err(Error::Invalid(
            "jacobian normals need all weights and their gradients: use --blend exact (or full64)"
                .into(),
        ));
    }
    if pruned.vertex_count() != rest.len() || rest.len() != out.len() {
        return Err(Error::Invalid(format!(
            "{} pruned vertices, {} rest vertices, {} outputs",
            pruned.vertex_count(),
            rest.len(),
            out.len()
        )));
    }
    out.par_chunks_mut(CHUNK)
        .zip(rest.par_chunks(CHUNK))
        .enumerate()
        .for_each(|(chunk, (out, rest))| {
            for (offset, (o, r)) in out.iter_mut().zip(rest).enumerate() {
                let (indices, weights) = pruned.vertex(chunk * CHUNK + offset);
                let x = Vec3::from(r.position);
                let normal = Vec3::from(r.normal);
                let mut position = x;
                let mut linear = Mat3::ZERO;
                for (&i, &w) in indices.iter().zip(weights) {
                    position += palette.displacement(i as usize, x) * w;
                    linear += palette.linear_minus_identity[i as usize] * w;
                }
                let deformed_normal = match mode {
                    NormalMode::Blended if !palette.translation_only => {
                        unit_or_f32(cofactor_times_f32(Mat3::IDENTITY + linear, normal), normal)
                    }
                    _ => normal,
                };
                *o = SurfaceVertex {
                    position: position.to_array(),
                    normal: deformed_normal.to_array(),
                };
            }
        });
    Ok(())
}

/// Replaces the normals of `vertices` by area-weighted face normals of the deformed triangles;
/// `groups` (built from the *rest* positions) weld vertices that share a rest position, as the
/// GPU's recompute pass does.
pub fn recompute_normals(
    vertices: &mut [SurfaceVertex],
    indices: &[u32],
    groups: &crate::mesh::PositionGroups,
) {
    let positions: Vec<Vec3> = vertices.iter().map(|v| Vec3::from(v.position)).collect();
    let normals = groups.normals(&positions, indices);
    for (v, n) in vertices.iter_mut().zip(normals) {
        v.normal = n.to_array();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::lattice::{LatticeBox, OutsidePolicy};
    use crate::ffd::palette::CvTransform;
    use crate::ffd::prune::PruneMode;
    use glam::DQuat;

    fn box_lattice() -> Lattice {
        Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(DVec3::new(-1.0, -2.0, -3.0), DVec3::new(1.0, 2.0, 3.0)),
            OutsidePolicy::Clamp,
        )
        .unwrap()
    }

    fn sample_points(lattice: &Lattice, count: usize) -> Vec<DVec3> {
        (0..count)
            .map(|i| {
                let t = i as f64;
                lattice.min
                    + lattice.extent
                        * DVec3::new(
                            (t * 0.731).sin().abs(),
                            (t * 0.417).cos().abs(),
                            (t * 0.193).sin().abs(),
                        )
            })
            .collect()
    }

    fn random_palette(lattice: &Lattice, seed: u64, rigid: bool) -> Palette {
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f64 / (1u64 << 31) as f64) * 2.0 - 1.0
        };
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

    fn to_surface(points: &[DVec3], normals: &[DVec3]) -> Vec<SurfaceVertex> {
        SurfaceVertex::from_f64(points, normals)
    }

    #[test]
    fn rest_pose_and_rigid_translation_are_exact_in_every_mode() {
        let lattice = box_lattice();
        let points = sample_points(&lattice, 300);
        let normals = vec![DVec3::Z; points.len()];
        let rest = to_surface(&points, &normals);
        let shift = DVec3::new(0.25, -1.5, 0.75);
        for palette in [
            Palette::identity(&lattice),
            Palette {
                transforms: vec![CvTransform::translation(shift); lattice.cv_count()],
            },
        ] {
            let offset = palette.transforms[0].translate;
            let (reference, ref_normals) =
                deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian)
                    .unwrap();
            for ((p, q), n) in points.iter().zip(&reference).zip(&ref_normals) {
                assert!((*p + offset - *q).length() < 1e-12);
                assert!((*n - DVec3::Z).length() < 1e-12);
            }
            let fast = FastDeformer::new(&lattice, &palette).unwrap();
            let mut out = vec![SurfaceVertex::default(); rest.len()];
            fast.deform_into(&rest, NormalMode::Jacobian, &mut out)
                .unwrap();
            for (p, o) in points.iter().zip(&out) {
                assert!((p.as_vec3() + offset.as_vec3() - Vec3::from(o.position)).length() < 1e-5);
                assert!((Vec3::from(o.normal) - Vec3::Z).length() < 1e-5);
            }
            let fast_palette = FastPalette::new(&lattice, &palette).unwrap();
            for k in [1, 4, 8, 64] {
                for mode in [PruneMode::Renormalized, PruneMode::Continuous] {
                    let mut pruned = PrunedWeights::new(&lattice, &points, k, mode).unwrap();
                    pruned.pack(lattice.cv_count());
                    deform_pruned(&fast_palette, &pruned, &rest, NormalMode::Blended, &mut out)
                        .unwrap();
                    for (p, o) in points.iter().zip(&out) {
                        let error =
                            (p.as_vec3() + offset.as_vec3() - Vec3::from(o.position)).length();
                        assert!(error < 2e-5, "top-{k} {mode:?}: {error}");
                    }
                }
            }
        }
    }

    #[test]
    fn fast_matches_reference_within_1e5_of_the_diagonal() {
        let lattice = box_lattice();
        let points = sample_points(&lattice, 500);
        let normals: Vec<DVec3> = points.iter().map(|p| p.normalize_or(DVec3::Y)).collect();
        let rest = to_surface(&points, &normals);
        for (seed, rigid) in [(1, true), (2, false), (3, false)] {
            let palette = random_palette(&lattice, seed, rigid);
            let fast = FastDeformer::new(&lattice, &palette).unwrap();
            for mode in [NormalMode::Rest, NormalMode::Blended, NormalMode::Jacobian] {
                let (reference, ref_normals) =
                    deform_reference(&lattice, &palette, &points, &normals, mode).unwrap();
                let mut out = vec![SurfaceVertex::default(); rest.len()];
                fast.deform_into(&rest, mode, &mut out).unwrap();
                for ((o, r), rn) in out.iter().zip(&reference).zip(&ref_normals) {
                    let error =
                        (Vec3::from(o.position).as_dvec3() - *r).length() / lattice.diagonal();
                    assert!(error < 1e-5, "seed {seed} {mode:?}: position error {error}");
                    let angle = Vec3::from(o.normal)
                        .as_dvec3()
                        .dot(*rn)
                        .clamp(-1.0, 1.0)
                        .acos();
                    assert!(
                        angle < 1e-3,
                        "seed {seed} {mode:?}: normal off by {angle} rad"
                    );
                }
            }
        }
    }

    #[test]
    fn both_kernel_builds_match_the_reference_at_every_degree_and_policy() {
        let cases = [
            ([4, 4, 4], OutsidePolicy::Lander),
            ([2, 3, 5], OutsidePolicy::Clamp),
            ([3, 3, 3], OutsidePolicy::Extrapolate),
            ([6, 2, 4], OutsidePolicy::Clamp),
            ([4, 4, 4], OutsidePolicy::Extrapolate),
        ];
        for (dims, outside) in cases {
            let lattice = Lattice::new(
                dims,
                LatticeBox::aligned(DVec3::new(-1.0, -2.0, -3.0), DVec3::new(1.0, 2.0, 3.0)),
                outside,
            )
            .unwrap();
            // Some points a little outside the box, where the policies differ.
            let center = lattice.min + lattice.extent * 0.5;
            let points: Vec<DVec3> = sample_points(&lattice, 203)
                .into_iter()
                .map(|p| center + (p - center) * 1.1)
                .collect();
            let normals: Vec<DVec3> = points.iter().map(|p| p.normalize_or(DVec3::Y)).collect();
            let rest = to_surface(&points, &normals);
            for (seed, rigid) in [(5, true), (6, false)] {
                let palette = random_palette(&lattice, seed, rigid);
                let mut fast = FastDeformer::new(&lattice, &palette).unwrap();
                let builds = if fast.wide {
                    vec![true, false]
                } else {
                    vec![false]
                };
                for wide in builds {
                    fast.wide = wide;
                    for mode in [NormalMode::Rest, NormalMode::Blended, NormalMode::Jacobian] {
                        let (reference, _) =
                            deform_reference(&lattice, &palette, &points, &normals, mode).unwrap();
                        let mut out = vec![SurfaceVertex::default(); rest.len()];
                        fast.deform_into(&rest, mode, &mut out).unwrap();
                        for (o, r) in out.iter().zip(&reference) {
                            let error = (Vec3::from(o.position).as_dvec3() - *r).length()
                                / lattice.diagonal();
                            assert!(
                                error < 1e-5,
                                "{dims:?} {outside:?} seed {seed} wide {wide} {mode:?}: {error}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn jacobian_normals_match_finite_differences_of_the_surface() {
        // A plane z = 0 deformed: the exact normal is the cross product of the deformed
        // tangents, which finite differences of the reference map approximate.
        let lattice = box_lattice();
        let palette = random_palette(&lattice, 9, false);
        let h = 1e-5;
        for p in sample_points(&lattice, 20) {
            // Stay clear of the box faces, where clamping makes the map non-smooth.
            let inner =
                lattice.min + lattice.extent * (0.05 + 0.9 * (p - lattice.min) / lattice.extent);
            let p = DVec3::new(inner.x, inner.y, 0.3);
            let points = [p, p + DVec3::X * h, p + DVec3::Y * h];
            let normals = [DVec3::Z; 3];
            let (moved, exact) =
                deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian)
                    .unwrap();
            let numeric = (moved[1] - moved[0]).cross(moved[2] - moved[0]).normalize();
            assert!(
                numeric.dot(exact[0]) > 1.0 - 1e-6,
                "{numeric} vs {}",
                exact[0]
            );
        }
    }

    #[test]
    fn translation_only_palettes_leave_blended_normals_unchanged() {
        let lattice = box_lattice();
        let palette = random_palette(&lattice, 4, true);
        let points = sample_points(&lattice, 50);
        let normals: Vec<DVec3> = points.iter().map(|p| p.normalize_or(DVec3::Y)).collect();
        let (_, blended) =
            deform_reference(&lattice, &palette, &points, &normals, NormalMode::Blended).unwrap();
        for (a, b) in normals.iter().zip(&blended) {
            assert!((*a - *b).length() < 1e-12);
        }
        let (_, jacobian) =
            deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian).unwrap();
        assert!(
            normals
                .iter()
                .zip(&jacobian)
                .any(|(a, b)| (*a - *b).length() > 1e-3)
        );
    }

    #[test]
    fn singular_jacobian_gives_finite_normals() {
        let lattice = box_lattice();
        let mut palette = Palette::identity(&lattice);
        // Squash everything onto the plane y = 0: J is singular.
        for (i, t) in palette.transforms.iter_mut().enumerate() {
            t.translate = DVec3::new(0.0, -lattice.rest_position(i).y, 0.0);
        }
        let points = sample_points(&lattice, 30);
        let normals = vec![DVec3::X; points.len()];
        let (positions, out) =
            deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian).unwrap();
        assert!(positions.iter().all(|p| p.y.abs() < 1e-9));
        assert!(
            out.iter()
                .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-9)
        );
    }

    #[test]
    fn pruned_refuses_jacobian_and_fast_is_thread_count_independent() {
        let lattice = box_lattice();
        let palette = random_palette(&lattice, 5, false);
        let points = sample_points(&lattice, 5000);
        let normals = vec![DVec3::Y; points.len()];
        let rest = to_surface(&points, &normals);
        let fast_palette = FastPalette::new(&lattice, &palette).unwrap();
        let pruned = PrunedWeights::new(&lattice, &points, 4, PruneMode::Renormalized).unwrap();
        let mut out = vec![SurfaceVertex::default(); rest.len()];
        assert!(
            deform_pruned(
                &fast_palette,
                &pruned,
                &rest,
                NormalMode::Jacobian,
                &mut out
            )
            .is_err()
        );
        let fast = FastDeformer::new(&lattice, &palette).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![SurfaceVertex::default(); rest.len()];
            pool.install(|| fast.deform_into(&rest, NormalMode::Jacobian, &mut out))
                .unwrap();
            out
        };
        assert!(run(1) == run(3));
    }

    #[test]
    fn non_finite_palettes_are_errors_not_nan() {
        let lattice = box_lattice();
        let mut palette = Palette::identity(&lattice);
        palette.transforms[3].translate = DVec3::new(f64::NAN, 0.0, 0.0);
        assert!(FastDeformer::new(&lattice, &palette).is_err());
        assert!(
            deform_reference(
                &lattice,
                &palette,
                &[DVec3::ZERO],
                &[DVec3::Z],
                NormalMode::Rest
            )
            .is_err()
        );
    }
}
