//! Bernstein basis polynomials of any degree up to [`MAX_DEGREE`], with their derivatives, and
//! the local bases of Blender's Lattice modifier ([`Basis`], [`evaluate_local`]).
//!
//! `B(i, n, t) = C(n, i) tⁱ (1 − t)ⁿ⁻ⁱ` and `B'(i, n, t) = n (B(i−1, n−1, t) − B(i, n−1, t))`.
//! Values are computed from the power form, which is exact at t = 0 and t = 1 and stable for the
//! degrees used here (≤ 15); outside 0..=1 the same polynomials extrapolate (and go negative).
//! Both an f64 evaluation (the reference) and an f32 one (run time) are provided; they share
//! one generic implementation.

/// The largest Bézier degree supported: Bézier lattices have 2 to 16 control vertices per axis.
pub const MAX_DEGREE: usize = 15;
/// Bernstein basis functions per axis at most.
pub const BEZIER_TERMS: usize = MAX_DEGREE + 1;
/// Basis functions per axis at most, any basis: the local bases take up to 64 points per axis
/// (Blender's limit).
pub const MAX_TERMS: usize = 64;

/// Binomial coefficients C(n, k) for n ≤ 15, exact in f64.
const fn binomial_table() -> [[f64; BEZIER_TERMS]; BEZIER_TERMS] {
    let mut table = [[0.0; BEZIER_TERMS]; BEZIER_TERMS];
    let mut n = 0;
    while n < BEZIER_TERMS {
        table[n][0] = 1.0;
        let mut k = 1;
        while k <= n {
            table[n][k] = table[n - 1][k - 1] + if k < n { table[n - 1][k] } else { 0.0 };
            k += 1;
        }
        n += 1;
    }
    table
}

const BINOMIAL: [[f64; BEZIER_TERMS]; BEZIER_TERMS] = binomial_table();

/// C(n, k).
#[must_use]
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n || n > MAX_DEGREE {
        0.0
    } else {
        BINOMIAL[n][k]
    }
}

/// How an axis of a lattice weights its control points.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// One Bernstein polynomial of degree n − 1 over the whole box (the article's).
    #[default]
    Bezier,
    /// Blender's default: the uniform cubic B-spline on points at s = i/(n − 1), end values
    /// repeated (C2, approximating, weights ≥ 0).
    Bspline,
    /// Blender's Catmull-Rom: cardinal with tangent scale 0.5 (C1, interpolating).
    CatmullRom,
    /// Blender's cardinal spline, tangent scale 0.71.
    Cardinal,
    /// Piecewise linear between neighbouring points (Blender's linear).
    Linear,
}

impl Basis {
    /// The name files use.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Basis::Bezier => "bezier",
            Basis::Bspline => "bspline",
            Basis::CatmullRom => "catmull-rom",
            Basis::Cardinal => "cardinal",
            Basis::Linear => "linear",
        }
    }

    /// Whether each point weights only its neighbourhood (every basis but Bézier).
    #[must_use]
    pub fn is_local(self) -> bool {
        self != Basis::Bezier
    }
}

/// Blender's `key_curve_position_weights` and `key_curve_tangent_weights` at `t` in 0..1: the
/// weights of points i−1, i, i+1, i+2 of the cell [i, i+1], and their t-derivatives. Generic so
/// the f64 reference and the fast kernel (`super::support`, eight f32 lanes at a time) share
/// one formula; `c` makes a constant of `T`.
#[inline(always)]
pub(super) fn local_weights<T>(basis: Basis, t: T, c: impl Fn(f64) -> T) -> ([T; 4], [T; 4])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    let (zero, one) = (c(0.0), c(1.0));
    let (t2, t3) = (t * t, t * t * t);
    // A function, not a closure: a closure the optimiser leaves out of line runs without the
    // SIMD kernel's target features (it did, and Catmull-Rom and cardinal ran at half speed).
    #[inline(always)]
    fn cardinal<T>(fc: f64, [t, t2, t3, one]: [T; 4], c: &impl Fn(f64) -> T) -> ([T; 4], [T; 4])
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
    {
        let f = c(fc);
        (
            [
                c(-fc) * t3 + c(2.0 * fc) * t2 - f * t,
                c(2.0 - fc) * t3 + c(fc - 3.0) * t2 + one,
                c(fc - 2.0) * t3 + c(3.0 - 2.0 * fc) * t2 + f * t,
                f * t3 - f * t2,
            ],
            [
                c(-3.0 * fc) * t2 + c(4.0 * fc) * t - f,
                c(3.0 * (2.0 - fc)) * t2 + c(2.0 * (fc - 3.0)) * t,
                c(3.0 * (fc - 2.0)) * t2 + c(2.0 * (3.0 - 2.0 * fc)) * t + f,
                c(3.0 * fc) * t2 - c(2.0 * fc) * t,
            ],
        )
    }
    match basis {
        Basis::Linear => ([zero, one - t, t, zero], [zero, c(-1.0), one, zero]),
        // Blender's power form (its constants are 1/6 and 2/3 rounded to f32; these are exact).
        Basis::Bspline => {
            let sixth = c(1.0 / 6.0);
            let half = c(0.5);
            (
                [
                    c(-1.0 / 6.0) * t3 + half * t2 - half * t + sixth,
                    half * t3 - t2 + c(2.0 / 3.0),
                    c(-0.5) * t3 + half * t2 + half * t + sixth,
                    sixth * t3,
                ],
                [
                    c(-0.5) * t2 + t - half,
                    c(1.5) * t2 - t * c(2.0),
                    c(-1.5) * t2 + t + half,
                    half * t2,
                ],
            )
        }
        Basis::CatmullRom => cardinal(0.5, [t, t2, t3, one], &c),
        // Blender's KEY_CARDINAL tangent scale.
        Basis::Cardinal => cardinal(0.71, [t, t2, t3, one], &c),
        Basis::Bezier => ([zero, one, zero, zero], [zero, zero, zero, zero]),
    }
}

/// The weights of an axis of `points` points (1..=[`MAX_TERMS`]) under a local `basis` at the
/// box coordinate `s`, with their s-derivatives, exactly as Blender's Lattice modifier forms
/// them: u = s·(n − 1), i = ⌊u⌋, t = u − i; four weights to points i−1..i+2, each index clamped
/// to 0..n−1 and weights landing on one index summed. One point takes all the weight. Outside
/// the box the index clamp decides (a one-cell band for the cubic bases, then the end point).
pub fn evaluate_local<T: Real>(basis: Basis, points: usize, s: T) -> AxisBasis<T> {
    debug_assert!(basis.is_local() && (1..=MAX_TERMS).contains(&points));
    let points = points.clamp(1, MAX_TERMS);
    let mut axis = AxisBasis::zero(points);
    if points == 1 {
        axis.len = 1;
        axis.value[0] = T::ONE;
        return axis;
    }
    let scale = (points - 1) as f64;
    let u = s.to_f64() * scale;
    let cell = u.floor();
    let (weights, tangents) = local_weights(basis, u - cell, |c| c);
    let last = points as i64 - 1;
    let index = |a: usize| (cell as i64 - 1 + a as i64).clamp(0, last) as usize;
    axis.start = index(0);
    axis.len = index(3) - axis.start + 1;
    for a in 0..4 {
        let slot = index(a) - axis.start;
        axis.value[slot] += T::from_f64(weights[a]);
        axis.derivative[slot] += T::from_f64(tangents[a] * scale);
    }
    axis
}

/// The float types the basis is evaluated in, and the fast kernels run in (f32 for the
/// renderer, f64 for callers that need double precision).
pub trait Real:
    Copy
    + Default
    + PartialOrd
    + std::fmt::Debug
    + Send
    + Sync
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::AddAssign
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// The nearest value to `value`.
    fn from_f64(value: f64) -> Self;
    /// The value in f64.
    fn to_f64(self) -> f64;
    /// The largest integer not above the value.
    fn floor(self) -> Self;
    /// The square root.
    fn sqrt(self) -> Self;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The larger of the two (the other where one is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of the two (the other where one is NaN).
    fn min(self, other: Self) -> Self;
    /// The integer value as an i32.
    ///
    /// # Safety
    /// The value must be an integer in i32's range (not NaN).
    unsafe fn to_i32_unchecked(self) -> i32;
}

macro_rules! real {
    ($float:ty) => {
        impl Real for $float {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            #[inline(always)]
            fn from_f64(value: f64) -> Self {
                value as $float
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$float>::floor(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$float>::sqrt(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$float>::is_finite(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$float>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$float>::min(self, other)
            }
            #[inline(always)]
            unsafe fn to_i32_unchecked(self) -> i32 {
                // SAFETY: the caller's promise.
                unsafe { self.to_int_unchecked::<i32>() }
            }
        }
    };
}
real!(f32);
real!(f64);

/// The basis values and derivatives of one axis at one parameter: every point's weight is zero
/// outside the window `start..start + len`, whose values are stored (all of a Bézier axis; at
/// most four points of a local one, so a 64-point axis costs what a cubic one does).
#[derive(Debug, Clone, Copy)]
pub struct AxisBasis<T> {
    /// Points along the axis.
    pub terms: usize,
    /// The first point of the window.
    pub start: usize,
    /// Points in the window.
    pub len: usize,
    /// The weight of point `start + i`.
    pub value: [T; BEZIER_TERMS],
    /// Its derivative with respect to the axis's box coordinate.
    pub derivative: [T; BEZIER_TERMS],
}

impl<T: Real> AxisBasis<T> {
    /// No weight anywhere on an axis of `terms` points.
    #[must_use]
    pub fn zero(terms: usize) -> Self {
        Self {
            terms,
            start: 0,
            len: 0,
            value: [T::ZERO; BEZIER_TERMS],
            derivative: [T::ZERO; BEZIER_TERMS],
        }
    }

    /// The points with a weight (the window).
    #[must_use]
    pub fn window(&self) -> std::ops::Range<usize> {
        self.start..self.start + self.len
    }

    /// The weight of point `i` (zero outside the window).
    #[must_use]
    pub fn value_at(&self, i: usize) -> T {
        if self.window().contains(&i) {
            self.value[i - self.start]
        } else {
            T::ZERO
        }
    }

    /// The derivative of point `i`'s weight (zero outside the window).
    #[must_use]
    pub fn derivative_at(&self, i: usize) -> T {
        if self.window().contains(&i) {
            self.derivative[i - self.start]
        } else {
            T::ZERO
        }
    }

    /// Every weight, dense over the axis's points (tests and reports).
    #[must_use]
    pub fn dense(&self) -> Vec<T> {
        (0..self.terms).map(|i| self.value_at(i)).collect()
    }
}

/// Evaluates the degree-`degree` Bernstein basis and its derivative at `t`.
///
/// # Panics
/// Never for `degree ≤ MAX_DEGREE`; larger degrees are clamped by the lattice before this is
/// reached (debug builds assert).
pub fn evaluate<T: Real>(degree: usize, t: T) -> AxisBasis<T> {
    debug_assert!((1..=MAX_DEGREE).contains(&degree));
    let degree = degree.clamp(1, MAX_DEGREE);
    let s = T::ONE - t;
    // Powers t^0..t^n and s^0..s^n.
    let mut t_pow = [T::ONE; BEZIER_TERMS];
    let mut s_pow = [T::ONE; BEZIER_TERMS];
    for k in 1..=degree {
        t_pow[k] = t_pow[k - 1] * t;
        s_pow[k] = s_pow[k - 1] * s;
    }
    let mut value = [T::ZERO; BEZIER_TERMS];
    for (i, slot) in value.iter_mut().enumerate().take(degree + 1) {
        *slot = T::from_f64(BINOMIAL[degree][i]) * t_pow[i] * s_pow[degree - i];
    }
    // Derivative from the degree n-1 basis: n (B(i-1, n-1) - B(i, n-1)).
    let lower = degree - 1;
    let lower_value = |i: usize| -> T {
        if i > lower {
            T::ZERO
        } else {
            T::from_f64(BINOMIAL[lower][i]) * t_pow[i] * s_pow[lower - i]
        }
    };
    let n = T::from_f64(degree as f64);
    let mut derivative = [T::ZERO; BEZIER_TERMS];
    for (i, slot) in derivative.iter_mut().enumerate().take(degree + 1) {
        let left = if i == 0 { T::ZERO } else { lower_value(i - 1) };
        *slot = n * (left - lower_value(i));
    }
    AxisBasis {
        terms: degree + 1,
        start: 0,
        len: degree + 1,
        value,
        derivative,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_matches_the_article_closed_form() {
        for step in 0..=20 {
            let u = step as f64 / 20.0;
            let b = evaluate(3, u);
            let expected = [
                (1.0 - u).powi(3),
                3.0 * u * (1.0 - u).powi(2),
                3.0 * u * u * (1.0 - u),
                u.powi(3),
            ];
            let expected_derivative = [
                -3.0 * (1.0 - u).powi(2),
                3.0 * (1.0 - u).powi(2) - 6.0 * u * (1.0 - u),
                6.0 * u * (1.0 - u) - 3.0 * u * u,
                3.0 * u * u,
            ];
            for i in 0..4 {
                assert!((b.value[i] - expected[i]).abs() < 1e-15, "B{i}({u})");
                assert!(
                    (b.derivative[i] - expected_derivative[i]).abs() < 1e-14,
                    "B{i}'({u})"
                );
            }
        }
    }

    #[test]
    fn binomials_are_exact() {
        assert_eq!(binomial(15, 7), 6435.0);
        assert_eq!(binomial(4, 2), 6.0);
        assert_eq!(binomial(3, 4), 0.0);
    }

    #[test]
    fn every_degree_sums_to_one_and_derivatives_to_zero() {
        for degree in 1..=MAX_DEGREE {
            for t in [-0.3f64, 0.0, 0.1, 0.5, 0.77, 1.0, 1.4] {
                let b = evaluate(degree, t);
                let sum: f64 = b.value[..b.terms].iter().sum();
                let dsum: f64 = b.derivative[..b.terms].iter().sum();
                assert!((sum - 1.0).abs() < 1e-9, "degree {degree} t {t}: {sum}");
                assert!(dsum.abs() < 1e-7, "degree {degree} t {t}: {dsum}");
            }
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let h = 1e-6;
        for degree in [1, 2, 3, 5, 9, 15] {
            for t in [0.05f64, 0.3, 0.62, 0.95] {
                let b = evaluate(degree, t);
                let (lo, hi) = (evaluate(degree, t - h), evaluate(degree, t + h));
                for i in 0..=degree {
                    let numeric = (hi.value[i] - lo.value[i]) / (2.0 * h);
                    let scale = b.derivative[i].abs().max(1.0);
                    assert!(
                        (numeric - b.derivative[i]).abs() < 1e-5 * scale,
                        "degree {degree} i {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn local_bases_sum_to_one_everywhere_and_match_blender_at_the_points() {
        for basis in [
            Basis::Bspline,
            Basis::CatmullRom,
            Basis::Cardinal,
            Basis::Linear,
        ] {
            for points in [1, 2, 3, 4, 7, 16] {
                for s in [
                    -5.0f64,
                    -0.4,
                    -0.2,
                    0.0,
                    1.0 / 6.0,
                    0.37,
                    0.5,
                    1.0,
                    1.3,
                    9.0,
                ] {
                    let b = evaluate_local(basis, points, s);
                    let sum: f64 = b.value[..b.len].iter().sum();
                    let dsum: f64 = b.derivative[..b.len].iter().sum();
                    assert!(
                        (sum - 1.0).abs() < 1e-12,
                        "{basis:?} n {points} s {s}: {sum}"
                    );
                    assert!(dsum.abs() < 1e-9, "{basis:?} n {points} s {s}: {dsum}");
                }
            }
        }
        // ffd-peers.md §2.4: a 4-point B-spline axis at its points.
        let expected = [
            [5.0 / 6.0, 1.0 / 6.0, 0.0, 0.0],
            [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0, 0.0],
            [0.0, 1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
            [0.0, 0.0, 1.0 / 6.0, 5.0 / 6.0],
        ];
        for (point, weights) in expected.iter().enumerate() {
            let b = evaluate_local(Basis::Bspline, 4, point as f64 / 3.0);
            for (value, expected) in b.dense().iter().zip(weights) {
                assert!((value - expected).abs() < 1e-12, "point {point}");
            }
        }
    }

    #[test]
    fn local_derivatives_match_finite_differences() {
        let h = 1e-6;
        for basis in [
            Basis::Bspline,
            Basis::CatmullRom,
            Basis::Cardinal,
            Basis::Linear,
        ] {
            for s in [0.05f64, 0.3, 0.62, 0.9, -0.1, 1.1] {
                let b = evaluate_local(basis, 5, s);
                let (lo, hi) = (
                    evaluate_local(basis, 5, s - h),
                    evaluate_local(basis, 5, s + h),
                );
                for i in 0..5 {
                    let numeric = (hi.value[i] - lo.value[i]) / (2.0 * h);
                    assert!(
                        (numeric - b.derivative[i]).abs() < 1e-5,
                        "{basis:?} s {s} i {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn f32_tracks_f64() {
        for t in [0.0f32, 0.25, 0.5, 0.9, 1.0] {
            let single = evaluate(3, t);
            let double = evaluate(3, t as f64);
            for i in 0..4 {
                assert!((single.value[i] as f64 - double.value[i]).abs() < 1e-7);
            }
        }
    }
}
