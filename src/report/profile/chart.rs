//! The profile chart: each mode's frame-time distribution (left) and its median phase
//! breakdown as stacked bars (right).

use std::path::Path;

use plotters::prelude::*;

use super::{PHASES, Profile};
use crate::Result;
use crate::report::chart;

impl Profile {
    /// Left: each mode's frame-time distribution (min, p5..p95 box, median, max). Right: the
    /// median phase breakdown as stacked bars.
    pub fn chart(&self, path: &Path) -> Result<()> {
        let names: Vec<String> = self.modes.iter().map(|m| m.mode.clone()).collect();
        let count = names.len().max(1);
        let totals: Vec<Vec<f64>> = (0..count)
            .map(|m| {
                self.samples
                    .iter()
                    .filter(|s| s.mode == m)
                    .map(|s| s.ms[PHASES.len() - 1])
                    .collect()
            })
            .collect();
        let top = totals.iter().flatten().copied().fold(1e-6, f64::max) * 1.1;
        chart::write_chart(path, 1280, 560, |root| {
            let (left, right) = root.split_horizontally(640);
            let mut c = mode_axes(
                &left,
                "frame time per mode (box: p5-p95, line: median)",
                &names,
                top,
            )?;
            for (m, values) in totals.iter().enumerate() {
                if values.is_empty() {
                    continue;
                }
                let mut sorted = values.clone();
                sorted.sort_by(f64::total_cmp);
                let q = |p: f64| sorted[((p * sorted.len() as f64) as usize).min(sorted.len() - 1)];
                let x = m as f64;
                let color = chart::series_color(m);
                c.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.3, q(0.05)), (x + 0.3, q(0.95))],
                    color.mix(0.4).filled(),
                )))
                .map_err(chart::err)?;
                c.draw_series(std::iter::once(PathElement::new(
                    [(x - 0.3, q(0.5)), (x + 0.3, q(0.5))],
                    BLACK.stroke_width(2),
                )))
                .map_err(chart::err)?;
                c.draw_series(std::iter::once(PathElement::new(
                    [(x, sorted[0]), (x, sorted[sorted.len() - 1])],
                    color.stroke_width(1),
                )))
                .map_err(chart::err)?;
            }
            // Phase breakdown.
            let phases = &PHASES[..PHASES.len() - 1];
            let stacks: Vec<Vec<f64>> = self
                .modes
                .iter()
                .map(|m| phases.iter().map(|p| m.phase(p).median).collect())
                .collect();
            let tallest = stacks
                .iter()
                .map(|s| s.iter().sum::<f64>())
                .fold(1e-6, f64::max)
                // Headroom above the bars for the legend.
                * 1.9;
            let mut b = mode_axes(&right, "median time per phase", &names, tallest)?;
            for (p, phase) in phases.iter().enumerate() {
                let color = chart::series_color(p);
                b.draw_series(stacks.iter().enumerate().map(|(m, stack)| {
                    let below: f64 = stack[..p].iter().sum();
                    let x = m as f64;
                    Rectangle::new(
                        [(x - 0.35, below), (x + 0.35, below + stack[p])],
                        color.filled(),
                    )
                }))
                .map_err(chart::err)?
                .label(*phase)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
            }
            b.configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font((chart::FONT, 12))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.85))
                .draw()
                .map_err(chart::err)?;
            Ok(())
        })
    }
}

/// A chart panel with one column per mode (labelled with its name, at x = 0, 1, ...) and
/// milliseconds from 0 to `top` up the side.
fn mode_axes<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    names: &[String],
    top: f64,
) -> std::result::Result<
    ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    String,
> {
    let count = names.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (chart::FONT, 18))
        .margin(12)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..count as f64 - 0.5, 0.0..top)
        .map_err(chart::err)?;
    let label_names = names.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(count)
        .x_label_formatter(&move |x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                label_names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("ms")
        .label_style((chart::FONT, 13))
        .draw()
        .map_err(chart::err)?;
    Ok(chart)
}
