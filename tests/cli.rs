//! The command line's own conveniences: `--version`, `scenes --show`, shell completions and the
//! manual pages, run as a user runs them.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

fn crusher(args: &[&str]) -> std::process::Output {
    let output = common::crusher_command().args(args).output().unwrap();
    assert!(
        output.status.success(),
        "crusher {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

#[test]
fn version_names_the_crate_and_the_vulkan_loader() {
    let stdout = String::from_utf8(crusher(&["--version"]).stdout).unwrap();
    let mut lines = stdout.lines();
    let first = lines.next().unwrap();
    assert!(
        first.starts_with(&format!("crusher {}", env!("CARGO_PKG_VERSION"))),
        "{stdout}"
    );
    let loader = lines.next().unwrap();
    assert!(loader.starts_with("Vulkan loader"), "{stdout}");
    if common::gpu().is_some() {
        assert!(loader.starts_with("Vulkan loader 1."), "{stdout}");
    }
}

#[test]
fn scenes_show_prints_each_builtin_scene_as_a_file_that_plays() {
    let dir = common::temp_dir("cli", "show");
    for (name, _, text) in crusher::scene::BUILTIN {
        let shown = String::from_utf8(crusher(&["scenes", "--show", name]).stdout).unwrap();
        assert_eq!(shown, text, "{name}");
        // Saved as a file, it is a scene (models and paths it names are built-ins).
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, &shown).unwrap();
        crusher::scene::Scene::load(path.to_str().unwrap()).unwrap();
    }
}

#[test]
fn completions_and_manual_pages_cover_every_command() {
    let commands = [
        "render",
        "deform",
        "analyze",
        "animate",
        "compare",
        "profile",
        "view",
        "generate",
        "scenes",
        "completions",
        "man",
    ];
    for shell in ["bash", "zsh", "fish"] {
        let script = String::from_utf8(crusher(&["completions", shell]).stdout).unwrap();
        for command in commands {
            assert!(script.contains(command), "{shell} completes no `{command}`");
        }
    }
    let page = String::from_utf8(crusher(&["man"]).stdout).unwrap();
    assert!(
        page.starts_with(".ie") && page.contains(".TH crusher 1"),
        "{page}"
    );
    let dir = common::temp_dir("cli", "man");
    crusher(&["man", "--out", dir.to_str().unwrap()]);
    for command in commands {
        let sub = std::fs::read_to_string(dir.join(format!("crusher-{command}.1"))).unwrap();
        assert!(sub.contains(&format!(".TH crusher-{command} 1")), "{sub}");
    }
    assert!(dir.join("crusher.1").is_file());
}

#[test]
fn long_commands_draw_no_progress_into_a_pipe() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("cli", "progress");
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let runs: [Vec<String>; 3] = [
        ["profile", "--scene", "lander", "--frames", "2", "--out"]
            .map(String::from)
            .into_iter()
            .chain([out("prof")])
            .collect(),
        [
            "render", "--scene", "lander", "--frame", "20", "--size", "64x48", "--out",
        ]
        .map(String::from)
        .into_iter()
        .chain([out("r.png")])
        .collect(),
        [
            "compare", "--scene", "lander", "--frames", "1..2", "--size", "64x48", "--out",
        ]
        .map(String::from)
        .into_iter()
        .chain([out("cmp")])
        .collect(),
    ];
    for args in runs {
        let output = crusher(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !stderr.contains('\r') && !stderr.contains('\u{1b}'),
            "crusher {args:?} drew progress into a pipe: {stderr:?}"
        );
    }
}

#[test]
fn a_model_sticking_out_of_a_preset_box_warns_and_fit_rotate_turns_it_in() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("cli", "fit");
    let cow = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/models/spot.obj");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "render", "--scene", "lander", "--model", cow, "--size", "64x48",
        ];
        args.extend_from_slice(extra);
        let out = dir.join("cow.png");
        args.extend(["--out", out.to_str().unwrap()]);
        let output = common::crusher_command().args(&args).output().unwrap();
        assert!(output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    // The cow's long axis across the lander lattice's short one: most of it is outside.
    let placed = run(&[]);
    assert!(
        placed.contains("lie outside lander's lattice box") && placed.contains("--fit rotate"),
        "{placed}"
    );
    let turned = run(&["--fit", "rotate"]);
    assert!(!turned.contains("warn:"), "{turned}");
}

#[test]
fn camera_fit_says_when_it_sees_a_flat_model_edge_on() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("cli", "edge-on");
    // A sheet in the xy plane: the demo's direction (along x) sees it edge-on.
    let sheet = dir.join("sheet.obj");
    std::fs::write(
        &sheet,
        "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let run = |camera: &str| {
        let output = common::crusher_command()
            .args(["render", "--model"])
            .arg(&sheet)
            .args(["--camera", camera, "--size", "64x48", "--out"])
            .arg(dir.join("x.png"))
            .output()
            .unwrap();
        assert!(output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    assert!(run("fit").contains("sees it edge-on"));
    assert!(!run("three-quarter").contains("warn:"));
}

#[test]
fn built_in_models_and_scenes_warn_about_nothing_their_user_cannot_fix() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("cli", "builtins");
    let out = dir.join("x.png");
    let mut runs: Vec<Vec<&str>> = crusher::assets::BUILTIN_MODELS
        .iter()
        .map(|m| vec!["render", "--model", m])
        .collect();
    runs.extend(
        crusher::scene::BUILTIN
            .iter()
            .map(|(name, _, _)| vec!["render", "--scene", name]),
    );
    for mut args in runs {
        args.extend(["--size", "64x48", "--out", out.to_str().unwrap()]);
        let stderr = String::from_utf8(crusher(&args).stderr).unwrap();
        assert!(!stderr.contains("warn:"), "crusher {args:?}: {stderr}");
    }
}
