//! Colour maps for heatmaps: weights, image differences and vertex errors.

/// Google's Turbo colour map (polynomial approximation by Anton Mikhailov, Apache-2.0), for
/// `t` in 0..=1: dark blue through green and yellow to dark red.
#[must_use]
pub fn turbo(t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0) as f64;
    let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
    let r = 0.13572138 + 4.61539260 * t - 42.66032258 * t2 + 132.13108234 * t3 - 152.94239396 * t4
        + 59.28637943 * t5;
    let g = 0.09140261 + 2.19418839 * t + 4.84296658 * t2 - 14.18503333 * t3
        + 4.27729857 * t4
        + 2.82956604 * t5;
    let b = 0.10667330 + 12.64194608 * t - 60.58204836 * t2 + 110.36276771 * t3 - 89.90310912 * t4
        + 27.34824973 * t5;
    [r, g, b].map(|c| c.clamp(0.0, 1.0) as f32)
}

/// A diverging map for signed values in -1..=1: blue (negative), white (zero), red (positive).
#[must_use]
pub fn diverging(t: f32) -> [f32; 3] {
    let t = t.clamp(-1.0, 1.0);
    if t < 0.0 {
        let a = -t;
        [1.0 - 0.8 * a, 1.0 - 0.7 * a, 1.0 - 0.2 * a]
    } else {
        [1.0 - 0.2 * t, 1.0 - 0.8 * t, 1.0 - 0.8 * t]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_end_is_blue_and_high_end_is_red() {
        let low = turbo(0.1);
        let high = turbo(1.0);
        assert!(low[2] > low[0] && high[0] > high[2]);
        assert_eq!(diverging(0.0), [1.0, 1.0, 1.0]);
        assert!(diverging(-1.0)[2] > diverging(-1.0)[0]);
    }
}
