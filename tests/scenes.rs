//! Scenes end to end: the built-in scenes resolve, simulate and render deterministically
//! (bit-identical frames and lattice dumps, whatever the thread counts), `animate` writes what
//! it promises, the lander drop behaves like the original, and small goldens pin selected frames.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use clap::Parser as _;
use crusher::cli::{Cli, Session};
use crusher::player::{Player, PlayerOverrides};
use crusher::render::Readback;
use crusher::scene::Scene;

fn small() -> PlayerOverrides {
    PlayerOverrides {
        size: Some([160, 120]),
        ..PlayerOverrides::default()
    }
}

/// How far a small scene frame may drift across Mesa versions, and why.
fn scene_tolerance(name: &str) -> common::Tolerance {
    match name {
        // No outlines, a black background: only the car's edges and the thin lattice lines,
        // whose rasterisation is exact; a tighter share.
        "lander" => common::Tolerance::new(24, 0.003),
        // Meteors and the anvil add silhouettes, and 2 px outlines are a large share of 160x120.
        "meteor-storm" | "taxi-anvil" => common::Tolerance::new(24, 0.005),
        // One smooth body: its outline and the biceps' band edge.
        _ => common::Tolerance::new(24, 0.005),
    }
}

#[test]
fn golden_frames_of_every_builtin_scene() {
    let Some(ctx) = common::gpu() else { return };
    {
        let frames: &[(&str, &[usize])] = &[
            ("lander", &[30, 239]),
            ("taxi-anvil", &[50, 119]),
            ("meteor-storm", &[45, 149]),
            ("arm", &[0, 55, 130]),
            // The glTF walk: textured, skinned, the head lattice squashing.
            ("cesium-walk", &[0, 14, 40]),
        ];
        for (name, picks) in frames {
            let scene = Scene::load(name).unwrap();
            let mut player = Player::new(&ctx, scene, small()).unwrap();
            for &k in *picks {
                player.advance(k).unwrap();
                let image = player.render(Readback::Image).unwrap().image;
                let rgb = image::DynamicImage::ImageRgba8(image).into_rgb8();
                common::assert_golden(
                    &format!("scene-{name}-{k:04}-160x120"),
                    &rgb,
                    scene_tolerance(name),
                );
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn frames_and_lattice_dumps_are_bit_identical_across_runs() {
    let Some(ctx) = common::gpu() else { return };
    {
        let run = || {
            let scene = Scene::load("meteor-storm").unwrap();
            let mut player = Player::new(&ctx, scene, small()).unwrap();
            let mut out = Vec::new();
            for k in [10, 40, 41] {
                player.advance(k).unwrap();
                out.push((
                    player.render(Readback::Image).unwrap().image,
                    player.lattice_json(),
                ));
            }
            out
        };
        let (a, b) = (run(), run());
        for ((image_a, json_a), (image_b, json_b)) in a.iter().zip(&b) {
            assert!(image_a == image_b, "frames differ between runs");
            assert_eq!(json_a, json_b, "lattice dumps differ between runs");
        }
        // Rendering one frame alone gives the same picture as reaching it frame by frame.
        let scene = Scene::load("meteor-storm").unwrap();
        let mut alone = Player::new(&ctx, scene, small()).unwrap();
        alone.advance(41).unwrap();
        assert!(
            alone.render(Readback::Image).unwrap().image == a[2].0,
            "a frame rendered alone differs"
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn output_does_not_depend_on_thread_counts() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("scenes", "threads");
    let run = |threads: Option<&str>, name: &str| {
        let out = dir.join(name);
        let mut command = common::crusher_command();
        command.args([
            "-q",
            "animate",
            "--scene",
            "taxi-anvil",
            "--frames",
            "50",
            "--size",
            "120x90",
            "--no-gif",
            "--dump-lattice",
            "--out",
        ]);
        command.arg(&out);
        if let Some(threads) = threads {
            command
                .env("LP_NUM_THREADS", threads)
                .env("RAYON_NUM_THREADS", threads);
        }
        common::assert_clean_run(&command.output().unwrap());
        out
    };
    let a = run(Some("1"), "one");
    let b = run(None, "default");
    for file in ["frame_0049.png", "lattice_0049.json", "frame_0030.png"] {
        assert_eq!(
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
            "{file} depends on threads"
        );
    }
}

#[test]
fn animate_writes_frames_gif_and_lattices_that_deform_reads() {
    let Some(ctx) = common::gpu() else { return };
    {
        let dir = common::temp_dir("scenes", "animate");
        let argv = [
            "crusher",
            "animate",
            "--scene",
            "taxi-anvil",
            "--frames",
            "6",
            "--fps",
            "10",
            "--size",
            "96x72",
            "--dump-lattice",
            "--out",
            dir.to_str().unwrap(),
        ];
        let cli = Cli::try_parse_from(argv).unwrap();
        crusher::cli::run_in(&Session::with_context(ctx.clone()), cli.command).unwrap();
        for k in 0..6 {
            let frame = image::open(dir.join(format!("frame_{k:04}.png"))).unwrap();
            assert_eq!((frame.width(), frame.height()), (96, 72));
            let text = std::fs::read_to_string(dir.join(format!("lattice_{k:04}.json"))).unwrap();
            crusher::ffd::file::LatticeFile::parse("dump", &text)
                .unwrap()
                .resolve("dump", &[])
                .unwrap();
        }
        let gif = std::fs::File::open(dir.join("animation.gif")).unwrap();
        let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(gif)).unwrap();
        let frames = image::AnimationDecoder::into_frames(decoder)
            .collect_frames()
            .unwrap();
        assert_eq!(frames.len(), 6);
        // The GIF's frames are the PNG frames in order (frames are written while the next
        // renders): each GIF frame is nearest its own PNG frame.
        let pngs: Vec<image::RgbaImage> = (0..6)
            .map(|k| {
                image::open(dir.join(format!("frame_{k:04}.png")))
                    .unwrap()
                    .into_rgba8()
            })
            .collect();
        let distance = |a: &image::RgbaImage, b: &image::RgbaImage| -> u64 {
            a.as_raw()
                .iter()
                .zip(b.as_raw())
                .map(|(x, y)| u64::from(x.abs_diff(*y)))
                .sum()
        };
        for (k, frame) in frames.iter().enumerate() {
            let nearest = (0..6)
                .min_by_key(|&j| distance(frame.buffer(), &pngs[j]))
                .unwrap();
            assert_eq!(nearest, k, "GIF frame {k} looks like PNG frame {nearest}");
        }
        // A dumped lattice deforms the taxi through `deform` without complaint.
        let out = dir.join("taxi.obj");
        let lattice = dir.join("lattice_0005.json");
        let taxi = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/taxi/taxi.obj");
        let argv = [
            "crusher",
            "deform",
            "--model",
            taxi.to_str().unwrap(),
            "--lattice",
            lattice.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        let cli = Cli::try_parse_from(argv).unwrap();
        crusher::cli::run_in(&Session::with_context(ctx.clone()), cli.command).unwrap();
        assert!(out.exists());
        // With the MTL it refers to, so it renders in the taxi's colours.
        assert_eq!(
            std::fs::read(dir.join("taxi.mtl")).unwrap(),
            std::fs::read(taxi.with_extension("mtl")).unwrap()
        );
        // A shorter run into the same folder leaves no frame, lattice or GIF of the first:
        // `frame_%04d.png` is one run's sequence. Files of other names stay.
        let argv = [
            "crusher",
            "animate",
            "--scene",
            "taxi-anvil",
            "--frames",
            "3",
            "--fps",
            "10",
            "--size",
            "96x72",
            "--no-gif",
            "--out",
            dir.to_str().unwrap(),
        ];
        let cli = Cli::try_parse_from(argv).unwrap();
        crusher::cli::run_in(&Session::with_context(ctx.clone()), cli.command).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                "frame_0000.png",
                "frame_0001.png",
                "frame_0002.png",
                "taxi.mtl",
                "taxi.obj"
            ]
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn lander_drops_bounces_and_settles_like_the_original() {
    let scene = Scene::load("lander").unwrap();
    let mut sim = scene.new_simulation().unwrap().unwrap();
    let bottom = |sim: &crusher::sim::Simulation| {
        sim.positions()
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min)
    };
    let height = |sim: &crusher::sim::Simulation| {
        let ys: Vec<f64> = sim.positions().iter().map(|p| p.y).collect();
        ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - ys.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let mut first_contact = None;
    let mut rose_after_contact = false;
    let mut previous_centre = f64::INFINITY;
    for frame in 1..=240 {
        sim.advance_to(frame as f64 / 30.0).unwrap();
        let centre = sim.positions().iter().map(|p| p.y).sum::<f64>() / 64.0;
        if first_contact.is_none() && bottom(&sim) < -7.45 {
            first_contact = Some(frame as f64 / 30.0);
        }
        if first_contact.is_some() && centre > previous_centre + 1e-3 {
            rose_after_contact = true;
        }
        previous_centre = centre;
        assert!(
            bottom(&sim) > -7.5 - 1e-6,
            "a CV went through the floor at frame {frame}"
        );
    }
    // The lattice bottom starts 7.5 above the floor: under gravity 16 it lands near 1 s
    // (the original's montage shows the drop and first bounce between 0.8 and 2 s).
    let landed = first_contact.expect("the lattice reached the floor");
    assert!((0.9..1.3).contains(&landed), "landed at {landed} s");
    assert!(rose_after_contact, "the lattice bounced");
    // Settled at 8 s: at rest on the floor, slightly squashed (the original's 8 s capture).
    let speed = sim.state.v.iter().map(|v| v.length()).sum::<f64>() / 64.0;
    assert!(speed < 0.25, "still moving at {speed} on average");
    assert!(bottom(&sim) < -7.45);
    let h = height(&sim);
    assert!(h < 4.2 && h > 2.5, "settled height {h} (rest 4.2)");
}

#[test]
fn the_commented_example_scene_loads_and_runs() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/example.toml");
    let scene = Scene::load(path.to_str().unwrap()).unwrap();
    let lattice = scene.lattice;
    let mut sim = scene.new_simulation().unwrap().unwrap();
    let path = path.to_path_buf();
    let cvs = |pick: &dyn Fn([usize; 3]) -> bool| -> Vec<usize> {
        (0..lattice.cv_count())
            .filter(|&c| pick(lattice.ijk(c)))
            .collect()
    };
    let pinned = cvs(&|[_, j, k]| j == 0 && k == 0);
    let dragged = cvs(&|[i, j, k]| (1..=2).contains(&i) && j == 3 && (1..=2).contains(&k));
    let mean_y = |sim: &crusher::sim::Simulation, set: &[usize]| {
        set.iter().map(|&c| sim.positions()[c].y).sum::<f64>() / set.len() as f64
    };
    // The pin holds the bottom back row still until 1.5 s (where the floor first put it: the
    // lattice's bottom starts below the floor, and contacts beat pins).
    sim.advance_to(0.1).unwrap();
    let held: Vec<glam::DVec3> = pinned.iter().map(|&c| sim.positions()[c]).collect();
    // The drag pulls the roof's middle down towards its target 1.8 below where it was
    // (0.8..1.2 s), against the stiff lattice: lower than in the same scene without the drag.
    sim.advance_to(1.2).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("ks = 30.0 "),
        "the example's drag stiffness moved"
    );
    let undragged =
        Scene::from_text("undragged", None, &text.replace("ks = 30.0 ", "ks = 1e-9 ")).unwrap();
    let mut free = undragged.new_simulation().unwrap().unwrap();
    free.advance_to(1.2).unwrap();
    let sag = mean_y(&sim, &dragged) - mean_y(&free, &dragged);
    // About 0.25 here: the lattice (ks 80 and shape matching) holds the roof up.
    assert!(sag < -0.15, "the drag moved the roof by {sag}");
    sim.advance_to(1.45).unwrap();
    for (&c, held) in pinned.iter().zip(&held) {
        assert!(
            (sim.positions()[c] - *held).length() < 1e-9,
            "CV {c} left its pin: at {} from {held}",
            sim.positions()[c]
        );
    }
    // The kick at 2 s adds 6 upwards to every CV.
    sim.advance_to(1.99).unwrap();
    let before = sim.state.v.iter().map(|v| v.y).sum::<f64>() / 64.0;
    sim.advance_to(2.01).unwrap();
    let after = sim.state.v.iter().map(|v| v.y).sum::<f64>() / 64.0;
    assert!(
        after - before > 4.0,
        "the impulse changed vy by {}",
        after - before
    );
    sim.advance_to(4.0).unwrap();
}

#[test]
fn scene_errors_name_the_field() {
    let dir = common::temp_dir("scenes", "errors");
    let bad = [
        (
            "model = \"builtin:taxi\"\n[simulation]\nmass = -1.0\n",
            "simulation.mass",
        ),
        (
            "model = \"builtin:taxi\"\n[render]\nblend = \"top5x\"\n",
            "render.blend",
        ),
        (
            "model = \"builtin:taxi\"\n[[event]]\nkind = \"pin\"\ncvs = [999]\n",
            "event[0].cvs",
        ),
        (
            "model = \"builtin:taxi\"\n[animation]\nframes = 0\n",
            "animation.frames",
        ),
        (
            "model = \"builtin:taxi\"\n[render]\nblend = \"top4\"\nnormals = \"jacobian\"\n",
            "jacobian",
        ),
        (
            "model = \"builtin:taxi\"\n[lattice]\ndims = [4, 4, 40]\n",
            "dims.z",
        ),
    ];
    for (i, (text, expected)) in bad.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let error = Scene::load(path.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            error.contains(expected) && error.contains(&format!("bad{i}.toml")),
            "{text:?}: {error}"
        );
    }
}
