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
    /// Points the coefficient grid repeats beyond each end of an axis (see [`Self::grid`]):
    /// a local basis's window length less one, so every window lies inside the grid; none on
    /// a Bézier or one-point axis, whose window is the whole axis. (The lander rule, which
    /// clips each point's weight and so would need a window's slots on one point added
    /// first, is refused for local bases by [`Lattice`].)
    pads: [usize; 3],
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
        let pads = rules.map(|rule| match rule {
            AxisRule::Local { len, .. } => len - 1,
            AxisRule::Whole => 0,
        });
        Self {
            kernel: KernelLattice::new(lattice),
            rules,
            strength: F::from_f64(lattice.strength),
            fixed: lattice.outside == OutsidePolicy::Fixed,
            widest,
            pads,
        }
    }

    /// The CV counts per axis of the coefficient grid the kernel reads.
    fn grid_dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|axis| self.kernel.dims[axis] + 2 * self.pads[axis])
    }

    /// The per-CV `coefficients` (one per CV of the lattice, in CV order) laid out as the
    /// kernel reads them: each padded axis extended by its end points repeated, so a window
    /// that runs past an end reads the end point's coefficient in each slot beyond it, which is
    /// the reference's index clamp, and no window needs clamping or merging per batch. `None`
    /// if there is not one coefficient per CV.
    #[must_use]
    pub fn grid<T: Copy>(&self, coefficients: &[T]) -> Option<Vec<T>> {
        let dims = self.kernel.dims;
        if coefficients.len() != dims.iter().product::<usize>() {
            return None;
        }
        let [g0, g1, g2] = self.grid_dims();
        let source = |axis: usize, g: usize| g.saturating_sub(self.pads[axis]).min(dims[axis] - 1);
        let mut grid = Vec::with_capacity(g0 * g1 * g2);
        for k in 0..g2 {
            let k = source(2, k);
            for j in 0..g1 {
                let j = source(1, j);
                for i in 0..g0 {
                    grid.push(coefficients[source(0, i) + dims[0] * (j + dims[1] * k)]);
                }
            }
        }
        Some(grid)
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
/// Starts are clamped to −(len − 1) ..= n − 1, where every index of the window already clamps
/// to one end point, which changes no index but lets far-outside vertices share a window, keeps
/// every window inside the padded grid ([`SupportLattice::grid`]) and ⌊u⌋ in i32's range.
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
    let (lowest_start, highest_start) = (1 - len as i32, points as i32 - 1);
    for start in &mut window.start {
        *start = (*start).clamp(lowest_start, highest_start);
    }
    for slot in 0..TERMS.min(4) {
        window.value[slot] = w[(first + slot).min(3)].0;
        if derivatives {
            window.slope[slot] = (d[(first + slot).min(3)] * constant(span_points)).0;
        }
    }
}

/// Deforms one batch with the lattice's local windows; `coefficients` as in
/// [`super::kernel::deform_batch`], laid out by [`SupportLattice::grid`]. `TERMS` is at least
/// [`SupportLattice::widest`].
#[inline(always)]
#[must_use]
pub fn deform_batch<F: Fused, const PLANES: usize, const TERMS: usize>(
    lattice: &SupportLattice<F>,
    coefficients: &[[F; PLANES]],
    normals: KernelNormals,
    batch: &Batch<F>,
    wide: bool,
) -> Batch<F> {
    // Compiled twice, so that without Jacobian normals no derivative is formed or kept.
    if normals == KernelNormals::Jacobian {
        batch_with::<F, PLANES, TERMS, true>(lattice, coefficients, normals, batch, wide)
    } else {
        batch_with::<F, PLANES, TERMS, false>(lattice, coefficients, normals, batch, wide)
    }
}

/// [`deform_batch`] with `JACOBIAN` known at compile time.
#[inline(always)]
fn batch_with<F: Fused, const PLANES: usize, const TERMS: usize, const JACOBIAN: bool>(
    lattice: &SupportLattice<F>,
    coefficients: &[[F; PLANES]],
    normals: KernelNormals,
    batch: &Batch<F>,
    wide: bool,
) -> Batch<F> {
    let kernel = &lattice.kernel;
    let jacobian = JACOBIAN;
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
            if jacobian {
                first.slope[slot] = mul(first.slope[slot], scale);
            }
        }
    }
    let skip_negative = kernel.outside == OutsidePolicy::Lander;
    let fused = wide && !jacobian && !skip_negative;

    let mut sums = Sums::<F, PLANES>::zero(jacobian);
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
        pads: lattice.pads,
        windows: &windows,
        fused,
        jacobian,
        skip_negative,
    };
    // One window at a time, the first lane not yet summed choosing it; in the common case
    // the whole batch shares one window, summed straight into `sums`, once (and `group` is
    // never made). One call site, so the contraction inlines.
    let uniform = windows
        .iter()
        .all(|window| window.start == [window.start[0]; LANES]);
    let mut group = None;
    let mut done = [false; LANES];
    let mut first = 0;
    while first < LANES {
        let start = start_of(first);
        let into = match uniform {
            true => &mut sums,
            false => group.get_or_insert_with(|| Sums::<F, PLANES>::zero(jacobian)),
        };
        contraction.run(start, into);
        let Some(group) = &group else { break };
        for (l, done) in done.iter_mut().enumerate().skip(first) {
            if start_of(l) == start {
                *done = true;
                sums.take_lane(group, l);
            }
        }
        first = done.iter().position(|d| !d).unwrap_or(LANES);
    }
    // Without Jacobian normals `finish` reads no derivatives; any lanes stand in for them.
    let [acc_u, acc_v, acc_w] = match &sums.derivatives {
        Some([u, v, w]) => [u, v, w],
        None => [&sums.acc; 3],
    };
    finish(kernel, normals, batch, &sums.acc, acc_u, acc_v, acc_w)
}

#[cfg(test)]
mod tests;
