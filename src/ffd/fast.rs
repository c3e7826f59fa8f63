//! The fast CPU deformer: all weights, f32, on every thread, with an AVX2/FMA kernel that
//! contracts the tensor product axis by axis where the CPU has one. Every lattice runs on a
//! kernel: the article's plain Bézier volume on `super::kernel`, every other (local bases, mixed
//! axes, a strength, the `fixed` rule) on `super::support`, which visits only each vertex's
//! window of CVs. Deterministic and independent of thread count: each vertex is computed alone,
//! with a fixed summation order. Same semantics as [`super::deform::deform_reference`], in f32.

use glam::{DMat3, DMat4, Mat3, Vec3};
use rayon::prelude::*;

use super::basis::Real;
use super::kernel::{Batch, GENERAL_TERMS, KernelLattice, KernelNormals, LANES, deform_batch};
use super::lattice::Lattice;
use super::normal_mode::NormalMode;
use super::palette::Palette;
use super::support::{self, SupportLattice};
use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// The palette in f32, per CV: linear part minus identity (A − I) and translation b.
#[derive(Debug, Clone)]
pub struct FastPalette {
    /// A − I per CV.
    pub linear_minus_identity: Vec<Mat3>,
    /// b per CV.
    pub translation: Vec<Vec3>,
    /// Every CV only translates (A = I).
    pub translation_only: bool,
}

impl FastPalette {
    /// The palette of `palette` in `lattice`, checked.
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
    pub(super) fn displacement(&self, i: usize, x: Vec3) -> Vec3 {
        self.linear_minus_identity[i] * x + self.translation[i]
    }
}

/// The fast f32 FFD: all weights, evaluated from (u, v, w) per vertex by the batched kernel
/// (see `super::kernel`), rayon-parallel over chunks of vertices.
#[derive(Debug, Clone)]
pub struct FastDeformer {
    kernel: Kernel,
    /// Per CV: the translation (translation-only palettes); for the windowed kernel, laid out
    /// by [`SupportLattice::grid`].
    translations: Vec<[f32; 3]>,
    /// Per CV: A − I column-major, then b (affine palettes), laid out alike.
    affines: Vec<[f32; 12]>,
    translation_only: bool,
    /// Whether the AVX2 + FMA build of the kernel runs on this CPU.
    pub(super) wide: bool,
}

/// The kernel a lattice runs on.
#[derive(Debug, Clone)]
enum Kernel {
    /// The article's plain Bézier volume: every CV weights every vertex.
    Bezier(KernelLattice),
    /// Any other lattice: each vertex's window of CVs.
    Windowed(SupportLattice),
}

/// Vertices per parallel task.
pub(super) const CHUNK: usize = 4096;

impl FastDeformer {
    /// A deformer for `lattice` posed by `palette`.
    pub fn new(lattice: &Lattice, palette: &Palette) -> Result<Self> {
        let fast = FastPalette::new(lattice, palette)?;
        palette.check_fits(lattice)?;
        let translations: Vec<[f32; 3]> = fast.translation.iter().map(|t| t.to_array()).collect();
        let affines: Vec<[f32; 12]> = fast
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
        let (kernel, translations, affines) = if lattice.is_plain_bezier() {
            (
                Kernel::Bezier(KernelLattice::new(lattice)),
                translations,
                affines,
            )
        } else {
            let windowed = SupportLattice::new(lattice);
            let grids = windowed.grid(&translations).zip(windowed.grid(&affines));
            let Some((translations, affines)) = grids else {
                return Err(grid_error());
            };
            (Kernel::Windowed(windowed), translations, affines)
        };
        Ok(Self {
            kernel,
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
        self.deform_slices(rest, normals, out);
        Ok(())
    }

    /// Deforms positions alone (no normals): `points` into `out`, the same length. An error
    /// names the first point deformed to a non-finite position (a NaN or infinite input).
    pub fn deform_points(&self, points: &[[f32; 3]], out: &mut [[f32; 3]]) -> Result<()> {
        deform_points_checked(points, out, CHUNK, |points, out| {
            self.chunk(points, KernelNormals::Keep, out);
            out.iter().position(|p| !p.iter().all(|c| c.is_finite()))
        })
    }

    fn deform_slices<V: KernelVertex>(&self, rest: &[V], normals: KernelNormals, out: &mut [V]) {
        out.par_chunks_mut(CHUNK)
            .zip(rest.par_chunks(CHUNK))
            .for_each(|(out, rest)| self.chunk(rest, normals, out));
    }

    fn chunk<V: KernelVertex>(&self, rest: &[V], normals: KernelNormals, out: &mut [V]) {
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
    fn chunk_avx2<V: KernelVertex>(&self, rest: &[V], normals: KernelNormals, out: &mut [V]) {
        self.chunk_with(rest, normals, out, true);
    }

    #[inline(always)]
    fn chunk_with<V: KernelVertex>(
        &self,
        rest: &[V],
        normals: KernelNormals,
        out: &mut [V],
        wide: bool,
    ) {
        for (rest, out) in rest.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let mut batch = Batch::default();
            for l in 0..LANES {
                // A short last batch repeats its final vertex; the extra lanes are dropped.
                rest[l.min(rest.len() - 1)].load(l, &mut batch);
            }
            let result = if self.translation_only {
                self.batch(&self.translations, normals, &batch, wide)
            } else {
                self.batch(&self.affines, normals, &batch, wide)
            };
            for (l, o) in out.iter_mut().enumerate() {
                o.store(l, &result);
            }
        }
    }
}

/// A vertex as the kernel reads and writes it: a rendered vertex (position and normal) or a
/// bare position.
trait KernelVertex: Copy + Send + Sync {
    /// Puts this vertex into lane `l` of `batch`.
    fn load(&self, l: usize, batch: &mut Batch);
    /// Takes this vertex from lane `l` of `result`.
    fn store(&mut self, l: usize, result: &Batch);
}

impl KernelVertex for SurfaceVertex {
    #[inline(always)]
    fn load(&self, l: usize, batch: &mut Batch) {
        for axis in 0..3 {
            batch.position[axis][l] = self.position[axis];
            batch.normal[axis][l] = self.normal[axis];
        }
    }

    #[inline(always)]
    fn store(&mut self, l: usize, result: &Batch) {
        self.position = [
            result.position[0][l],
            result.position[1][l],
            result.position[2][l],
        ];
        self.normal = [
            result.normal[0][l],
            result.normal[1][l],
            result.normal[2][l],
        ];
    }
}

impl KernelVertex for [f32; 3] {
    #[inline(always)]
    fn load(&self, l: usize, batch: &mut Batch) {
        for (axis, &value) in self.iter().enumerate() {
            batch.position[axis][l] = value;
        }
    }

    #[inline(always)]
    fn store(&mut self, l: usize, result: &Batch) {
        *self = [
            result.position[0][l],
            result.position[1][l],
            result.position[2][l],
        ];
    }
}

impl FastDeformer {
    /// One batch on the lattice's kernel, with `TERMS` as small as its widest axis allows (4
    /// for the common cubic windows).
    #[inline(always)]
    fn batch<const PLANES: usize>(
        &self,
        coefficients: &[[f32; PLANES]],
        normals: KernelNormals,
        batch: &Batch,
        wide: bool,
    ) -> Batch {
        match &self.kernel {
            Kernel::Bezier(lattice) if lattice.dims.iter().all(|&d| d <= 4) => {
                deform_batch::<PLANES, 4>(lattice, coefficients, normals, batch, wide)
            }
            Kernel::Bezier(lattice) => {
                deform_batch::<PLANES, GENERAL_TERMS>(lattice, coefficients, normals, batch, wide)
            }
            Kernel::Windowed(lattice) if lattice.widest <= 4 => {
                support::deform_batch::<f32, PLANES, 4>(lattice, coefficients, normals, batch, wide)
            }
            Kernel::Windowed(lattice) => support::deform_batch::<f32, PLANES, GENERAL_TERMS>(
                lattice,
                coefficients,
                normals,
                batch,
                wide,
            ),
        }
    }
}

/// What a failed [`SupportLattice::grid`] means; it cannot fail after
/// [`Palette::check_fits`], but stays an error rather than a panic.
pub(super) fn grid_error() -> Error {
    Error::Invalid("the coefficient grid needs one coefficient per CV".into())
}

/// Whether the AVX2 + FMA kernel can run here.
pub(super) fn wide_kernel_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `points` into `out` (the same length) chunk by chunk on every thread, each chunk deformed by
/// `deform`, which returns the offset of the chunk's first result that is not finite (checked
/// while the chunk is in cache): an error names the first such point overall. A caller's input
/// needs no pass of its own. `O` is the output's element: a point, or one not yet written.
pub(super) fn deform_points_checked<F: Real, O: Send>(
    points: &[[F; 3]],
    out: &mut [O],
    chunk: usize,
    deform: impl Fn(&[[F; 3]], &mut [O]) -> Option<usize> + Sync,
) -> Result<()> {
    if points.len() != out.len() {
        return Err(Error::Invalid(format!(
            "deforming {} points into room for {}",
            points.len(),
            out.len()
        )));
    }
    let first_bad = out
        .par_chunks_mut(chunk)
        .zip(points.par_chunks(chunk))
        .enumerate()
        .filter_map(|(index, (out, points))| deform(points, out).map(|k| index * chunk + k))
        .min();
    match first_bad {
        Some(k) => Err(Error::Invalid(format!(
            "the deformation moved point {k} to a non-finite position"
        ))),
        None => Ok(()),
    }
}
