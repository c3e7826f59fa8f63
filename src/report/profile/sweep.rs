//! The sweep: a profile's median frame time per mode at several vertex counts, as a table and
//! a chart of cost against vertex count.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::Result;
use crate::report::chart;

/// One point of a sweep: median frame ms per requested mode at a vertex count (`None`
/// where the mode was skipped at that size).
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    /// The mesh's vertex count.
    pub vertices: usize,
    /// Median frame ms per requested mode (`None`: skipped at this size).
    pub median_ms: Vec<(String, Option<f64>)>,
}

fn sweep_names(points: &[SweepPoint]) -> Vec<String> {
    points
        .first()
        .map(|p| p.median_ms.iter().map(|m| m.0.clone()).collect())
        .unwrap_or_default()
}

/// The printed sweep table (`-` for a mode skipped at that size).
#[must_use]
pub fn sweep_table(points: &[SweepPoint]) -> String {
    let mut out = String::from("median frame time, ms, against vertex count\n");
    let _ = write!(out, "{:>10}", "vertices");
    for name in &sweep_names(points) {
        let _ = write!(out, " {name:>14}");
    }
    let _ = writeln!(out);
    for p in points {
        let _ = write!(out, "{:>10}", p.vertices);
        for (_, ms) in &p.median_ms {
            match ms {
                Some(ms) => {
                    let _ = write!(out, " {ms:>14.3}");
                }
                None => {
                    let _ = write!(out, " {:>14}", "-");
                }
            }
        }
        let _ = writeln!(out);
    }
    out
}

/// Cost against vertex count, log-log, one line per mode.
pub fn sweep_chart(points: &[SweepPoint], path: &Path) -> Result<()> {
    let names = sweep_names(points);
    let (lo_v, hi_v) = (
        points
            .iter()
            .map(|p| p.vertices as f64)
            .fold(f64::INFINITY, f64::min)
            .max(1.0),
        points.iter().map(|p| p.vertices as f64).fold(1.0, f64::max),
    );
    let (lo_t, hi_t) = (
        points
            .iter()
            .flat_map(|p| p.median_ms.iter().filter_map(|m| m.1))
            .fold(f64::INFINITY, f64::min)
            .max(1e-3),
        points
            .iter()
            .flat_map(|p| p.median_ms.iter().filter_map(|m| m.1))
            .fold(1e-3, f64::max),
    );
    chart::write_chart(path, 900, 560, |root| {
        let mut c = ChartBuilder::on(root)
            .caption("median frame time against vertex count", (chart::FONT, 20))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(
                (lo_v * 0.7..hi_v * 1.4).log_scale(),
                (lo_t * 0.7..hi_t * 1.4).log_scale(),
            )
            .map_err(chart::err)?;
        c.configure_mesh()
            .x_desc("vertices (log)")
            .y_desc("ms (log)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style((chart::FONT, 13))
            .draw()
            .map_err(chart::err)?;
        for (m, name) in names.iter().enumerate() {
            let color = chart::series_color(m);
            let series: Vec<(f64, f64)> = points
                .iter()
                .filter_map(|p| Some((p.vertices as f64, p.median_ms[m].1?)))
                .collect();
            c.draw_series(LineSeries::new(series.clone(), color.stroke_width(2)))
                .map_err(chart::err)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                });
            c.draw_series(series.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(chart::err)?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((chart::FONT, 13))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()
            .map_err(chart::err)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_table_marks_skipped_modes() {
        let point = |vertices, storage| SweepPoint {
            vertices,
            median_ms: vec![
                ("top4".into(), Some(1.5)),
                ("full64+storage".into(), storage),
            ],
        };
        let table = sweep_table(&[point(1_000, Some(2.25)), point(1_000_000, None)]);
        let rows: Vec<Vec<&str>> = table
            .lines()
            .skip(2)
            .map(|l| l.split_whitespace().collect())
            .collect();
        assert_eq!(
            rows,
            [
                vec!["1000", "1.500", "2.250"],
                vec!["1000000", "1.500", "-"]
            ]
        );
    }
}
