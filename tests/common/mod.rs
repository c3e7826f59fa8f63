//! Shared helpers for the integration tests: a validated Vulkan context, the test models, and
//! golden-image comparison.
#![allow(dead_code)]
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crusher::gpu::{Context, ContextDesc, ValidationReport};
use crusher::render::Readback;

/// Whether the tests run in CI, where GPU tests must not be skipped.
pub fn in_ci() -> bool {
    std::env::var_os("CI").is_some()
}

/// A Vulkan context with validation and synchronisation validation on, or `None` (after
/// printing why) where no Vulkan device exists and `CI` is unset. In CI a missing device fails.
pub fn gpu() -> Option<Arc<Context>> {
    let _ = env_logger::builder().is_test(true).try_init();
    match Context::new(&ContextDesc {
        validation: true,
        ..ContextDesc::default()
    }) {
        Ok(ctx) => Some(ctx),
        Err(e @ (crusher::Error::NoDevice { .. } | crusher::Error::NoLoader { .. }))
            if !in_ci() =>
        {
            eprintln!("skipping GPU test: {e}");
            None
        }
        Err(e) => panic!("cannot open a validated Vulkan context: {e}"),
    }
}

/// Drops `ctx` (which must be the last reference) and asserts that validation reported
/// nothing and the allocator leaked nothing, teardown included.
pub fn finish_clean(ctx: Arc<Context>) {
    let report: Arc<ValidationReport> = ctx.validation_report();
    assert_eq!(
        Arc::strong_count(&ctx),
        1,
        "a GPU resource outlives the test"
    );
    drop(ctx);
    assert_eq!(
        report.problems(),
        0,
        "validation reported {report:?} (see the log above)"
    );
}

/// A model the tests use: the article's car from `assets/models/` (the built-in
/// `builtin:lander-car`), any other from `tests/data/models/` (sources and licences in its
/// README). Both folders are part of the repository, so the model is always there.
pub fn test_model(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = if name == "lander-car.obj" {
        root.join("assets/models").join(name)
    } else {
        root.join("tests/data/models").join(name)
    };
    assert!(path.exists(), "test model {} is missing", path.display());
    path
}

/// How far a rendered image may drift from its reference. Renders are bit-identical run to run
/// on one machine; the slack absorbs rasteriser and LLVM differences between Mesa versions,
/// which move edge pixels and band boundaries but not the picture: a pixel counts as different
/// when any channel differs by more than `channel`, and at most `fraction` of pixels may.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    pub channel: u8,
    pub fraction: f64,
}

impl Tolerance {
    /// At most `fraction` of pixels differ by more than `channel` in any channel.
    pub const fn new(channel: u8, fraction: f64) -> Self {
        Self { channel, fraction }
    }
}

/// A scratch path for test `name` of suite `suite`, unique to this process, with nothing
/// there (for tests that check what a command leaves behind).
pub fn temp_path(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crusher-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// An empty scratch folder for test `name` of suite `suite`, unique to this process.
pub fn temp_dir(suite: &str, name: &str) -> PathBuf {
    let dir = temp_path(suite, name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A JSON file, parsed.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A deterministic generator (a 64-bit LCG) of uniform values in -1..1, for random palettes
/// that are the same on every run.
pub struct Random(u64);

impl Random {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next value in -1..1.
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as f64 / (1u64 << 31) as f64) * 2.0 - 1.0
    }
}

/// Compares `actual` with `tests/golden/NAME.png`. `CRUSHER_BLESS=1` (re)writes the reference;
/// nothing else does. On failure, `NAME-actual.png` and `NAME-diff.png` are written beside it.
pub fn assert_golden(name: &str, actual: &image::RgbImage, tolerance: Tolerance) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let reference_path = dir.join(format!("{name}.png"));
    if std::env::var("CRUSHER_BLESS").is_ok_and(|v| v == "1") {
        actual.save(&reference_path).unwrap();
        eprintln!("blessed {}", reference_path.display());
        return;
    }
    let reference = image::open(&reference_path)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (bless with CRUSHER_BLESS=1)",
                reference_path.display()
            )
        })
        .into_rgb8();
    assert_eq!(
        reference.dimensions(),
        actual.dimensions(),
        "{name}: size differs from the reference"
    );
    let mut diff = image::RgbImage::new(actual.width(), actual.height());
    let mut differing = 0usize;
    let mut worst = 0u8;
    for ((a, r), d) in actual
        .pixels()
        .zip(reference.pixels())
        .zip(diff.pixels_mut())
    {
        let delta = (0..3).map(|c| a[c].abs_diff(r[c])).max().unwrap_or(0);
        worst = worst.max(delta);
        if delta > tolerance.channel {
            differing += 1;
            *d = image::Rgb([255, 0, 255]);
        } else {
            let grey = (r[0] as u16 + r[1] as u16 + r[2] as u16) / 12;
            *d = image::Rgb([grey as u8; 3]);
        }
    }
    let fraction = differing as f64 / (actual.width() * actual.height()) as f64;
    if fraction > tolerance.fraction {
        let actual_path = dir.join(format!("{name}-actual.png"));
        let diff_path = dir.join(format!("{name}-diff.png"));
        actual.save(&actual_path).unwrap();
        diff.save(&diff_path).unwrap();
        panic!(
            "{name}: {:.3}% of pixels differ by more than {} (allowed {:.3}%, worst {worst}); wrote {} and {}",
            fraction * 100.0,
            tolerance.channel,
            tolerance.fraction * 100.0,
            actual_path.display(),
            diff_path.display()
        );
    }
}

/// The `crusher` binary with validation on (`CRUSHER_VALIDATE=1`), for tests that run it.
pub fn crusher_command() -> std::process::Command {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_crusher"));
    command.env("CRUSHER_VALIDATE", "1");
    command
}

/// The lines of `stderr` that report a problem: errors, and warnings (validation messages and
/// teardown leaks are logged as one or the other).
pub fn problem_lines(stderr: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(stderr)
        .lines()
        .filter(|l| l.starts_with("error:") || l.starts_with("warn:"))
        .map(str::to_string)
        .collect()
}

/// Asserts that a `crusher` run succeeded and printed no error or warning.
pub fn assert_clean_run(output: &std::process::Output) {
    let problems = problem_lines(&output.stderr);
    assert!(
        output.status.success() && problems.is_empty(),
        "crusher exited with {} and printed:\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The largest position distance between paired vertices as a fraction of `diagonal`, and the
/// largest angle between their normals in radians.
pub fn max_vertex_error(
    a: &[crusher::mesh::SurfaceVertex],
    b: &[crusher::mesh::SurfaceVertex],
    diagonal: f64,
) -> (f64, f64) {
    use glam::Vec3;
    let mut position = 0.0f64;
    let mut angle = 0.0f64;
    for (a, b) in a.iter().zip(b) {
        let distance = (Vec3::from(a.position) - Vec3::from(b.position)).length() as f64;
        position = position.max(distance / diagonal);
        let cos = Vec3::from(a.normal)
            .dot(Vec3::from(b.normal))
            .clamp(-1.0, 1.0) as f64;
        angle = angle.max(cos.acos());
    }
    (position, angle)
}

/// Draws `player`'s current frame on the GPU with `settings` (capture on) and checks the drawn
/// surface against the CPU's for the same settings: positions within 1e-5 of `diagonal`,
/// normals within 2e-3 rad, and the surface moved more than `min_moved` of `diagonal` from
/// `rest` (so the check cannot pass on a frame where nothing happens). `context` names the case.
pub fn assert_gpu_equals_cpu(
    player: &mut crusher::player::Player,
    settings: crusher::ffd::DeformSettings,
    rest: &[crusher::mesh::SurfaceVertex],
    diagonal: f64,
    min_moved: f64,
    context: &str,
) {
    let settings = crusher::ffd::DeformSettings {
        capture: true,
        ..settings
    };
    let style = player.style;
    let gpu = player
        .render_with(settings, &style, Readback::Skip)
        .unwrap_or_else(|e| panic!("{context}: {e}"))
        .captured
        .unwrap();
    let cpu = player.cpu_surface(&settings).unwrap();
    let (moved, _) = max_vertex_error(&gpu, rest, diagonal);
    assert!(moved > min_moved, "{context}: nothing moved ({moved})");
    let (position, angle) = max_vertex_error(&gpu, &cpu, diagonal);
    assert!(
        position < 1e-5,
        "{context}: position error {position:e} of the diagonal"
    );
    assert!(angle < 2e-3, "{context}: normal error {angle:e} rad");
}

/// Runs `crusher ARGS...` in this process on `session`.
pub fn run_cli(session: &crusher::cli::Session, args: &[&str]) -> crusher::Result<()> {
    use clap::Parser as _;
    let mut argv = vec!["crusher"];
    argv.extend_from_slice(args);
    let cli = crusher::cli::Cli::try_parse_from(argv).expect("valid arguments");
    crusher::cli::run_in(session, cli.command)
}

/// A live session of the `lander` scene drawn at `size` (the viewer's tests).
pub fn lander_live(size: [u32; 2], paused: bool, record: bool) -> crusher::live::LiveOptions {
    crusher::live::LiveOptions {
        scene: "lander".into(),
        model: None,
        fit: crusher::assets::Fit::Place,
        overrides: crusher::player::PlayerOverrides {
            size: Some(size),
            ..crusher::player::PlayerOverrides::default()
        },
        out_dir: std::env::temp_dir(),
        record,
        paused,
    }
}

/// Every blend mode with each of its paths: what the GPU-against-CPU tests draw.
pub fn blend_paths() -> Vec<(crusher::ffd::BlendMode, crusher::ffd::FullPath)> {
    use crusher::ffd::{BlendMode, FullPath, PruneMode};
    let top = |k, mode| BlendMode::Top { k, mode };
    vec![
        (top(4, PruneMode::Renormalized), FullPath::Auto),
        (top(8, PruneMode::Renormalized), FullPath::Auto),
        (top(4, PruneMode::Continuous), FullPath::Auto),
        (top(8, PruneMode::Continuous), FullPath::Auto),
        (BlendMode::Full64, FullPath::Attributes),
        (BlendMode::Full64, FullPath::Storage),
        (BlendMode::Exact, FullPath::Auto),
        (BlendMode::Cpu, FullPath::Auto),
    ]
}

/// One GPU-against-CPU case: its settings (capture on) and its name in messages.
pub fn blend_case(
    blend: crusher::ffd::BlendMode,
    full_path: crusher::ffd::FullPath,
    normals: crusher::ffd::NormalMode,
    prepass: bool,
) -> (crusher::ffd::DeformSettings, String) {
    let settings = crusher::ffd::DeformSettings {
        blend,
        normals,
        prepass,
        full_path,
        capture: true,
    };
    let name = format!("{blend} {full_path:?} {} prepass {prepass}", normals.name());
    (settings, name)
}

/// Every normal mode `blend` draws (Jacobian normals where its weights have gradients).
pub fn normal_modes(blend: crusher::ffd::BlendMode) -> Vec<crusher::ffd::NormalMode> {
    use crusher::ffd::NormalMode;
    let mut modes = vec![NormalMode::Rest, NormalMode::Blended, NormalMode::Recompute];
    if blend.has_weight_gradients() {
        modes.push(NormalMode::Jacobian);
    }
    modes
}
