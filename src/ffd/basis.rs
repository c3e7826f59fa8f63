//! Bernstein basis polynomials of any degree up to [`MAX_DEGREE`], with their derivatives.
//!
//! `B(i, n, t) = C(n, i) tⁱ (1 − t)ⁿ⁻ⁱ` and `B'(i, n, t) = n (B(i−1, n−1, t) − B(i, n−1, t))`.
//! Values are computed from the power form, which is exact at t = 0 and t = 1 and stable for the
//! degrees used here (≤ 15); outside 0..=1 the same polynomials extrapolate (and go negative).
//! Both an f64 evaluation (the reference) and an f32 one (run time) are provided; they share
//! one generic implementation.

/// The largest degree supported: lattices have 2 to 16 control vertices per axis.
pub const MAX_DEGREE: usize = 15;
/// Basis functions per axis at most.
pub const MAX_TERMS: usize = MAX_DEGREE + 1;

/// Binomial coefficients C(n, k) for n ≤ 15, exact in f64.
const fn binomial_table() -> [[f64; MAX_TERMS]; MAX_TERMS] {
    let mut table = [[0.0; MAX_TERMS]; MAX_TERMS];
    let mut n = 0;
    while n < MAX_TERMS {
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

const BINOMIAL: [[f64; MAX_TERMS]; MAX_TERMS] = binomial_table();

/// C(n, k).
#[must_use]
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n || n > MAX_DEGREE {
        0.0
    } else {
        BINOMIAL[n][k]
    }
}

/// The float types the basis is evaluated in.
pub trait Real:
    Copy
    + Default
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::AddAssign
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// The nearest value to `value`.
    fn from_f64(value: f64) -> Self;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    fn from_f64(value: f64) -> Self {
        value
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    fn from_f64(value: f64) -> Self {
        value as f32
    }
}

/// The basis values and derivatives of one axis at one parameter.
#[derive(Debug, Clone, Copy)]
pub struct AxisBasis<T> {
    /// Number of terms (degree + 1).
    pub terms: usize,
    /// Bᵢ(t) for each term.
    pub value: [T; MAX_TERMS],
    /// Bᵢ′(t) for each term.
    pub derivative: [T; MAX_TERMS],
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
    let mut t_pow = [T::ONE; MAX_TERMS];
    let mut s_pow = [T::ONE; MAX_TERMS];
    for k in 1..=degree {
        t_pow[k] = t_pow[k - 1] * t;
        s_pow[k] = s_pow[k - 1] * s;
    }
    let mut value = [T::ZERO; MAX_TERMS];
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
    let mut derivative = [T::ZERO; MAX_TERMS];
    for (i, slot) in derivative.iter_mut().enumerate().take(degree + 1) {
        let left = if i == 0 { T::ZERO } else { lower_value(i - 1) };
        *slot = n * (left - lower_value(i));
    }
    AxisBasis {
        terms: degree + 1,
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
