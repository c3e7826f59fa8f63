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
        "assets",
        "channel.rs",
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
fn the_gpu_layer_knows_nothing_above_it() {
    // `gpu` owns Vulkan objects; what they hold (formats, layouts) is given by its callers.
    let forbidden = [
        "crate::render",
        "crate::scene",
        "crate::player",
        "crate::cli",
        "crate::live",
        "crate::window",
    ];
    let problems: Vec<String> = sources(&src().join("gpu"))
        .iter()
        .flat_map(|f| offending_lines(f, &forbidden))
        .collect();
    assert!(
        problems.is_empty(),
        "gpu reaches up:\n{}",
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

#[path = "architecture/import_graph.rs"]
mod import_graph;

#[test]
fn no_source_files_import_each_other_round_a_circle() {
    let graph = import_graph::Graph::read(&src(), sources(&src()));
    let circles = graph.circles();
    let text: Vec<String> = circles
        .iter()
        .map(|circle| graph.describe(circle, &src()))
        .collect();
    assert!(
        circles.is_empty(),
        "source files that need each other (move each thing to the file that owns it):\n{}",
        text.join("\n\n")
    );
}

/// A little crate in a temporary folder: `(path under src, text)`.
fn toy_crate(name: &str, files: &[(&str, &str)]) -> (PathBuf, import_graph::Graph) {
    let root = std::env::temp_dir().join(format!(
        "crusher-import-graph-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&root);
    for (path, text) in files {
        let path = root.join(path);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    let graph = import_graph::Graph::read(&root, sources(&root));
    (root, graph)
}

#[test]
fn the_circle_checker_catches_a_circle_and_follows_re_exports() {
    // b names a's type by a `use`, a calls b's function by a path: a circle.
    let (root, graph) = toy_crate(
        "circle",
        &[
            ("lib.rs", "mod a;\nmod b;\n"),
            (
                "a.rs",
                "pub struct Apple;\npub fn make() { crate::b::bake(); }\n",
            ),
            (
                "b.rs",
                "use crate::a::Apple;\n// crate::a::make() in a comment is no need\npub fn bake() -> Option<Apple> { None }\n",
            ),
        ],
    );
    let circles = graph.circles();
    assert_eq!(circles.len(), 1, "{circles:?}");
    let text = graph.describe(&circles[0], &root);
    assert!(text.contains("a.rs:2 needs b.rs"), "{text}");
    assert!(text.contains("b.rs:1 needs a.rs"), "{text}");

    // A facade mod.rs re-exporting its children needs none of them; a child naming
    // `super::Pear` needs the sibling that defines it, and that sibling needs nothing back.
    let (_, graph) = toy_crate(
        "facade",
        &[
            ("lib.rs", "mod fruit;\n"),
            (
                "fruit/mod.rs",
                "mod pear;\nmod tart;\npub use pear::Pear;\npub use tart::Tart;\n",
            ),
            ("fruit/pear.rs", "pub struct Pear;\n"),
            (
                "fruit/tart.rs",
                "use super::Pear;\npub struct Tart(Pear);\nconst S: &str = \"use super::tart;\";\n",
            ),
        ],
    );
    assert!(graph.circles().is_empty());
    let names: Vec<(String, String)> = graph
        .edges
        .keys()
        .map(|&(from, to)| {
            let name = |f: usize| {
                graph.files[f]
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
            };
            (name(from), name(to))
        })
        .collect();
    assert_eq!(names, [("tart.rs".to_string(), "pear.rs".to_string())]);

    // The same facade with the parent using its child's item and the child the parent's own
    // item is a circle again.
    let (_, graph) = toy_crate(
        "parent",
        &[
            ("lib.rs", "mod fruit;\n"),
            (
                "fruit/mod.rs",
                "mod pear;\npub const SEEDS: u32 = 5;\npub fn pick() -> pear::Pear { pear::Pear }\n",
            ),
            (
                "fruit/pear.rs",
                "pub struct Pear;\nfn count() -> u32 { super::SEEDS }\n",
            ),
        ],
    );
    assert_eq!(graph.circles().len(), 1);
}
