//! Frame-time profiles: samples per frame, mode and phase; order statistics; the printed
//! summary; CSV and JSON; and charts of the frame-time distribution, the phase breakdown and
//! the cost-against-vertex-count sweep. Domain code: the caller measures, this summarises.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use super::chart;
use crate::Result;

/// The phases of a frame, in the order they happen.
pub const PHASES: [&str; 10] = [
    "simulate",
    "palette",
    "upload",
    "cpu_deform",
    "record",
    "submit",
    "wait",
    "readback",
    "encode",
    "total",
];

/// One mode's measurements of one frame, in milliseconds (by [`PHASES`] index).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Sample {
    pub frame: usize,
    pub mode: usize,
    pub ms: [f64; PHASES.len()],
    /// Vertex-shader invocations of all surface passes, and how many passes there were.
    pub vertex_invocations: Option<u64>,
    pub surface_passes: u32,
    /// Mesh vertices each pass draws, and overlay vertices (shaded once each).
    pub surface_vertices: u64,
    pub overlay_vertices: u64,
    /// GPU ms of the compute and surface passes, where timestamps bracket work.
    pub gpu_ms: Option<[f64; 2]>,
}

/// Order statistics of a set of values.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stats {
    pub min: f64,
    pub median: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
}

impl Stats {
    /// Nearest-rank statistics of `values` (all zero when empty).
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let rank =
            |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
        Self {
            min: sorted[0],
            median: rank(0.5),
            p95: rank(0.95),
            p99: rank(0.99),
            max: sorted[sorted.len() - 1],
        }
    }
}

/// Where the profile ran.
#[derive(Debug, Clone, Serialize)]
pub struct Environment {
    pub cpu: String,
    pub cores: usize,
    pub device: String,
    pub driver: String,
    pub lp_num_threads: String,
    pub rayon_threads: usize,
    pub crusher: String,
    pub timestamps: String,
}

impl Environment {
    /// This machine, for `device` and `driver` as the context reports them.
    #[must_use]
    pub fn here(device: String, driver: String, timestamps: String) -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        Self {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            device,
            driver,
            lp_num_threads: std::env::var("LP_NUM_THREADS")
                .unwrap_or_else(|_| "unset (one per core)".into()),
            rayon_threads: rayon::current_num_threads(),
            crusher: env!("CARGO_PKG_VERSION").to_string(),
            timestamps,
        }
    }
}

/// One mode's summary.
#[derive(Debug, Clone, Serialize)]
pub struct ModeSummary {
    pub mode: String,
    /// Per phase, by [`PHASES`] name.
    pub phases: Vec<(String, Stats)>,
    /// Median vertex-shader invocations per frame (all surface passes).
    pub vertex_invocations: Option<u64>,
    /// Invocations per unique vertex and pass (median frame).
    pub invocations_per_vertex: Option<f64>,
    pub gpu_ms: Option<[Stats; 2]>,
}

impl ModeSummary {
    #[must_use]
    pub fn phase(&self, name: &str) -> Stats {
        self.phases
            .iter()
            .find(|(n, _)| n == name)
            .map(|p| p.1)
            .unwrap_or_default()
    }
}

/// A profile run's result.
#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    pub scene: String,
    pub vertices: usize,
    pub triangles: usize,
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub warmup: usize,
    pub readback: bool,
    pub environment: Environment,
    /// Vertex-shader invocations per unique vertex and pass with the file's index order and
    /// after vertex-cache optimisation.
    pub cache_before: Option<f64>,
    pub cache_after: Option<f64>,
    pub modes: Vec<ModeSummary>,
    /// Modes that cannot run at this size on this device, with the reason (a device limit).
    pub skipped: Vec<SkippedMode>,
    /// The process's resident memory through the run, where the OS reports it.
    pub memory: Option<MemoryUse>,
    #[serde(skip)]
    pub samples: Vec<Sample>,
}

/// Resident memory (the process's RSS) through a profile, in KiB.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MemoryUse {
    /// After the warm-up frames (after the first frame when there are none).
    pub after_warmup_kib: u64,
    /// The largest of the samples taken through the measured frames.
    pub peak_kib: u64,
    /// After the last frame.
    pub end_kib: u64,
}

impl MemoryUse {
    /// Growth from the end of the warm-up to the last frame, in per cent.
    #[must_use]
    pub fn growth_percent(&self) -> f64 {
        (self.end_kib as f64 / self.after_warmup_kib.max(1) as f64 - 1.0) * 100.0
    }
}

/// A requested mode left out of a profile.
#[derive(Debug, Clone, Serialize)]
pub struct SkippedMode {
    pub mode: String,
    pub reason: String,
}

impl Profile {
    /// Summarises `samples` of `mode_names`.
    #[must_use]
    pub fn summarise(mode_names: &[String], samples: &[Sample]) -> Vec<ModeSummary> {
        mode_names
            .iter()
            .enumerate()
            .map(|(m, name)| {
                let mine: Vec<&Sample> = samples.iter().filter(|s| s.mode == m).collect();
                let phases = PHASES
                    .iter()
                    .enumerate()
                    .map(|(p, phase)| {
                        (
                            phase.to_string(),
                            Stats::of(&mine.iter().map(|s| s.ms[p]).collect::<Vec<_>>()),
                        )
                    })
                    .collect();
                let totals: Vec<f64> = mine
                    .iter()
                    .filter_map(|s| s.vertex_invocations.map(|v| v as f64))
                    .collect();
                let per_vertex: Vec<f64> = mine
                    .iter()
                    .filter(|s| s.surface_vertices > 0)
                    .filter_map(|s| {
                        s.vertex_invocations.map(|v| {
                            v.saturating_sub(s.overlay_vertices) as f64
                                / (s.surface_passes.max(1) as u64 * s.surface_vertices) as f64
                        })
                    })
                    .collect();
                let gpu = |i: usize| {
                    Stats::of(
                        &mine
                            .iter()
                            .filter_map(|s| s.gpu_ms.map(|g| g[i]))
                            .collect::<Vec<_>>(),
                    )
                };
                ModeSummary {
                    mode: name.clone(),
                    phases,
                    vertex_invocations: (!totals.is_empty())
                        .then(|| Stats::of(&totals).median as u64),
                    invocations_per_vertex: (!per_vertex.is_empty())
                        .then(|| Stats::of(&per_vertex).median),
                    gpu_ms: mine
                        .iter()
                        .any(|s| s.gpu_ms.is_some())
                        .then(|| [gpu(0), gpu(1)]),
                }
            })
            .collect()
    }

    /// The printed summary.
    #[must_use]
    pub fn table(&self) -> String {
        let mut out = String::new();
        let e = &self.environment;
        let _ = writeln!(
            out,
            "profile: {} ({} vertices, {} triangles) at {}x{}, {} frames after {} warm-up, modes interleaved frame by frame{}",
            self.scene,
            self.vertices,
            self.triangles,
            self.width,
            self.height,
            self.frames,
            self.warmup,
            if self.readback { "" } else { ", no readback" }
        );
        let _ = writeln!(
            out,
            "CPU {} ({} cores), rayon {} threads, LP_NUM_THREADS {}",
            e.cpu, e.cores, e.rayon_threads, e.lp_num_threads
        );
        let _ = writeln!(out, "device {}; driver {}", e.device, e.driver);
        let _ = writeln!(out, "GPU timestamps: {}", e.timestamps);
        if let (Some(before), Some(after)) = (self.cache_before, self.cache_after) {
            let _ = writeln!(
                out,
                "vertex-shader invocations per unique vertex and pass: {before:.3} in file order, {after:.3} after vertex-cache ordering"
            );
        }
        let _ = writeln!(
            out,
            "\nframe time, ms (CPU wall clock, simulation and palette included)"
        );
        let _ = writeln!(
            out,
            "{:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>12} {:>8}",
            "mode", "min", "median", "p95", "p99", "max", "VS inv/frame", "inv/vtx"
        );
        for m in &self.modes {
            let t = m.phase("total");
            let _ = writeln!(
                out,
                "{:<16} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>12} {:>8}",
                m.mode,
                t.min,
                t.median,
                t.p95,
                t.p99,
                t.max,
                m.vertex_invocations.map_or("-".into(), |v| v.to_string()),
                m.invocations_per_vertex
                    .map_or("-".into(), |v| format!("{v:.3}"))
            );
        }
        for s in &self.skipped {
            let _ = writeln!(out, "{:<16} skipped: {}", s.mode, s.reason);
        }
        if let Some(m) = self.memory {
            let mib = |kib: u64| kib as f64 / 1024.0;
            let _ = writeln!(
                out,
                "resident memory: {:.1} MiB after warm-up, {:.1} MiB peak, {:.1} MiB at the end ({:+.2}%)",
                mib(m.after_warmup_kib),
                mib(m.peak_kib),
                mib(m.end_kib),
                m.growth_percent()
            );
        }
        let _ = writeln!(out, "\nmedian per phase, ms");
        let _ = write!(out, "{:<16}", "mode");
        for phase in &PHASES[..PHASES.len() - 1] {
            let _ = write!(out, " {phase:>11}");
        }
        let _ = writeln!(out);
        for m in &self.modes {
            let _ = write!(out, "{:<16}", m.mode);
            for phase in &PHASES[..PHASES.len() - 1] {
                let _ = write!(out, " {:>11.4}", m.phase(phase).median);
            }
            let _ = writeln!(out);
        }
        out
    }

    /// One row per frame and mode.
    #[must_use]
    pub fn csv(&self) -> String {
        let mut out = String::from("frame,mode");
        for phase in PHASES {
            let _ = write!(out, ",{phase}_ms");
        }
        out.push_str(",vs_invocations,surface_passes,gpu_compute_ms,gpu_passes_ms\n");
        for s in &self.samples {
            let _ = write!(out, "{},{}", s.frame, self.modes[s.mode].mode);
            // Microsecond resolution: the clock's useful precision, and no float noise.
            for v in s.ms {
                let _ = write!(out, ",{v:.4}");
            }
            let vs = format!(
                "{},{}",
                s.vertex_invocations
                    .map_or(String::new(), |v| v.to_string()),
                s.surface_passes
            );
            let gpu = s
                .gpu_ms
                .map_or(",".into(), |g| format!("{:.4},{:.4}", g[0], g[1]));
            let _ = writeln!(out, ",{vs},{gpu}");
        }
        out
    }

    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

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

/// One point of a sweep: median frame ms per requested mode at a vertex count (`None`
/// where the mode was skipped at that size).
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    pub vertices: usize,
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
    fn nearest_rank_statistics() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Stats::of(&values);
        assert_eq!(
            (s.min, s.median, s.p95, s.p99, s.max),
            (1.0, 50.0, 95.0, 99.0, 100.0)
        );
        assert_eq!(Stats::of(&[]), Stats::default());
        assert_eq!(Stats::of(&[3.0]).p99, 3.0);
    }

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
