//! The fast deformer's kernel for the lattices the Bézier kernel (`super::kernel`) does not
//! take: Blender's local bases (B-spline, Catmull-Rom, cardinal, linear), mixed per axis with
//! Bézier axes, a strength, and PyGeM's `fixed` outside rule.
//!
//! A local basis weights a vertex with at most four points per axis (two for linear, one on a
//! one-point axis): its *window*, which starts at another point in another cell. A Bézier axis's
//! window is the whole axis. Eight vertices go through at a time, one per SIMD lane, as in the
//! Bézier kernel: every lane evaluates its own basis values and window starts, the lanes are
//! grouped by window, and each distinct window is contracted once over all eight lanes with its
//! CVs' coefficients broadcast, its result kept in the lanes of that window. Neighbouring
//! vertices of a mesh mostly share a cell, so a batch costs about one contraction of a window's
//! 64 CVs (8 for linear), what a 4×4×4 Bézier lattice costs, however many CVs the lattice has.
//!
//! Invariants: the formulas are the f64 reference's ([`super::basis::evaluate_local`] and
//! [`super::basis::evaluate`], the index clamp at the ends, the strength on the first axis), in
//! f32. Each lane's result depends only on its own vertex, in a fixed order: a lane takes its
//! values from the contraction of its own window, whose arithmetic per lane does not depend on the
//! other lanes, so output does not depend on batching or thread count.

mod contract;

pub(crate) use self::contract::Fused;
use self::contract::{AxisWindow, Contraction, Sums};
use super::basis::{Basis, Real, local_weights};
use super::kernel::{
    Batch, KernelLattice, KernelNormals, LANES, Lane, axis_basis, box_coordinates, finish, mul,
    splat,
};
use super::lattice::{Lattice, OutsidePolicy};

/// How an axis finds a vertex's window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AxisRule {
    /// Bézier: every point weights every vertex.
    Whole,
    /// A local basis whose window holds `len` points (4 cubic, 2 linear, 1 on a one-point axis).
    Local { basis: Basis, len: usize },
}

/// What the kernel needs to know about a lattice with local bases, in `F`.
#[derive(Debug, Clone)]
pub struct SupportLattice<F = f32> {
    /// The frame, the Bézier axes' binomials and the outside rule.
    pub kernel: KernelLattice<F>,
    rules: [AxisRule; 3],
    /// Scales every displacement (applied to the first axis's weights, as the reference does).
    strength: F,
    /// The `fixed` rule: a vertex outside the box keeps no weight at all.
    fixed: bool,
    /// The widest window: what the `TERMS` of [`deform_batch`] must hold.
    pub widest: usize,
}

impl<F: Real> SupportLattice<F> {
    /// The kernel's view of `lattice` (any bases, strength and outside rule).
    #[must_use]
    pub fn new(lattice: &Lattice) -> Self {
        let rules = [0, 1, 2].map(|axis| match lattice.bases[axis] {
            Basis::Bezier => AxisRule::Whole,
            basis => AxisRule::Local {
                basis,
                len: match (basis, lattice.dims[axis]) {
                    (_, 1) => 1,
                    (Basis::Linear, _) => 2,
                    _ => 4,
                },
            },
        });
        let widest = (0..3)
            .map(|axis| match rules[axis] {
                AxisRule::Whole => lattice.dims[axis],
                AxisRule::Local { len, .. } => len,
            })
            .max()
            .unwrap_or(1);
        Self {
            kernel: KernelLattice::new(lattice),
            rules,
            strength: F::from_f64(lattice.strength),
            fixed: lattice.outside == OutsidePolicy::Fixed,
            widest,
        }
    }
}

/// Eight lanes with element-wise arithmetic, so the local bases' formulas
/// ([`local_weights`]) run on a whole batch at once, vectorised.
#[derive(Debug, Clone, Copy)]
struct Lanes<F>(Lane<F>);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<F: Real> std::ops::$trait for Lanes<F> {
            type Output = Lanes<F>;
            #[inline(always)]
            fn $method(self, other: Lanes<F>) -> Lanes<F> {
                let mut out = [F::ZERO; LANES];
                for l in 0..LANES {
                    out[l] = self.0[l] $op other.0[l];
                }
                Lanes(out)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

/// The local basis's window at box coordinates `s`, lane by lane: u = s·(n − 1), cell ⌊u⌋,
/// t = u − cell, the four weights of points cell − 1 ..= cell + 2 (linear: cell, cell + 1).
/// Starts are clamped where every index of the window already clamps to one end point (u three
/// cells beyond either end), which changes no index but lets far-outside vertices share a
/// window and keeps ⌊u⌋ in i32's range.
#[inline(always)]
fn local_window<F: Real, const TERMS: usize>(
    basis: Basis,
    len: usize,
    points: usize,
    s: &Lane<F>,
    derivatives: bool,
    window: &mut AxisWindow<F, TERMS>,
) {
    window.len = len;
    if len == 1 {
        window.value[0] = splat(F::ONE);
        return;
    }
    let span_points = (points - 1) as f64;
    let span = F::from_f64(span_points);
    let (lowest, highest) = (F::from_f64(-3.0), F::from_f64(span_points + 3.0));
    let mut t = [F::ZERO; LANES];
    for l in 0..LANES {
        // max then min: a NaN becomes −3 instead of reaching the conversion below.
        let u = (s[l] * span).max(lowest).min(highest);
        let cell = u.floor();
        t[l] = u - cell;
        // SAFETY: `cell` is an integer in −3..=span + 3 (span < 64), so it fits an i32.
        window.start[l] = unsafe { cell.to_i32_unchecked() };
    }
    let constant = |c: f64| Lanes(splat(F::from_f64(c)));
    let (w, d) = local_weights(basis, Lanes(t), constant);
    // The cubic window starts at point cell − 1; linear's two weights are slots 1 and 2 of the
    // four, on points cell and cell + 1.
    let first = if len == 2 {
        1
    } else {
        for start in &mut window.start {
            *start -= 1;
        }
        0
    };
    for slot in 0..TERMS.min(4) {
        window.value[slot] = w[(first + slot).min(3)].0;
        if derivatives {
            window.slope[slot] = (d[(first + slot).min(3)] * constant(span_points)).0;
        }
    }
}

/// Deforms one batch with the lattice's local windows; `coefficients` as in
/// [`super::kernel::deform_batch`]. `TERMS` is at least [`SupportLattice::widest`].
#[inline(always)]
#[must_use]
pub fn deform_batch<F: Fused, const PLANES: usize, const TERMS: usize>(
    lattice: &SupportLattice<F>,
    coefficients: &[[F; PLANES]],
    normals: KernelNormals,
    batch: &Batch<F>,
    wide: bool,
) -> Batch<F> {
    let kernel = &lattice.kernel;
    let jacobian = normals == KernelNormals::Jacobian;
    let box_coordinates = box_coordinates(kernel, &batch.position);
    let mut windows = [
        AxisWindow::<F, TERMS>::zero(),
        AxisWindow::zero(),
        AxisWindow::zero(),
    ];
    for (axis, window) in windows.iter_mut().enumerate() {
        match lattice.rules[axis] {
            AxisRule::Whole => {
                window.len = kernel.dims[axis];
                axis_basis(
                    kernel,
                    axis,
                    &box_coordinates[axis],
                    jacobian,
                    &mut window.value,
                    &mut window.slope,
                );
            }
            AxisRule::Local { basis, len } => local_window(
                basis,
                len,
                kernel.dims[axis],
                &box_coordinates[axis],
                jacobian,
                window,
            ),
        }
    }
    // The strength (and the fixed rule's all-or-nothing) scale every weight: the first axis's.
    let mut scale = splat(lattice.strength);
    if lattice.fixed {
        for l in 0..LANES {
            let inside = (F::ZERO..=F::ONE).contains(&box_coordinates[0][l])
                && (F::ZERO..=F::ONE).contains(&box_coordinates[1][l])
                && (F::ZERO..=F::ONE).contains(&box_coordinates[2][l]);
            if !inside {
                scale[l] = F::ZERO;
            }
        }
    }
    if scale != splat(F::ONE) {
        let first = &mut windows[0];
        for slot in 0..first.len {
            first.value[slot] = mul(first.value[slot], scale);
            first.slope[slot] = mul(first.slope[slot], scale);
        }
    }
    let skip_negative = kernel.outside == OutsidePolicy::Lander;
    let fused = wide && !jacobian && !skip_negative;

    let mut sums = Sums::<F, PLANES>::zero();
    let start_of = |l: usize| {
        [
            windows[0].start[l],
            windows[1].start[l],
            windows[2].start[l],
        ]
    };
    let contraction = Contraction {
        coefficients,
        dims: kernel.dims,
        windows: &windows,
        fused,
        jacobian,
        skip_negative,
    };
    // One window at a time, the first lane not yet summed choosing it; in the common case
    // the whole batch shares one window, summed straight into `sums`, once. One call site, so
    // the contraction inlines.
    let uniform = windows
        .iter()
        .all(|window| window.start == [window.start[0]; LANES]);
    let mut group = Sums::<F, PLANES>::zero();
    let mut done = [false; LANES];
    let mut first = 0;
    while first < LANES {
        let start = start_of(first);
        contraction.run(start, if uniform { &mut sums } else { &mut group });
        if uniform {
            break;
        }
        for (l, done) in done.iter_mut().enumerate().skip(first) {
            if start_of(l) == start {
                *done = true;
                sums.take_lane(&group, l, jacobian);
            }
        }
        first = done.iter().position(|d| !d).unwrap_or(LANES);
    }
    finish(
        kernel,
        normals,
        batch,
        &sums.acc,
        &sums.acc_u,
        &sums.acc_v,
        &sums.acc_w,
    )
}

#[cfg(test)]
mod tests;
