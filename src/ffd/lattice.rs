//! The lattice: its dimensions, its box (optionally rotated), its basis per axis and the
//! mapping from world positions to local coordinates (u, v, w).
//!
//! Control-vertex order: CV index = i + nx·(j + ny·k), with i along the box's x axis, j along y and
//! k along z, each counted from the box's minimum side. The demo (lander-scene.md) numbers its 64
//! CVs d = px + 4·pz + 16·py with px, py, pz counted from the *maximum* side and z before y;
//! [`lander_cv_to_index`] converts. Both give CV (i, j, k) the weight Bᵢ(u)·Bⱼ(v)·Bₖ(w).
//!
//! Invariants: 2 ≤ dims ≤ 16 per Bézier axis (degree = dims − 1), 1 ≤ dims ≤ 64 per local
//! one, at most [`MAX_CVS`] in all; every number is finite; every extent is at least
//! [`min_extent`] of the largest, because a flat or tiny axis is widened symmetrically
//! to that size, so (u, v, w) never divide by zero and the lattice stays invertible.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

pub use super::basis::Basis;
use crate::{Error, Result};

/// Fewest and most control vertices per axis.
pub const MIN_DIM: usize = 2;
/// The most CVs per axis of a Bézier lattice (degree 15).
pub const MAX_DIM: usize = 16;
/// The most points per axis with a local basis (Blender's limit; one point is allowed).
pub const MAX_LOCAL_DIM: usize = 64;
/// The most CVs in all: pruned weights index CVs with 16 bits.
pub const MAX_CVS: usize = u16::MAX as usize;

/// What weights vertices outside the box get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutsidePolicy {
    /// Evaluate at the nearest point of the box: weights stay in 0..=1 and sum to one, and an
    /// outside vertex moves with the box surface nearest to it (continuously).
    #[default]
    Clamp,
    /// Evaluate the Bernstein polynomials outside 0..=1: weights go negative and past one but
    /// still sum to one, so the deformation extends smoothly.
    Extrapolate,
    /// The demo's behaviour: extrapolate, then skip CVs whose weight is negative (without
    /// renormalising), as ToonTown's deform loop does for the roof vertices above its lattice.
    Lander,
    /// PyGeM's: a vertex outside the box (any coordinate outside 0..=1) is not moved at all.
    Fixed,
}

/// The box a lattice spans: `min..max` in the frame rotated by `rotation`
/// (world = rotation · frame coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeBox {
    /// The minimum corner, in the box's frame.
    pub min: DVec3,
    /// The maximum corner, in the box's frame.
    pub max: DVec3,
    /// The frame's rotation from world axes.
    pub rotation: DQuat,
}

impl LatticeBox {
    /// An axis-aligned box.
    #[must_use]
    pub fn aligned(min: DVec3, max: DVec3) -> Self {
        Self {
            min,
            max,
            rotation: DQuat::IDENTITY,
        }
    }
}

/// How to fit a box around points.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoxFit {
    /// Added on every side, as a fraction of the fitted box's diagonal.
    pub padding: f64,
    /// Align the box with the points' principal axes instead of the world axes.
    pub principal_axes: bool,
}

/// A volume lattice: a box (rotated by its frame) with `dims` control vertices per axis, each
/// axis with its basis (Bézier, B-spline, Catmull-Rom, cardinal or linear), a strength and a
/// rule for points outside the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// Control vertices per axis (a Bézier axis's degree + 1).
    pub dims: [usize; 3],
    /// Frame orientation: world = rotation · frame coordinates.
    pub rotation: DQuat,
    /// The box's minimum corner, in frame coordinates.
    pub min: DVec3,
    /// The box's edge lengths along the frame axes (never below the flat-axis minimum).
    pub extent: DVec3,
    /// What vertices outside the box get.
    pub outside: OutsidePolicy,
    /// The basis along each frame axis.
    pub bases: [Basis; 3],
    /// Scales every displacement (Blender's modifier strength; 1 is the plain FFD).
    pub strength: f64,
}

/// (i, j, k) of CV `index` in a lattice of `dims`: the inverse of i + nx·(j + ny·k).
#[must_use]
pub fn cv_ijk(dims: [usize; 3], index: usize) -> [usize; 3] {
    let [nx, ny, _] = dims;
    [index % nx, (index / nx) % ny, index / (nx * ny)]
}

/// Where point `i` of `n` sits along its axis, 0..1; a single point sits in the middle, as
/// Blender puts it.
fn grid_fraction(i: usize, n: usize) -> f64 {
    if n > 1 {
        i as f64 / (n - 1) as f64
    } else {
        0.5
    }
}

/// The smallest extent an axis may have, given the largest one: a flatter axis is widened to
/// this, symmetrically about its centre.
#[must_use]
pub fn min_extent(largest: f64) -> f64 {
    1e-6 * largest.max(1.0)
}

impl Lattice {
    /// A lattice of `dims` over `bounds`. Errors name the offending value.
    pub fn new(dims: [usize; 3], bounds: LatticeBox, outside: OutsidePolicy) -> Result<Self> {
        Self::with_dims_checked(dims, bounds, outside, [Basis::Bezier; 3])
    }

    /// Refuses `dims` that `bases` cannot take: 2..16 per Bézier axis, 1..64 per local one,
    /// and at most [`MAX_CVS`] in all.
    fn check_dims(dims: [usize; 3], bases: [Basis; 3]) -> Result<()> {
        for ((axis, &d), basis) in ["x", "y", "z"].iter().zip(&dims).zip(bases) {
            let (low, high) = if basis.is_local() {
                (1, MAX_LOCAL_DIM)
            } else {
                (MIN_DIM, MAX_DIM)
            };
            if !(low..=high).contains(&d) {
                let with = if basis.is_local() {
                    format!(" with the {} basis", basis.name())
                } else {
                    String::new()
                };
                return Err(Error::field(
                    "lattice",
                    format!("dims.{axis}"),
                    format!("{d} control vertices; each axis needs {low} to {high}{with}"),
                ));
            }
        }
        let count: usize = dims.iter().product();
        if count > MAX_CVS {
            return Err(Error::field(
                "lattice",
                "dims",
                format!("{count} control vertices in all; crusher takes at most {MAX_CVS}"),
            ));
        }
        Ok(())
    }

    /// A lattice of `dims` over `bounds` with `bases` along its axes (see
    /// [`Lattice::with_bases`]).
    pub fn new_with_bases(
        dims: [usize; 3],
        bounds: LatticeBox,
        outside: OutsidePolicy,
        bases: [Basis; 3],
    ) -> Result<Self> {
        Self::with_dims_checked(dims, bounds, outside, bases)?.with_bases(bases)
    }

    fn with_dims_checked(
        dims: [usize; 3],
        bounds: LatticeBox,
        outside: OutsidePolicy,
        bases: [Basis; 3],
    ) -> Result<Self> {
        Self::check_dims(dims, bases)?;
        if !(bounds.min.is_finite() && bounds.max.is_finite()) {
            return Err(Error::field("lattice", "box", "corners must be finite"));
        }
        if !bounds.rotation.is_finite() || bounds.rotation.length() < 1e-12 {
            return Err(Error::field(
                "lattice",
                "box.rotate",
                "quaternion must be finite and non-zero",
            ));
        }
        if bounds.max.cmplt(bounds.min).any() {
            return Err(Error::field(
                "lattice",
                "box",
                format!(
                    "max {} is below min {} on some axis",
                    bounds.max, bounds.min
                ),
            ));
        }
        let raw_extent = bounds.max - bounds.min;
        let floor = min_extent(raw_extent.max_element());
        let extent = raw_extent.max(DVec3::splat(floor));
        let min = bounds.min - (extent - raw_extent) * 0.5;
        Ok(Self {
            dims,
            rotation: bounds.rotation.normalize(),
            min,
            extent,
            outside,
            bases: [Basis::Bezier; 3],
            strength: 1.0,
        })
    }

    /// This lattice with `bases` along its axes. The local bases bring their own behaviour
    /// outside the box (Blender's index clamp), so with any of them the outside policy must
    /// be `clamp` (meaning that) or `fixed`.
    pub fn with_bases(mut self, bases: [Basis; 3]) -> Result<Self> {
        Self::check_dims(self.dims, bases)?;
        if bases.iter().any(|b| b.is_local())
            && matches!(
                self.outside,
                OutsidePolicy::Extrapolate | OutsidePolicy::Lander
            )
        {
            return Err(Error::field(
                "lattice",
                "outside",
                format!(
                    "{} extends the Bezier polynomial and means nothing for the {} basis: use clamp (Blender's own behaviour there) or fixed",
                    if self.outside == OutsidePolicy::Lander {
                        "lander"
                    } else {
                        "extrapolate"
                    },
                    bases.iter().find(|b| b.is_local()).map_or("", |b| b.name())
                ),
            ));
        }
        self.bases = bases;
        Ok(self)
    }

    /// This lattice with its displacements scaled by `strength` (finite).
    pub fn with_strength(mut self, strength: f64) -> Result<Self> {
        if !strength.is_finite() {
            return Err(Error::field("lattice", "strength", "must be finite"));
        }
        self.strength = strength;
        Ok(self)
    }

    /// Whether this is the article's plain Bézier volume (every axis Bézier, strength 1, no
    /// `fixed` outside rule): what the fast CPU kernel and the GPU's `exact` evaluation compute.
    #[must_use]
    pub fn is_plain_bezier(&self) -> bool {
        self.bases.iter().all(|b| !b.is_local())
            && self.strength == 1.0
            && self.outside != OutsidePolicy::Fixed
    }

    /// A lattice whose box is fitted around `points`.
    pub fn around(
        points: &[DVec3],
        dims: [usize; 3],
        fit: BoxFit,
        outside: OutsidePolicy,
    ) -> Result<Self> {
        Self::around_with_bases(points, dims, fit, outside, [Basis::Bezier; 3])
    }

    /// A lattice with `bases` whose box is fitted around `points`.
    pub fn around_with_bases(
        points: &[DVec3],
        dims: [usize; 3],
        fit: BoxFit,
        outside: OutsidePolicy,
        bases: [Basis; 3],
    ) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::Invalid(
                "cannot fit a lattice around no points".into(),
            ));
        }
        if !fit.padding.is_finite() || fit.padding < 0.0 {
            return Err(Error::field(
                "lattice",
                "padding",
                "must be a finite, non-negative fraction",
            ));
        }
        let rotation = if fit.principal_axes {
            principal_frame(points)
        } else {
            DQuat::IDENTITY
        };
        let inverse = rotation.inverse();
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for &p in points {
            let q = inverse * p;
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let pad = (hi - lo).length() * fit.padding;
        Self::new_with_bases(
            dims,
            LatticeBox {
                min: lo - DVec3::splat(pad),
                max: hi + DVec3::splat(pad),
                rotation,
            },
            outside,
            bases,
        )
    }

    /// The demo's lattice exactly: 4x4x4 over x −3..3, y 0..4.2, z −6..6, with the demo's
    /// outside behaviour (negative weights skipped).
    #[must_use]
    pub fn lander() -> Self {
        Self {
            dims: [4, 4, 4],
            rotation: DQuat::IDENTITY,
            min: DVec3::new(-3.0, 0.0, -6.0),
            extent: DVec3::new(6.0, 4.2, 12.0),
            outside: OutsidePolicy::Lander,
            bases: [Basis::Bezier; 3],
            strength: 1.0,
        }
    }

    /// The number of CVs, nx·ny·nz.
    #[must_use]
    pub fn cv_count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Degree per axis.
    #[must_use]
    pub fn degrees(&self) -> [usize; 3] {
        self.dims.map(|d| d - 1)
    }

    /// CV index of (i, j, k).
    #[must_use]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// (i, j, k) of a CV index.
    #[must_use]
    pub fn ijk(&self, index: usize) -> [usize; 3] {
        cv_ijk(self.dims, index)
    }

    /// The box in frame coordinates.
    #[must_use]
    pub fn bounds(&self) -> LatticeBox {
        LatticeBox {
            min: self.min,
            max: self.min + self.extent,
            rotation: self.rotation,
        }
    }

    /// Length of the box diagonal.
    #[must_use]
    pub fn diagonal(&self) -> f64 {
        self.extent.length()
    }

    /// World centre of the box.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        self.rotation * (self.min + self.extent * 0.5)
    }

    /// The frame's axes as matrix columns (world = axes · frame).
    #[must_use]
    pub fn axes(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// Rest position of CV `index`: its grid point in the box.
    #[must_use]
    pub fn rest_position(&self, index: usize) -> DVec3 {
        let [i, j, k] = self.ijk(index);
        let fraction = DVec3::new(
            grid_fraction(i, self.dims[0]),
            grid_fraction(j, self.dims[1]),
            grid_fraction(k, self.dims[2]),
        );
        self.rotation * (self.min + self.extent * fraction)
    }

    /// Rest positions of every CV, in index order.
    #[must_use]
    pub fn rest_positions(&self) -> Vec<DVec3> {
        (0..self.cv_count())
            .map(|i| self.rest_position(i))
            .collect()
    }

    /// Pairs of neighbouring CVs along each axis (the lattice's grid lines), in index order.
    #[must_use]
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let [nx, ny, nz] = self.dims;
        let mut edges = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let a = self.index(i, j, k);
                    if i + 1 < nx {
                        edges.push((a, self.index(i + 1, j, k)));
                    }
                    if j + 1 < ny {
                        edges.push((a, self.index(i, j + 1, k)));
                    }
                    if k + 1 < nz {
                        edges.push((a, self.index(i, j, k + 1)));
                    }
                }
            }
        }
        edges
    }

    /// Local coordinates (u, v, w) of a world point, unclamped: 0..=1 inside the box.
    #[must_use]
    pub fn local(&self, p: DVec3) -> DVec3 {
        (self.rotation.inverse() * p - self.min) / self.extent
    }
}

/// The demo's CV number d (px + 4·pz + 16·py, counted from the maximum side) as crusher's index.
#[must_use]
pub fn lander_cv_to_index(d: usize) -> usize {
    let px = d % 4;
    let pz = (d % 16) / 4;
    let py = d / 16;
    (3 - px) + 4 * ((3 - py) + 4 * (3 - pz))
}

/// A right-handed rotation whose axes are the principal axes of `points`, each matched to the
/// world axis it is closest to (and pointing the same way), so "x stays x" for mild tilts.
fn principal_frame(points: &[DVec3]) -> DQuat {
    let n = points.len() as f64;
    let mean = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / n;
    let mut covariance = [[0.0f64; 3]; 3];
    for &p in points {
        let d = (p - mean).to_array();
        for (r, row) in covariance.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value += d[r] * d[c] / n;
            }
        }
    }
    let vectors = symmetric_eigenvectors(covariance);
    // Match each world axis with the eigenvector most aligned to it, greedily by alignment.
    let mut assigned: [Option<DVec3>; 3] = [None; 3];
    let mut used = [false; 3];
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (e, v) in vectors.iter().enumerate() {
        for axis in 0..3 {
            pairs.push((v[axis].abs(), e, axis));
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for (_, e, axis) in pairs {
        if used[e] || assigned[axis].is_some() {
            continue;
        }
        used[e] = true;
        let v = vectors[e];
        assigned[axis] = Some(if v[axis] < 0.0 { -v } else { v });
    }
    let x = assigned[0].unwrap_or(DVec3::X);
    let y = assigned[1].unwrap_or(DVec3::Y);
    // Re-derive z so that the frame is right-handed even if signs disagreed.
    let z = x.cross(y).normalize_or(DVec3::Z);
    let y = z.cross(x).normalize_or(DVec3::Y);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z))
}

/// Eigenvectors of a symmetric 3x3 matrix by cyclic Jacobi rotations (deterministic).
fn symmetric_eigenvectors(mut a: [[f64; 3]; 3]) -> [DVec3; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * scale.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * row_p[k] - s * row_q[k];
                a[q][k] = s * row_p[k] + c * row_q[k];
            }
            for row in v.iter_mut() {
                let (vkp, vkq) = (row[p], row[q]);
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    [0, 1, 2].map(|col| DVec3::new(v[0][col], v[1][col], v[2][col]).normalize_or(DVec3::X))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_order_is_x_fastest_then_y_then_z() {
        let lattice = Lattice::new(
            [3, 4, 5],
            LatticeBox::aligned(DVec3::ZERO, DVec3::ONE),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        assert_eq!(lattice.index(1, 0, 0), 1);
        assert_eq!(lattice.index(0, 1, 0), 3);
        assert_eq!(lattice.index(0, 0, 1), 12);
        for index in 0..lattice.cv_count() {
            let [i, j, k] = lattice.ijk(index);
            assert_eq!(lattice.index(i, j, k), index);
        }
        assert_eq!(lattice.rest_position(lattice.cv_count() - 1), DVec3::ONE);
    }

    #[test]
    fn lander_preset_reproduces_the_demo_rest_positions() {
        let lattice = Lattice::lander();
        // Demo: x = 3 - 2 px, y = 4.2 - 1.4 py, z = 6 - 4 pz.
        for d in 0..64 {
            let (px, pz, py) = ((d % 4) as f64, ((d % 16) / 4) as f64, (d / 16) as f64);
            let demo = DVec3::new(3.0 - 2.0 * px, 4.2 - 1.4 * py, 6.0 - 4.0 * pz);
            let ours = lattice.rest_position(lander_cv_to_index(d));
            assert!((demo - ours).length() < 1e-12, "CV {d}: {demo} vs {ours}");
        }
        assert_eq!(
            lattice.rest_position(lander_cv_to_index(0)),
            DVec3::new(3.0, 4.2, 6.0)
        );
        assert!(
            (lattice.rest_position(lander_cv_to_index(63)) - DVec3::new(-3.0, 0.0, -6.0)).length()
                < 1e-12
        );
    }

    #[test]
    fn flat_and_point_boxes_are_widened_not_divided_by_zero() {
        let flat = Lattice::around(
            &[DVec3::new(0.0, 0.0, 0.0), DVec3::new(2.0, 0.0, 3.0)],
            [4, 4, 4],
            BoxFit::default(),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        assert!(flat.extent.y > 0.0 && flat.extent.y < 1e-5);
        let uvw = flat.local(DVec3::new(1.0, 0.0, 1.5));
        assert!(uvw.is_finite() && (uvw.y - 0.5).abs() < 1e-9, "{uvw}");
        let point = Lattice::around(
            &[DVec3::splat(7.0)],
            [4, 4, 4],
            BoxFit::default(),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        assert!(point.extent.min_element() > 0.0);
        assert!((point.local(DVec3::splat(7.0)) - DVec3::splat(0.5)).length() < 1e-9);
    }

    #[test]
    fn invalid_dims_and_boxes_name_the_field() {
        let unit = LatticeBox::aligned(DVec3::ZERO, DVec3::ONE);
        let e = Lattice::new([1, 4, 4], unit, OutsidePolicy::Clamp)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dims.x"), "{e}");
        let e = Lattice::new([4, 4, 17], unit, OutsidePolicy::Clamp)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dims.z"), "{e}");
        let e = Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(DVec3::ONE, DVec3::ZERO),
            OutsidePolicy::Clamp,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("box"), "{e}");
        let e = Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(DVec3::ZERO, DVec3::splat(f64::NAN)),
            OutsidePolicy::Clamp,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("finite"), "{e}");
    }

    #[test]
    fn principal_axes_follow_a_tilted_slab() {
        let tilt = DQuat::from_rotation_z(0.3);
        let points: Vec<DVec3> = (0..200)
            .map(|n| {
                let a = n as f64 * 0.618;
                tilt * DVec3::new(4.0 * a.sin(), 0.5 * (a * 1.7).cos(), 1.5 * (a * 0.3).sin())
            })
            .collect();
        let lattice = Lattice::around(
            &points,
            [4, 4, 4],
            BoxFit {
                padding: 0.0,
                principal_axes: true,
            },
            OutsidePolicy::Clamp,
        )
        .unwrap();
        let x_axis = lattice.rotation * DVec3::X;
        assert!((x_axis - tilt * DVec3::X).length() < 0.05, "{x_axis}");
        let aligned =
            Lattice::around(&points, [4, 4, 4], BoxFit::default(), OutsidePolicy::Clamp).unwrap();
        let volume = |l: &Lattice| l.extent.x * l.extent.y * l.extent.z;
        assert!(volume(&lattice) < volume(&aligned));
        for &p in &points {
            let uvw = lattice.local(p);
            assert!(uvw.min_element() > -1e-9 && uvw.max_element() < 1.0 + 1e-9);
        }
    }
}
