//! Frame-time profiles: samples per frame, mode and phase; the summary per mode (order
//! statistics from [`super::stats`]); the printed table, CSV and JSON. The charts are in
//! [`chart`], the cost-against-vertex-count sweep in [`sweep`]. Domain code: the caller
//! measures, this summarises.

pub mod chart;
pub mod sweep;

use std::fmt::Write as _;

use serde::Serialize;

pub use super::stats::Stats;
pub use sweep::{SweepPoint, sweep_chart, sweep_table};

/// The phases of a frame, in the order they happen: `simulate` is each object's own step,
/// `contacts` keeping several objects apart; `total` is the whole frame.
pub const PHASES: [&str; 11] = [
    "simulate",
    "contacts",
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
    /// The frame number (after the warm-up).
    pub frame: usize,
    /// The mode's index in the profile's list.
    pub mode: usize,
    /// Milliseconds per phase (see [`PHASES`]).
    pub ms: [f64; PHASES.len()],
    /// Vertex-shader invocations of all surface passes, and how many passes there were.
    pub vertex_invocations: Option<u64>,
    /// Surface passes drawn.
    pub surface_passes: u32,
    /// Mesh vertices each pass draws, and overlay vertices (shaded once each).
    pub surface_vertices: u64,
    /// Overlay vertices drawn.
    pub overlay_vertices: u64,
    /// GPU ms of the compute and surface passes, where timestamps bracket work.
    pub gpu_ms: Option<[f64; 2]>,
}

/// Where the profile ran.
#[derive(Debug, Clone, Serialize)]
pub struct Environment {
    /// The CPU's model name.
    pub cpu: String,
    /// Its cores.
    pub cores: usize,
    /// The Vulkan device.
    pub device: String,
    /// Its driver and version.
    pub driver: String,
    /// `LP_NUM_THREADS` as set (lavapipe's rasteriser threads).
    pub lp_num_threads: String,
    /// rayon's worker threads.
    pub rayon_threads: usize,
    /// crusher's version.
    pub crusher: String,
    /// Whether GPU timestamps bracket work on this device, and why.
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
    /// The mode's name.
    pub mode: String,
    /// Per phase, by [`PHASES`] name.
    pub phases: Vec<(String, Stats)>,
    /// Median vertex-shader invocations per frame (all surface passes).
    pub vertex_invocations: Option<u64>,
    /// Invocations per unique vertex and pass (median frame).
    pub invocations_per_vertex: Option<f64>,
    /// Statistics of the GPU ms of the compute and surface passes, where measured.
    pub gpu_ms: Option<[Stats; 2]>,
}

impl ModeSummary {
    /// The statistics of phase `name` (zeros for an unknown name).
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
    /// The scene profiled.
    pub scene: String,
    /// Its objects.
    pub objects: usize,
    /// The deformable meshes they are drawn as: objects that share a model are instances of
    /// one mesh, drawn in one draw per pass.
    pub meshes: usize,
    /// Vertices of every object's mesh.
    pub vertices: usize,
    /// Their triangles.
    pub triangles: usize,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Measured frames per mode.
    pub frames: usize,
    /// Frames run before measuring.
    pub warmup: usize,
    /// Whether the image was read back.
    pub readback: bool,
    /// Where it ran.
    pub environment: Environment,
    /// Vertex-shader invocations per unique vertex and pass with the file's index order and
    /// after vertex-cache optimisation.
    pub cache_before: Option<f64>,
    /// Invocations per vertex and pass in the optimised order.
    pub cache_after: Option<f64>,
    /// One summary per mode.
    pub modes: Vec<ModeSummary>,
    /// Modes that cannot run at this size on this device, with the reason (a device limit).
    pub skipped: Vec<SkippedMode>,
    /// The process's resident memory through the run, where the OS reports it.
    pub memory: Option<MemoryUse>,
    /// Every measured frame.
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
    /// The mode.
    pub mode: String,
    /// What ruled it out.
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
            "profile: {} ({}{} vertices, {} triangles) at {}x{}, {} frames after {} warm-up, modes interleaved frame by frame{}",
            self.scene,
            if self.objects == self.meshes && self.objects > 1 {
                format!("{} objects, a mesh each, ", self.objects)
            } else if self.objects > 1 {
                format!(
                    "{} objects drawn as {} instanced mesh{}, ",
                    self.objects,
                    self.meshes,
                    if self.meshes == 1 { "" } else { "es" }
                )
            } else {
                String::new()
            },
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

    /// The profile as pretty JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}
