//! The fast deformer in f64, for callers whose points are doubles and who need the
//! deformation to double precision (the Python package, a CFD mesh): positions only, every
//! lattice (any basis, strength and outside rule) on the windowed kernel (`crate::ffd::support`)
//! instantiated in f64, eight points a batch, on every thread.
//!
//! Invariants: the same semantics as [`crate::ffd::deform::deform_reference`]'s positions, to a few
//! ulps of f64; each point is computed alone in a fixed order, so output does not depend on
//! batching or thread count.

mod cubic;

use std::mem::MaybeUninit;

use glam::DMat3;

use self::cubic::CubicBezier;
use crate::Result;
use crate::ffd::kernel::{Batch, GENERAL_TERMS, KernelNormals, LANES};
use crate::ffd::lattice::Lattice;
use crate::ffd::palette::Palette;
use crate::ffd::support::{self, Fused, SupportLattice};

/// Points per parallel task.
const CHUNK: usize = 4096;

/// The f64 FFD of points: the palette's displacement coefficients and the lattice's kernel view.
#[derive(Debug, Clone)]
pub struct PreciseDeformer {
    lattice: SupportLattice<f64>,
    /// Per CV: its translation (translation-only palettes), laid out by
    /// [`SupportLattice::grid`].
    translations: Vec<[f64; 3]>,
    /// Per CV: A − I column-major, then b (affine palettes), laid out alike.
    affines: Vec<[f64; 12]>,
    translation_only: bool,
    /// The 4×4×4 Bézier lattice's own path, where it applies and the CPU runs it.
    cubic: Option<CubicBezier>,
    /// Whether the AVX2 + FMA build runs on this CPU.
    pub(super) wide: bool,
}

impl PreciseDeformer {
    /// A deformer for `lattice` posed by `palette` (checked: finite, one transform per CV).
    pub fn new(lattice: &Lattice, palette: &Palette) -> Result<Self> {
        palette.validate()?;
        palette.check_fits(lattice)?;
        let affines = palette.affines(lattice);
        let translations: Vec<[f64; 3]> =
            affines.iter().map(|a| a.translation.to_array()).collect();
        let translation_only = palette.is_translation_only();
        let wide = crate::ffd::fast::wide_kernel_available();
        let cubic = if translation_only && wide {
            CubicBezier::new(lattice, &translations)
        } else {
            None
        };
        let affines: Vec<[f64; 12]> = affines
            .iter()
            .map(|a| {
                let mut c = [0.0; 12];
                c[..9].copy_from_slice(&(a.linear - DMat3::IDENTITY).to_cols_array());
                c[9..].copy_from_slice(&a.translation.to_array());
                c
            })
            .collect();
        let windowed = SupportLattice::new(lattice);
        let grids = windowed.grid(&translations).zip(windowed.grid(&affines));
        let Some((translations, affines)) = grids else {
            return Err(crate::ffd::fast::grid_error());
        };
        Ok(Self {
            lattice: windowed,
            translations,
            affines,
            translation_only,
            cubic,
            wide,
        })
    }

    /// Deforms `points` into `out` (the same length; they may be the same memory only by
    /// copying first, as the borrow rules say). An error names the first point deformed to a
    /// non-finite position (a NaN or infinite input).
    pub fn deform_points(&self, points: &[[f64; 3]], out: &mut [[f64; 3]]) -> Result<()> {
        // SAFETY: `MaybeUninit<T>` has `T`'s layout, and only whole points are written through
        // the view, so `out` stays initialised.
        let out = unsafe { &mut *(std::ptr::from_mut(out) as *mut [MaybeUninit<[f64; 3]>]) };
        self.deform_points_uninit(points, out)
    }

    /// [`Self::deform_points`] into memory not yet written (a new array that was never
    /// zeroed): unless the lengths differ, every element of `out` is written, whether it
    /// returns `Ok` or names a non-finite point.
    pub fn deform_points_uninit(
        &self,
        points: &[[f64; 3]],
        out: &mut [MaybeUninit<[f64; 3]>],
    ) -> Result<()> {
        crate::ffd::fast::deform_points_checked(points, out, CHUNK, |points, out| {
            self.chunk(points, out)
        })
    }

    /// One chunk; the offset of its first non-finite result.
    fn chunk(&self, points: &[[f64; 3]], out: &mut [MaybeUninit<[f64; 3]>]) -> Option<usize> {
        #[cfg(target_arch = "x86_64")]
        if self.wide {
            // SAFETY: `wide` (and so `cubic`) is set only when the CPU reports AVX2 and FMA.
            return unsafe {
                match &self.cubic {
                    Some(cubic) => cubic.deform_chunk(points, out),
                    None => self.chunk_avx2(points, out),
                }
            };
        }
        self.chunk_with(points, out, false)
    }

    /// The same code compiled for AVX2 and FMA, with the fused f64 contraction.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn chunk_avx2(&self, points: &[[f64; 3]], out: &mut [MaybeUninit<[f64; 3]>]) -> Option<usize> {
        self.chunk_with(points, out, true)
    }

    #[inline(always)]
    fn chunk_with(
        &self,
        points: &[[f64; 3]],
        out: &mut [MaybeUninit<[f64; 3]>],
        wide: bool,
    ) -> Option<usize> {
        let mut first_bad = None;
        for (group, (points, out)) in points.chunks(LANES).zip(out.chunks_mut(LANES)).enumerate() {
            let mut batch = Batch::<f64>::default();
            for l in 0..LANES {
                // A short last batch repeats its final point; the extra lanes are dropped.
                let p = &points[l.min(points.len() - 1)];
                for (axis, &value) in p.iter().enumerate() {
                    batch.position[axis][l] = value;
                }
            }
            let result = if self.translation_only {
                batch_of(&self.lattice, &self.translations, &batch, wide)
            } else {
                batch_of(&self.lattice, &self.affines, &batch, wide)
            };
            for (l, o) in out.iter_mut().enumerate() {
                let point = [
                    result.position[0][l],
                    result.position[1][l],
                    result.position[2][l],
                ];
                o.write(point);
                if first_bad.is_none() && !point.iter().all(|c| c.is_finite()) {
                    first_bad = Some(group * LANES + l);
                }
            }
        }
        first_bad
    }
}

/// One batch, with `TERMS` as small as the lattice's widest window allows.
#[inline(always)]
fn batch_of<F: Fused, const PLANES: usize>(
    lattice: &SupportLattice<F>,
    coefficients: &[[F; PLANES]],
    batch: &Batch<F>,
    wide: bool,
) -> Batch<F> {
    if lattice.widest <= 4 {
        support::deform_batch::<F, PLANES, 4>(
            lattice,
            coefficients,
            KernelNormals::Keep,
            batch,
            wide,
        )
    } else {
        support::deform_batch::<F, PLANES, GENERAL_TERMS>(
            lattice,
            coefficients,
            KernelNormals::Keep,
            batch,
            wide,
        )
    }
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use super::PreciseDeformer;
    use crate::ffd::NormalMode;
    use crate::ffd::deform::deform_reference;
    use crate::ffd::lattice::{Basis, Lattice, LatticeBox, OutsidePolicy};
    use crate::ffd::palette::{CvTransform, Palette};

    /// Every kind of lattice against the f64 reference, to 1e-13 of the diagonal, with points
    /// inside and outside the box, posed by an affine palette and by a translation-only one
    /// (which takes the 4×4×4 Bézier path where it applies); and the same bits on any number of
    /// threads and in any batching.
    #[test]
    fn matches_the_reference_to_double_precision() {
        use Basis::*;
        let cases: [([usize; 3], [Basis; 3], OutsidePolicy, f64); 9] = [
            ([4, 4, 4], [Bezier; 3], OutsidePolicy::Fixed, 1.0),
            ([4, 4, 4], [Bezier; 3], OutsidePolicy::Clamp, 1.0),
            ([4, 4, 4], [Bezier; 3], OutsidePolicy::Extrapolate, 0.6),
            ([4, 4, 4], [Bezier; 3], OutsidePolicy::Lander, 1.0),
            ([10, 10, 10], [Bezier; 3], OutsidePolicy::Fixed, 1.0),
            ([3, 5, 2], [Bezier; 3], OutsidePolicy::Extrapolate, 1.0),
            ([4, 4, 4], [Bspline; 3], OutsidePolicy::Clamp, 1.0),
            (
                [6, 3, 40],
                [CatmullRom, Bezier, Linear],
                OutsidePolicy::Clamp,
                1.0,
            ),
            ([5, 4, 4], [Bezier; 3], OutsidePolicy::Clamp, 1.0),
        ];
        for ((dims, bases, outside, strength), rigid) in cases
            .into_iter()
            .flat_map(|case| [(case, false), (case, true)])
        {
            let bounds = LatticeBox {
                min: DVec3::new(-1.0, 0.5, -2.0),
                max: DVec3::new(2.0, 1.5, 1.0),
                rotation: DQuat::from_rotation_y(0.4) * DQuat::from_rotation_x(-0.2),
            };
            let lattice = Lattice::new_with_bases(dims, bounds, outside, bases)
                .unwrap()
                .with_strength(strength)
                .unwrap();
            let mut palette = Palette::identity(&lattice);
            for (i, t) in palette.transforms.iter_mut().enumerate() {
                let f = i as f64;
                *t = CvTransform::translation(DVec3::new(
                    (f * 0.7).sin() * 0.3,
                    (f * 1.3).cos() * 0.2,
                    (f * 0.4).sin() * 0.4,
                ));
                if i % 3 == 0 && !rigid {
                    t.rotate = DQuat::from_rotation_z(0.1 * (f * 0.9).sin());
                    t.scale = DVec3::splat(1.0 + 0.1 * (f * 0.5).cos());
                }
            }
            let axes = lattice.axes();
            let points: Vec<DVec3> = (0..2001)
                .map(|i| {
                    let f = i as f64;
                    let s = DVec3::new((f * 0.37).sin(), (f * 0.73).cos(), (f * 0.11).sin()) * 0.7
                        + 0.5;
                    axes * (lattice.min + lattice.extent * s)
                })
                .collect();
            let normals = vec![DVec3::Z; points.len()];
            let (reference, _) =
                deform_reference(&lattice, &palette, &points, &normals, NormalMode::Rest).unwrap();
            let deformer = PreciseDeformer::new(&lattice, &palette).unwrap();
            let cubic = rigid
                && dims == [4; 3]
                && bases == [Bezier; 3]
                && outside != OutsidePolicy::Lander
                && deformer.wide;
            assert_eq!(deformer.cubic.is_some(), cubic, "{dims:?} {outside:?}");
            let input: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let mut out = vec![[0.0; 3]; input.len()];
                pool.install(|| deformer.deform_points(&input, &mut out))
                    .unwrap();
                out
            };
            let out = run(1);
            let mut bad = input.clone();
            bad[1234][1] = f64::NAN;
            let error = deformer
                .deform_points(&bad, &mut vec![[0.0; 3]; bad.len()])
                .unwrap_err()
                .to_string();
            assert!(error.contains("point 1234 "), "{dims:?}: {error}");
            assert!(
                out == run(3),
                "{dims:?} {bases:?}: thread count changed the output"
            );
            // Alone, a point is deformed as in any group.
            for k in [0, 1, 2, 3, 4, 1000, 2000] {
                let mut one = [[0.0; 3]];
                deformer.deform_points(&input[k..=k], &mut one).unwrap();
                assert_eq!(one[0], out[k], "{dims:?} {bases:?}: point {k} alone");
            }
            let worst = out
                .iter()
                .zip(&reference)
                .map(|(o, r)| (DVec3::from(*o) - *r).length() / lattice.diagonal())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-13,
                "{dims:?} {bases:?} {outside:?} rigid {rigid}: off by {worst:.2e}"
            );
            let moved = points
                .iter()
                .zip(&reference)
                .any(|(p, r)| (*p - *r).length() > 1e-3);
            assert!(moved, "{dims:?}: the palette moved nothing");
            if outside == OutsidePolicy::Fixed {
                let kept = out.iter().zip(&input).filter(|(o, p)| o == p).count();
                assert!(kept > 0, "{dims:?}: no point outside the box kept");
            }
        }
    }
}
