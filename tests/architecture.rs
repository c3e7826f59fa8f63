//! The layering ARCHITECTURE.md describes, checked on the sources: the domain imports nothing
//! of Vulkan, the renderer nothing of scenes, and no source file grows past 700 lines.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The lines of `file` that name one of `modules` of this crate (`crate::render`, `super::gpu`
/// from a top-level module, `ash::`).
fn offending_lines(file: &Path, forbidden: &[&str]) -> Vec<String> {
    let text = std::fs::read_to_string(file).unwrap();
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let code = line.split("//").next().unwrap_or("");
            forbidden.iter().any(|f| code.contains(f))
        })
        .map(|(n, line)| format!("{}:{}: {}", file.display(), n + 1, line.trim()))
        .collect()
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn the_domain_knows_nothing_of_vulkan_or_the_renderer() {
    let domain = [
        "ffd",
        "sim",
        "skeleton",
        "mesh",
        "report",
        "scene",
        "view",
        "interact",
        "gltf_io",
        "overlay.rs",
        "deformable.rs",
        "shade.rs",
        "assets.rs",
    ];
    let forbidden = [
        "crate::render",
        "crate::gpu",
        "crate::player",
        "crate::cli",
        "ash::",
        "vk::",
    ];
    let mut problems = Vec::new();
    for part in domain {
        let path = src().join(part);
        let files = if path.is_dir() {
            sources(&path)
        } else {
            vec![path]
        };
        for file in files {
            problems.extend(offending_lines(&file, &forbidden));
        }
    }
    assert!(
        problems.is_empty(),
        "domain code reaches past its layer:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_renderer_knows_nothing_of_scenes() {
    let forbidden = ["crate::scene", "crate::player", "crate::cli", "crate::sim"];
    let problems: Vec<String> = sources(&src().join("render"))
        .iter()
        .flat_map(|f| offending_lines(f, &forbidden))
        .collect();
    assert!(
        problems.is_empty(),
        "render reaches up:\n{}",
        problems.join("\n")
    );
}

#[test]
fn no_source_file_is_over_700_lines() {
    let long: Vec<String> = sources(&src())
        .iter()
        .filter_map(|f| {
            let lines = std::fs::read_to_string(f).unwrap().lines().count();
            (lines > 700).then(|| format!("{} ({lines} lines)", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "split by idea: {}", long.join(", "));
}
