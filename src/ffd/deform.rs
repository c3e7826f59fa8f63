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

use glam::{DMat3, DMat4, DVec3, Mat3, Vec3};
use rayon::prelude::*;

use super::kernel::{Batch, GENERAL_TERMS, KernelLattice, KernelNormals, LANES, deform_batch};
use super::lattice::Lattice;
use super::palette::{Affine, Palette};
use super::prune::PrunedWeights;
use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// How deformed normals are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NormalMode {
    /// Undeformed normals, as in the article.
    #[default]
    Rest,
    /// The blended linear part's cofactor, as skinning does.
    Blended,
    /// Face normals averaged after deformation (the article's suggested fix).
    Recompute,
    /// Exact, from the deformation's Jacobian.
    Jacobian,
}

impl NormalMode {
    pub const ALL: [NormalMode; 4] = [
        NormalMode::Rest,
        NormalMode::Blended,
        NormalMode::Recompute,
        NormalMode::Jacobian,
    ];

    /// The name used on the command line, in scene files and in reports.
    pub fn name(self) -> &'static str {
        match self {
            NormalMode::Rest => "rest",
            NormalMode::Blended => "blended",
            NormalMode::Recompute => "recompute",
            NormalMode::Jacobian => "jacobian",
        }
    }

    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown normal mode `{name}`: use rest, blended, recompute or jacobian"
                ))
            })
    }
}

/// cof(m)·n, the transformed normal without division.
pub fn cofactor_times(m: DMat3, n: DVec3) -> DVec3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    b.cross(c) * n.x + c.cross(a) * n.y + a.cross(b) * n.z
}

fn cofactor_times_f32(m: Mat3, n: Vec3) -> Vec3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    b.cross(c) * n.x + c.cross(a) * n.y + a.cross(b) * n.z
}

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

/// The FFD of one point with explicit CV maps: F(x), Σ wᵢ(Aᵢ − I) and Σ dᵢ ⊗ ∇wᵢ (the last
/// only `with_gradients`). The one per-point core of the f64 reference deformers: the lattice's
/// own ([`deform_reference`]) and the layered one ([`crate::skeleton::layer`]). A CV with no
/// weight and no gradient at `x` adds nothing and is skipped.
pub struct PointFfd {
    pub position: DVec3,
    pub linear_minus_identity: DMat3,
    pub gradient_term: DMat3,
}

pub fn ffd_at(
    affines: &[Affine],
    x: DVec3,
    weights: &[f64],
    gradients: &[DVec3],
    with_gradients: bool,
) -> PointFfd {
    let mut out = PointFfd {
        position: x,
        linear_minus_identity: DMat3::ZERO,
        gradient_term: DMat3::ZERO,
    };
    for ((affine, &w), &g) in affines.iter().zip(weights).zip(gradients) {
        if w == 0.0 && g == DVec3::ZERO {
            continue;
        }
        let d = affine.apply(x) - x;
        out.position += d * w;
        out.linear_minus_identity += (affine.linear - DMat3::IDENTITY) * w;
        if with_gradients {
            out.gradient_term += DMat3::from_cols(d * g.x, d * g.y, d * g.z);
        }
    }
    out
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
    let n = lattice.cv_count();
    let chunk = 1024;
    let results: Vec<(DVec3, DVec3)> = points
        .par_chunks(chunk)
        .zip(normals.par_chunks(chunk))
        .flat_map_iter(|(points, normals)| {
            let mut weights = vec![0.0; n];
            let mut gradients = vec![DVec3::ZERO; n];
            points
                .iter()
                .zip(normals)
                .map(|(&x, &normal)| {
                    lattice.weights_and_gradients(x, &mut weights, &mut gradients);
                    let local = ffd_at(&affines, x, &weights, &gradients, true);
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

/// The palette in f32, per CV: linear part minus identity (A − I) and translation b.
#[derive(Debug, Clone)]
pub struct FastPalette {
    pub linear_minus_identity: Vec<Mat3>,
    pub translation: Vec<Vec3>,
    pub translation_only: bool,
}

impl FastPalette {
    pub fn new(lattice: &Lattice, palette: &Palette) -> Result<Self> {
        palette.validate()?;
        let affines = palette.affines(lattice);
        Ok(Self {
            linear_minus_identity: affines
                .iter()
                .map(|a| (a.linear - DMat3::IDENTITY).as_mat3())
                .collect(),
            translation: affines.iter().map(|a| a.translation.as_vec3()).collect(),
            translation_only: palette.is_translation_only(),
        })
    }

    /// The palette of explicit matrices (a skinned mesh's composed CV and bone matrices).
    pub fn from_matrices(matrices: &[DMat4]) -> Result<Self> {
        if matrices.iter().any(|m| !m.is_finite()) {
            return Err(Error::Invalid("a palette matrix is not finite".into()));
        }
        Ok(Self {
            linear_minus_identity: matrices
                .iter()
                .map(|m| (DMat3::from_mat4(*m) - DMat3::IDENTITY).as_mat3())
                .collect(),
            translation: matrices
                .iter()
                .map(|m| m.w_axis.truncate().as_vec3())
                .collect(),
            translation_only: false,
        })
    }

    /// Mᵢ·x − x for CV `i`.
    fn displacement(&self, i: usize, x: Vec3) -> Vec3 {
        self.linear_minus_identity[i] * x + self.translation[i]
    }
}

/// The fast f32 FFD: all weights, evaluated from (u, v, w) per vertex by the batched kernel
/// (see [`super::kernel`]), rayon-parallel over chunks of vertices.
#[derive(Debug, Clone)]
pub struct FastDeformer {
    kernel: KernelLattice,
    /// Per CV: the translation (translation-only palettes).
    translations: Vec<[f32; 3]>,
    /// Per CV: A − I column-major, then b (affine palettes).
    affines: Vec<[f32; 12]>,
    translation_only: bool,
    /// Whether the AVX2 + FMA build of the kernel runs on this CPU.
    wide: bool,
}

/// Vertices per rayon task.
const CHUNK: usize = 4096;

impl FastDeformer {
    pub fn new(lattice: &Lattice, palette: &Palette) -> Result<Self> {
        let fast = FastPalette::new(lattice, palette)?;
        let translations = fast.translation.iter().map(|t| t.to_array()).collect();
        let affines = fast
            .linear_minus_identity
            .iter()
            .zip(&fast.translation)
            .map(|(a, t)| {
                let mut c = [0.0f32; 12];
                c[..9].copy_from_slice(&a.to_cols_array());
                c[9..].copy_from_slice(&t.to_array());
                c
            })
            .collect();
        Ok(Self {
            kernel: KernelLattice::new(lattice),
            translations,
            affines,
            translation_only: fast.translation_only,
            wide: wide_kernel_available(),
        })
    }

    /// Deforms `rest` into `out` (same length), which may be a mapped vertex buffer.
    pub fn deform_into(
        &self,
        rest: &[SurfaceVertex],
        mode: NormalMode,
        out: &mut [SurfaceVertex],
    ) -> Result<()> {
        if rest.len() != out.len() {
            return Err(Error::Invalid(format!(
                "deforming {} vertices into a buffer of {}",
                rest.len(),
                out.len()
            )));
        }
        let normals = match mode {
            NormalMode::Rest | NormalMode::Recompute => KernelNormals::Keep,
            NormalMode::Blended => KernelNormals::Blended,
            NormalMode::Jacobian => KernelNormals::Jacobian,
        };
        out.par_chunks_mut(CHUNK)
            .zip(rest.par_chunks(CHUNK))
            .for_each(|(out, rest)| self.chunk(rest, normals, out));
        Ok(())
    }

    /// Deforms positions only.
    pub fn deform_positions(&self, rest: &[Vec3]) -> Vec<Vec3> {
        let surface: Vec<SurfaceVertex> = rest
            .iter()
            .map(|p| SurfaceVertex {
                position: p.to_array(),
                normal: [0.0, 0.0, 1.0],
            })
            .collect();
        let mut out = vec![SurfaceVertex::default(); surface.len()];
        out.par_chunks_mut(CHUNK)
            .zip(surface.par_chunks(CHUNK))
            .for_each(|(out, rest)| self.chunk(rest, KernelNormals::Keep, out));
        out.iter().map(|v| Vec3::from(v.position)).collect()
    }

    fn chunk(&self, rest: &[SurfaceVertex], normals: KernelNormals, out: &mut [SurfaceVertex]) {
        #[cfg(target_arch = "x86_64")]
        if self.wide {
            // SAFETY: `wide` is set only when the CPU reports AVX2 and FMA.
            unsafe { self.chunk_avx2(rest, normals, out) };
            return;
        }
        self.chunk_with(rest, normals, out, false);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn chunk_avx2(
        &self,
        rest: &[SurfaceVertex],
        normals: KernelNormals,
        out: &mut [SurfaceVertex],
    ) {
        self.chunk_with(rest, normals, out, true);
    }

    #[inline(always)]
    fn chunk_with(
        &self,
        rest: &[SurfaceVertex],
        normals: KernelNormals,
        out: &mut [SurfaceVertex],
        wide: bool,
    ) {
        for (rest, out) in rest.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let mut batch = Batch::default();
            for l in 0..LANES {
                // A short last batch repeats its final vertex; the extra lanes are dropped.
                let v = &rest[l.min(rest.len() - 1)];
                for axis in 0..3 {
                    batch.position[axis][l] = v.position[axis];
                    batch.normal[axis][l] = v.normal[axis];
                }
            }
            let cubic = self.kernel.dims.iter().all(|&d| d <= 4);
            let result = match (self.translation_only, cubic) {
                (true, true) => {
                    deform_batch::<3, 4>(&self.kernel, &self.translations, normals, &batch, wide)
                }
                (true, false) => deform_batch::<3, GENERAL_TERMS>(
                    &self.kernel,
                    &self.translations,
                    normals,
                    &batch,
                    wide,
                ),
                (false, true) => {
                    deform_batch::<12, 4>(&self.kernel, &self.affines, normals, &batch, wide)
                }
                (false, false) => deform_batch::<12, GENERAL_TERMS>(
                    &self.kernel,
                    &self.affines,
                    normals,
                    &batch,
                    wide,
                ),
            };
            for (l, o) in out.iter_mut().enumerate() {
                o.position = [
                    result.position[0][l],
                    result.position[1][l],
                    result.position[2][l],
                ];
                o.normal = [
                    result.normal[0][l],
                    result.normal[1][l],
                    result.normal[2][l],
                ];
            }
        }
    }
}

/// Whether the AVX2 + FMA kernel can run here.
fn wide_kernel_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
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
