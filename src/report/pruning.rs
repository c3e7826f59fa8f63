//! The pruning report behind `crusher analyze`: how much of each vertex's weight top-K keeps,
//! and what pruning costs in vertex error on standard deformations, against the exact FFD.
//!
//! Errors are distances between the pruned and the exact (all-weight, f64) deformed positions,
//! as a fraction of the lattice box diagonal. Pruned weights here are the unquantised f64 ones,
//! so the report isolates pruning from the GPU's weight packing.

use std::f64::consts::PI;
use std::path::Path;

use glam::{DQuat, DVec3};
use plotters::prelude::*;
use serde::Serialize;

use super::chart;
use crate::Result;
use crate::ffd::deform::deform_reference;
use crate::ffd::palette::Affine;
use crate::ffd::prune::{self, PruneMode};
use crate::ffd::{Lattice, NormalMode, Palette};

/// The K values the report covers (those above the CV count are skipped).
pub const REPORT_KS: [usize; 7] = [1, 2, 4, 8, 16, 27, 64];

/// Captured weight for one K.
#[derive(Debug, Clone, Serialize)]
pub struct MassRow {
    /// Weights kept.
    pub k: usize,
    /// Mean over vertices of Σ kept weights / Σ all weights.
    pub mean: f64,
    /// The smallest share kept by any vertex.
    pub min: f64,
}

/// Vertex error for one deformation, K and prune mode.
#[derive(Debug, Clone, Serialize)]
pub struct ErrorRow {
    /// The test deformation (rotate-30, squash, dent, twist).
    pub deformation: String,
    /// Weights kept.
    pub k: usize,
    /// Renormalised or continuous.
    pub mode: &'static str,
    /// Largest vertex error / box diagonal.
    pub max: f64,
    /// Mean vertex error, in % of the box diagonal.
    pub mean: f64,
}

/// Everything `analyze` reports.
#[derive(Debug, Clone, Serialize)]
pub struct PruningReport {
    /// The model analysed.
    pub model: String,
    /// Its vertex count.
    pub vertices: usize,
    /// The lattice's CVs per axis.
    pub dims: [usize; 3],
    /// The lattice's outside policy.
    pub outside: crate::ffd::OutsidePolicy,
    /// The basis of each axis (local bases keep far more weight in few CVs).
    pub basis: [crate::ffd::basis::Basis; 3],
    /// The box diagonal errors are measured against.
    pub diagonal: f64,
    /// Weight kept per K.
    pub mass: Vec<MassRow>,
    /// Vertex error per deformation, K and pruning mode.
    pub errors: Vec<ErrorRow>,
}

/// The standard deformations: (name, palette), all translation-only so that pruning shows.
#[must_use]
pub fn standard_deformations(lattice: &Lattice) -> Vec<(String, Palette)> {
    let rest = lattice.rest_positions();
    let center = lattice.center();
    let axes = lattice.axes();
    let (up, long) = {
        // The box's own y axis is "up"; its longest axis carries the twist.
        let e = lattice.extent;
        let long_axis = if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        };
        (axes.y_axis, long_axis)
    };
    let bottom = lattice.rotation * lattice.min;
    let height = lattice.extent.y;
    let move_to = |f: &dyn Fn(usize, DVec3) -> DVec3| -> Palette {
        let positions: Vec<DVec3> = rest.iter().enumerate().map(|(i, &p)| f(i, p)).collect();
        Palette::from_positions(lattice, &positions).unwrap_or_else(|_| Palette::identity(lattice))
    };
    let rotate = DQuat::from_axis_angle(up, 30f64.to_radians());
    let rotation = move_to(&|_, p| center + rotate * (p - center));
    let squash = move_to(&|_, p| {
        let h = (p - bottom).dot(up);
        p - up * (h * 0.5)
    });
    let [nx, ny, nz] = lattice.dims;
    let dent = move_to(&|i, p| {
        let [a, b, c] = lattice.ijk(i);
        // The top layer's central CVs pushed down by a third of the height.
        let central = |n: usize, x: usize| n <= 2 || (x > 0 && x < n - 1);
        if b == ny - 1 && central(nx, a) && central(nz, c) {
            p - up * (height / 3.0)
        } else {
            p
        }
    });
    let long_axis = [axes.x_axis, axes.y_axis, axes.z_axis][long];
    let twist = move_to(&|i, p| {
        let s = lattice.ijk(i)[long] as f64 / (lattice.dims[long].max(2) - 1) as f64;
        let q = DQuat::from_axis_angle(long_axis, (s - 0.5) * PI / 3.0);
        center + q * (p - center)
    });
    vec![
        ("rotate-30".to_string(), rotation),
        ("squash-0.5".to_string(), squash),
        ("dent".to_string(), dent),
        ("twist".to_string(), twist),
    ]
}

/// Builds the report for `points` in `lattice`; `extra` adds a named deformation (a file's).
pub fn analyze(
    model: &str,
    lattice: &Lattice,
    points: &[DVec3],
    extra: Option<(&str, &Palette)>,
) -> Result<PruningReport> {
    let n = lattice.cv_count();
    let ks: Vec<usize> = REPORT_KS.iter().copied().filter(|&k| k <= n).collect();
    // Full weights per vertex, once.
    let mut all_weights = vec![0.0; points.len() * n];
    for (p, w) in points.iter().zip(all_weights.chunks_exact_mut(n)) {
        lattice.weights(*p, w);
    }
    let mut mass = Vec::new();
    let mut selections: Vec<(usize, PruneMode, Vec<prune::Selection>)> = Vec::new();
    for &k in &ks {
        let (mut sum, mut min) = (0.0, f64::INFINITY);
        for mode in [PruneMode::Renormalized, PruneMode::Continuous] {
            let chosen: Vec<prune::Selection> = all_weights
                .chunks_exact(n)
                .map(|w| prune::select(w, k, mode))
                .collect();
            if mode == PruneMode::Renormalized {
                for (s, w) in chosen.iter().zip(all_weights.chunks_exact(n)) {
                    let total: f64 = w.iter().sum();
                    let share = if total.abs() > 1e-300 {
                        s.captured / total
                    } else {
                        1.0
                    };
                    sum += share;
                    min = min.min(share);
                }
            }
            selections.push((k, mode, chosen));
        }
        mass.push(MassRow {
            k,
            mean: sum / points.len().max(1) as f64,
            min: if points.is_empty() { 1.0 } else { min },
        });
    }

    let mut deformations = standard_deformations(lattice);
    if let Some((name, palette)) = extra {
        deformations.push((name.to_string(), palette.clone()));
    }
    let diagonal = lattice.diagonal();
    let normals = vec![DVec3::Z; points.len()];
    let mut errors = Vec::new();
    for (name, palette) in &deformations {
        let (exact, _) = deform_reference(lattice, palette, points, &normals, NormalMode::Rest)?;
        let affines = palette.affines(lattice);
        for (k, mode, chosen) in &selections {
            let (mut max, mut sum) = (0.0f64, 0.0f64);
            for ((x, s), e) in points.iter().zip(chosen).zip(&exact) {
                let error = (pruned_position(&affines, s, *x) - *e).length() / diagonal;
                max = max.max(error);
                sum += error;
            }
            errors.push(ErrorRow {
                deformation: name.clone(),
                k: *k,
                mode: mode_name(*mode),
                max,
                mean: sum / points.len().max(1) as f64,
            });
        }
    }
    Ok(PruningReport {
        model: model.to_string(),
        vertices: points.len(),
        dims: lattice.dims,
        outside: lattice.outside,
        basis: lattice.bases,
        diagonal,
        mass,
        errors,
    })
}

fn pruned_position(affines: &[Affine], selection: &prune::Selection, x: DVec3) -> DVec3 {
    let mut p = x;
    for (&i, &w) in selection.indices.iter().zip(&selection.weights) {
        p += (affines[i as usize].apply(x) - x) * w;
    }
    p
}

fn mode_name(mode: PruneMode) -> &'static str {
    match mode {
        PruneMode::Renormalized => "renormalized",
        PruneMode::Continuous => "continuous",
    }
}

impl PruningReport {
    /// The printed tables.
    #[must_use]
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::new();
        let [nx, ny, nz] = self.dims;
        let _ = writeln!(
            out,
            "pruning report: {} ({} positions: the file's, before splitting by normal or material), lattice {nx}x{ny}x{nz} ({} CVs), {} basis, outside {:?}",
            self.model,
            self.vertices,
            nx * ny * nz,
            self.basis.map(|b| b.name()).join("/"),
            self.outside
        );
        let _ = writeln!(
            out,
            "\ncaptured weight (share of each vertex's total kept by top-K)"
        );
        let _ = writeln!(out, "{:>4}  {:>8}  {:>8}", "K", "mean", "min");
        for row in &self.mass {
            let _ = writeln!(
                out,
                "{:>4}  {:>7.1}%  {:>7.1}%",
                row.k,
                row.mean * 100.0,
                row.min * 100.0
            );
        }
        let _ = writeln!(
            out,
            "\nvertex error against exact, % of the box diagonal ({:.4})",
            self.diagonal
        );
        let mut names: Vec<&str> = Vec::new();
        for row in &self.errors {
            if !names.contains(&row.deformation.as_str()) {
                names.push(&row.deformation);
            }
        }
        for name in names {
            let _ = writeln!(out, "\n{name}");
            let _ = writeln!(
                out,
                "{:>4}  {:>12}  {:>12}  {:>12}  {:>12}",
                "K", "renorm max", "renorm mean", "cont max", "cont mean"
            );
            for mass in &self.mass {
                let find = |mode: &str| {
                    self.errors
                        .iter()
                        .find(|r| r.deformation == name && r.k == mass.k && r.mode == mode)
                        .map(|r| (r.max * 100.0, r.mean * 100.0))
                        .unwrap_or((f64::NAN, f64::NAN))
                };
                let (rmax, rmean) = find("renormalized");
                let (cmax, cmean) = find("continuous");
                let _ = writeln!(
                    out,
                    "{:>4}  {rmax:>11.4}%  {rmean:>11.4}%  {cmax:>11.4}%  {cmean:>11.4}%",
                    mass.k
                );
            }
        }
        out
    }

    /// The analysis as pretty JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Two panels: captured weight against K, and max error against K per deformation.
    pub fn chart(&self, path: &Path) -> Result<()> {
        let ks: Vec<f64> = self.mass.iter().map(|m| m.k as f64).collect();
        let k_max = ks.last().copied().unwrap_or(64.0);
        chart::write_chart(path, 1200, 520, |root| {
            let (left, right) = root.split_horizontally(520);
            let mut mass = ChartBuilder::on(&left)
                .caption("weight kept by top-K", (chart::FONT, 22))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d((0.8f64..k_max * 1.25).log_scale(), 0.0f64..105.0)
                .map_err(chart::err)?;
            mass.configure_mesh()
                .x_desc("K (log)")
                .x_label_formatter(&|k| format!("{k:.0}"))
                .y_desc("% of weight")
                .label_style((chart::FONT, 14))
                .draw()
                .map_err(chart::err)?;
            for (index, (label, values)) in [
                ("mean", self.mass.iter().map(|m| m.mean).collect::<Vec<_>>()),
                ("min", self.mass.iter().map(|m| m.min).collect()),
            ]
            .into_iter()
            .enumerate()
            {
                let color = chart::series_color(index);
                let series: Vec<(f64, f64)> = ks
                    .iter()
                    .zip(&values)
                    .map(|(&k, &v)| (k, v * 100.0))
                    .collect();
                mass.draw_series(LineSeries::new(series.clone(), color.stroke_width(2)))
                    .map_err(chart::err)?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                mass.draw_series(series.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(chart::err)?;
            }
            mass.configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .label_font((chart::FONT, 14))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(chart::err)?;

            let floor = 1e-7f64;
            let largest = self
                .errors
                .iter()
                .map(|e| e.max * 100.0)
                .fold(floor, f64::max);
            let mut error = ChartBuilder::on(&right)
                .caption(
                    "max vertex error vs exact (solid: renormalised, dashed: continuous)",
                    (chart::FONT, 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    (0.8f64..k_max * 1.25).log_scale(),
                    (floor..largest * 2.0).log_scale(),
                )
                .map_err(chart::err)?;
            error
                .configure_mesh()
                .x_desc("K (log); zero error is drawn at the floor")
                .x_label_formatter(&|k| format!("{k:.0}"))
                .y_desc("% of box diagonal (log)")
                .y_label_formatter(&|e| format!("{e:.0e}"))
                .label_style((chart::FONT, 14))
                .draw()
                .map_err(chart::err)?;
            let mut names: Vec<String> = Vec::new();
            for row in &self.errors {
                if !names.contains(&row.deformation) {
                    names.push(row.deformation.clone());
                }
            }
            for (index, name) in names.iter().enumerate() {
                let color = chart::series_color(index + 2);
                for mode in ["renormalized", "continuous"] {
                    let series: Vec<(f64, f64)> = self
                        .errors
                        .iter()
                        .filter(|r| &r.deformation == name && r.mode == mode)
                        .map(|r| (r.k as f64, (r.max * 100.0).max(floor)))
                        .collect();
                    if mode == "renormalized" {
                        error
                            .draw_series(LineSeries::new(series, color.stroke_width(2)))
                            .map_err(chart::err)?
                            .label(name.clone())
                            .legend(move |(x, y)| {
                                PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                            });
                    } else {
                        error
                            .draw_series(DashedLineSeries::new(series, 6, 4, color.stroke_width(2)))
                            .map_err(chart::err)?;
                    }
                }
            }
            error
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .label_font((chart::FONT, 14))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(chart::err)?;
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::{BoxFit, OutsidePolicy};

    fn grid_points() -> Vec<DVec3> {
        let mut points = Vec::new();
        for i in 0..9 {
            for j in 0..9 {
                for k in 0..9 {
                    points.push(DVec3::new(i as f64, j as f64 * 0.5, k as f64 * 2.0) / 8.0);
                }
            }
        }
        points
    }

    #[test]
    fn full_k_is_exact_and_mass_grows_with_k() {
        let points = grid_points();
        let lattice =
            Lattice::around(&points, [4, 4, 4], BoxFit::default(), OutsidePolicy::Clamp).unwrap();
        let report = analyze("grid", &lattice, &points, None).unwrap();
        assert_eq!(report.mass.len(), 7);
        for pair in report.mass.windows(2) {
            assert!(pair[1].mean >= pair[0].mean - 1e-12);
        }
        let last = report.mass.last().unwrap();
        assert!((last.mean - 1.0).abs() < 1e-12 && (last.min - 1.0).abs() < 1e-12);
        // Top-4 of a cubic lattice keeps roughly half the weight (DESIGN.md measures ~50%).
        let top4 = report.mass.iter().find(|m| m.k == 4).unwrap();
        assert!(top4.mean > 0.35 && top4.mean < 0.7, "{}", top4.mean);
        for row in report.errors.iter().filter(|r| r.k == 64) {
            assert!(row.max < 1e-12, "{row:?}");
        }
        for row in report.errors.iter().filter(|r| r.k == 4) {
            assert!(row.max > 1e-4, "pruning to 4 must cost something: {row:?}");
        }
        let table = report.table();
        assert!(table.contains("twist") && table.contains("renorm max"));
        let parsed: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
        assert_eq!(parsed["vertices"], 729);
    }
}
