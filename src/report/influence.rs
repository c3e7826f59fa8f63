//! The influence debug view: how much one CV weighs on each vertex, as colours.

use glam::DVec3;

use super::colormap;
use crate::ffd::Lattice;

/// The CV with the largest summed weight over `points` (the lowest index on a tie).
#[must_use]
pub fn most_influential_cv(lattice: &Lattice, points: &[DVec3]) -> usize {
    let mut totals = vec![0.0; lattice.cv_count()];
    let mut weights = vec![0.0; lattice.cv_count()];
    for &p in points {
        lattice.weights(p, &mut weights);
        for (t, w) in totals.iter_mut().zip(&weights) {
            *t += w;
        }
    }
    totals
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
        .map_or(0, |(i, _)| i)
}

/// The heatmap's colour for no weight at all (dark blue): what [`influence_colors`] gives a
/// point the CV does not move.
#[must_use]
pub fn no_influence_color() -> [u8; 4] {
    let [r, g, b] = crate::view::rgb8(colormap::turbo(0.0));
    [r, g, b, 255]
}

/// Each point's weight for `cv`, as a turbo heatmap (RGBA8) scaled to the CV's largest weight.
#[must_use]
pub fn influence_colors(lattice: &Lattice, points: &[DVec3], cv: usize) -> Vec<[u8; 4]> {
    let mut weights = vec![0.0; lattice.cv_count()];
    let values: Vec<f64> = points
        .iter()
        .map(|&p| {
            lattice.weights(p, &mut weights);
            weights[cv]
        })
        .collect();
    let largest = values.iter().copied().fold(1e-12, f64::max);
    values
        .iter()
        .map(|&w| {
            let [r, g, b] = crate::view::rgb8(colormap::turbo((w / largest) as f32));
            [r, g, b, 255]
        })
        .collect()
}
