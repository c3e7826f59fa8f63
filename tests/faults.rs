//! Fault injection: an allocation failure, and device loss at submit or at a fence wait, each
//! end the command with a clean error, and the context still tears down with validation silent
//! and no allocation leaked. A loss mid-animation keeps the finished frames whole.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use common::run_cli as run;

use std::sync::Arc;

use crusher::cli::Session;
use crusher::gpu::{Context, ContextDesc, FaultPlan};

/// A validated context that injects `plan`, or `None` where the GPU tests skip.
fn faulty_gpu(plan: &str) -> Option<Arc<Context>> {
    // Opening (and dropping) the plain context first applies the skip rules of every GPU test.
    common::gpu()?;
    Some(
        Context::new(&ContextDesc {
            validation: true,
            fault: Some(FaultPlan::parse(plan).unwrap()),
            ..ContextDesc::default()
        })
        .expect("a validated context"),
    )
}

#[test]
fn injected_faults_are_clean_errors_and_teardown_stays_clean() {
    let cases = [
        ("allocation", "out of device memory"),
        ("allocation:4", "out of device memory"),
        ("submit", "device was lost (vkQueueSubmit2"),
        ("wait", "device was lost (vkWaitForFences"),
    ];
    for (plan, expected) in cases {
        let Some(ctx) = faulty_gpu(plan) else { return };
        let dir = common::temp_path("faults", &plan.replace(':', "-"));
        let out = dir.join("taxi.png");
        {
            let session = Session::with_context(ctx.clone());
            let error = run(
                &session,
                &["render", "--size", "96x72", "--out", out.to_str().unwrap()],
            )
            .expect_err(plan)
            .to_string();
            assert!(error.contains(expected), "{plan}: {error}");
            if plan.starts_with("submit") || plan.starts_with("wait") {
                // A lost device stays lost, as a real one does.
                let again = run(
                    &session,
                    &["render", "--size", "96x72", "--out", out.to_str().unwrap()],
                )
                .expect_err("the device stays lost")
                .to_string();
                assert!(again.contains("device was lost"), "{plan}: {again}");
            }
        }
        assert!(!out.exists(), "{plan}: an image was written");
        common::finish_clean(ctx);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_loss_mid_animation_keeps_finished_frames_whole_and_writes_no_gif() {
    if common::gpu().is_none() {
        return;
    }
    let out = common::temp_path("faults", "animate");
    let output = common::crusher_command()
        .env("CRUSHER_INJECT_FAULT", "submit:4")
        .args([
            "-q",
            "animate",
            "--scene",
            "taxi-anvil",
            "--frames",
            "8",
            "--size",
            "64x48",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let problems = common::problem_lines(&output.stderr);
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].contains("device was lost"), "{problems:?}");
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    // The frames finished before the loss, 0, 1, ... in order, and no GIF: the fourth
    // submission is lost, so at least one frame and fewer than eight were written.
    assert!(!names.is_empty() && names.len() < 8, "{names:?}");
    let expected: Vec<String> = (0..names.len())
        .map(|k| format!("frame_{k:04}.png"))
        .collect();
    assert_eq!(names, expected);
    for name in &names {
        let image = image::open(out.join(name)).expect("a finished frame is a whole PNG");
        assert_eq!((image.width(), image.height()), (64, 48));
    }
    let _ = std::fs::remove_dir_all(&out);
}
