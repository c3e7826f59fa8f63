//! Rendering on lavapipe (or any Vulkan device): golden images of the taxicab and the demo
//! car, validation cleanliness, determinism, and the CLI's error handling around rendering.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

use clap::Parser as _;
use crusher::cli::{Cli, Command, Session};

fn render_args(args: &[&str]) -> Command {
    let mut argv = vec!["crusher", "render"];
    argv.extend_from_slice(args);
    Cli::try_parse_from(argv).expect("valid arguments").command
}

fn temp_png(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crusher-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Renders through the CLI code path on `session` and reads the PNG back.
fn render_png(session: &Session, name: &str, args: &[&str]) -> image::RgbImage {
    let out = temp_png(&format!("{name}.png"));
    let mut all = args.to_vec();
    let out_str = out.to_str().unwrap().to_string();
    all.extend_from_slice(&["--out", &out_str]);
    crusher::cli::run_in(session, render_args(&all)).expect("render succeeds");
    image::open(&out).unwrap().into_rgb8()
}

#[test]
fn golden_taxi_and_lander_car_with_clean_validation() {
    let Some(ctx) = common::gpu() else { return };
    let car = common::test_model("lander-car.obj");
    {
        let session = Session::with_context(ctx.clone());
        let taxi = render_png(&session, "taxi", &["--size", "256x192"]);
        // Large flat bands: only silhouette and band-edge pixels move between Mesa versions.
        common::assert_golden("taxi-256x192", &taxi, common::Tolerance::new(24, 0.005));
        let car_image = render_png(
            &session,
            "car",
            &["--model", car.to_str().unwrap(), "--size", "256x192"],
        );
        // The open car drawn two-sided: its holes' edges count with the silhouette's.
        common::assert_golden(
            "lander-car-256x192",
            &car_image,
            common::Tolerance::new(24, 0.005),
        );
        let demo = render_png(
            &session,
            "car-demo",
            &[
                "--model",
                car.to_str().unwrap(),
                "--size",
                "256x192",
                "--camera",
                "demo",
            ],
        );
        // The car small and partly off the top edge: few pixels, so a tighter share.
        common::assert_golden(
            "lander-car-demo-camera-256x192",
            &demo,
            common::Tolerance::new(24, 0.003),
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn rendering_is_bit_identical_run_to_run() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let first = render_png(&session, "det-a", &["--size", "200x150"]);
        let second = render_png(&session, "det-b", &["--size", "200x150"]);
        assert!(first == second, "two renders of the same frame differ");
        // Something was drawn: the yellow body, black outlines and the background all appear.
        let has = |f: &dyn Fn(&image::Rgb<u8>) -> bool| first.pixels().any(f);
        assert!(
            has(&|p| p[0] > 200 && p[1] > 150 && p[2] < 60),
            "no yellow body"
        );
        assert!(has(&|p| p[0] < 20 && p[1] < 20 && p[2] < 20), "no outline");
    }
    common::finish_clean(ctx);
}

#[test]
fn outlines_and_shade_tables_change_the_image() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let plain = render_png(
            &session,
            "plain",
            &["--size", "160x120", "--outline-width", "0"],
        );
        let outlined = render_png(
            &session,
            "outlined",
            &["--size", "160x120", "--outline-width", "3"],
        );
        let flat = render_png(
            &session,
            "flat",
            &[
                "--size",
                "160x120",
                "--outline-width",
                "0",
                "--shade",
                "flat",
            ],
        );
        let shd = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/shade/flat.shd");
        let flat_file = render_png(
            &session,
            "flat-file",
            &[
                "--size",
                "160x120",
                "--outline-width",
                "0",
                "--shade",
                shd.to_str().unwrap(),
            ],
        );
        let dark = |img: &image::RgbImage| {
            img.pixels()
                .filter(|p| p[0] < 20 && p[1] < 20 && p[2] < 20)
                .count()
        };
        assert!(
            dark(&outlined) > dark(&plain) + 100,
            "outlines add dark pixels"
        );
        assert!(plain != flat, "the flat table removes the shade bands");
        assert!(
            flat == flat_file,
            "the built-in flat table equals assets/shade/flat.shd"
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn bad_render_input_is_a_clear_error() {
    // None of these need a device: they fail before one is opened.
    let session = Session::new(crusher::cli::GpuArgs {
        validate: true,
        device: None,
    });
    let cases: &[(&[&str], &str)] = &[
        (
            &["--model", "/nonexistent/car.obj", "--out", "x.png"],
            "/nonexistent/car.obj",
        ),
        (&["--out", "picture.jpg"], "must end in .png"),
        (
            &["--outline-width", "-1", "--out", "x.png"],
            "--outline-width",
        ),
        (&["--fov", "0", "--out", "x.png"], "--fov"),
        (&["--light", "0,0,0", "--out", "x.png"], "--light"),
    ];
    for (args, expected) in cases {
        let error = crusher::cli::run_in(&session, render_args(args))
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(expected),
            "{args:?}: `{error}` should mention `{expected}`"
        );
    }
    // A shade table is read as the command line is parsed: a bad one is an argument error.
    for (args, expected) in [
        (
            &["--shade", "nosuchtable", "--out", "x.png"][..],
            "unknown shade table",
        ),
        (
            &["--shade", "/nonexistent/x.shd", "--out", "x.png"],
            "/nonexistent/x.shd",
        ),
    ] {
        let mut argv = vec!["crusher", "render"];
        argv.extend_from_slice(args);
        let error = Cli::try_parse_from(argv).unwrap_err().to_string();
        assert!(
            error.contains(expected),
            "{args:?}: `{error}` should mention `{expected}`"
        );
    }
    for bad in [
        &["--size", "0x10", "--out", "x.png"][..],
        &["--size", "big", "--out", "x.png"],
    ] {
        let mut argv = vec!["crusher", "render"];
        argv.extend_from_slice(bad);
        assert!(
            Cli::try_parse_from(argv).is_err(),
            "{bad:?} must be rejected"
        );
    }
}

#[test]
fn absurd_sizes_are_refused_against_device_limits() {
    let Some(ctx) = common::gpu() else { return };
    {
        let session = Session::with_context(ctx.clone());
        let error = crusher::cli::run_in(
            &session,
            render_args(&[
                "--size",
                "100000x100000",
                "--out",
                temp_png("big.png").to_str().unwrap(),
            ]),
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("maxImageDimension2D"), "{error}");
        assert!(
            !temp_png("big.png").exists(),
            "no output for a refused render"
        );
    }
    common::finish_clean(ctx);
}

fn flat_roof() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/lattices/flat-roof.json")
}

#[test]
fn golden_flattened_roof_in_every_blend_mode() {
    let Some(ctx) = common::gpu() else { return };
    let car = common::test_model("lander-car.obj");
    {
        let session = Session::with_context(ctx.clone());
        let lattice = flat_roof();
        let mut images = Vec::new();
        for mode in [
            "top4",
            "top8",
            "top4-cont",
            "top8-cont",
            "full64",
            "exact",
            "cpu",
        ] {
            let image = render_png(
                &session,
                &format!("roof-{mode}"),
                &[
                    "--model",
                    car.to_str().unwrap(),
                    "--lattice",
                    lattice.to_str().unwrap(),
                    "--blend",
                    mode,
                    "--size",
                    "256x192",
                    // The demo's side view: from the default three-quarter view the lower
                    // body's flat side sits on a shade-band edge, where the f32 normals of
                    // exact and cpu pick different bands pixel by pixel.
                    "--camera",
                    "fit",
                ],
            );
            common::assert_golden(
                &format!("lander-car-flat-roof-{mode}-256x192"),
                &image,
                // The side view's band edges and, for pruned modes, the tears along the roof.
                common::Tolerance::new(24, 0.005),
            );
            images.push((mode, image));
        }
        // Full weights on the GPU and on the CPU draw the same car; pruning changes it.
        let find = |m: &str| &images.iter().find(|(n, _)| *n == m).unwrap().1;
        let differing = |a: &image::RgbImage, b: &image::RgbImage| {
            a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
        };
        assert!(
            differing(find("exact"), find("cpu")) < 60,
            "exact and cpu agree: {} pixels differ",
            differing(find("exact"), find("cpu"))
        );
        assert!(
            differing(find("top4"), find("exact")) > 100,
            "top4 differs from exact"
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn debug_views_render_cleanly() {
    let Some(ctx) = common::gpu() else { return };
    let car = common::test_model("lander-car.obj");
    {
        let session = Session::with_context(ctx.clone());
        let lattice = flat_roof();
        let base = [
            "--model",
            car.to_str().unwrap(),
            "--lattice",
            lattice.to_str().unwrap(),
            "--size",
            "200x150",
        ];
        fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
            let mut args = base.to_vec();
            args.extend_from_slice(extra);
            args
        }
        let toon = render_png(&session, "view-toon", &with(&base, &[]));
        let normals = render_png(
            &session,
            "view-normals",
            &with(
                &base,
                &[
                    "--view",
                    "normals",
                    "--blend",
                    "exact",
                    "--normals",
                    "jacobian",
                ],
            ),
        );
        let influence = render_png(
            &session,
            "view-influence",
            &with(&base, &["--view", "influence", "--cv", "21"]),
        );
        let lattice_view = render_png(
            &session,
            "view-lattice",
            &with(&base, &["--view", "lattice"]),
        );
        assert!(toon != normals && toon != influence && toon != lattice_view);
        let count = |img: &image::RgbImage, f: &dyn Fn(&image::Rgb<u8>) -> bool| {
            img.pixels().filter(|p| f(p)).count()
        };
        // The demo's magenta CVs and cyan grid lines appear over the car.
        assert!(
            count(&lattice_view, &|p| p[0] > 150 && p[1] < 60 && p[2] > 150) > 50,
            "magenta CV points"
        );
        assert!(
            count(&lattice_view, &|p| p[0] < 60 && p[1] > 150 && p[2] > 150) > 50,
            "cyan lattice lines"
        );
        // The heatmap spans blue to red; normal colours are not the toon palette.
        assert!(
            count(&influence, &|p| p[2] > 120 && p[0] < 80 && p[1] < 120) > 20,
            "cold vertices"
        );
        assert!(
            count(&normals, &|p| p[2] > 200 && p[0] > 90 && p[0] < 170) > 100,
            "normal colours"
        );
    }
    common::finish_clean(ctx);
}

#[test]
fn camera_and_style_options_take_effect_on_scenes_and_animated_models() {
    let Some(ctx) = common::gpu() else { return };
    let session = Session::with_context(ctx.clone());
    let figure = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/models/gltf/RiggedFigure.gltf"
    );
    // A scene, and an animated glTF model (which plays through its own scene).
    // Each with the sample count it does not have (lander draws with 1, as the demo did;
    // lavapipe offers 1 and 4).
    let subjects: [(&[&str], &str); 2] =
        [(&["--scene", "lander"], "4"), (&["--model", figure], "1")];
    let options: [&[&str]; 6] = [
        &["--background", "1,0,0"],
        &["--eye", "5,5,5"],
        &["--camera", "fit"],
        &["--light", "1,0,0"],
        &["--shade", "flat"],
        &["--outline-width", "6"],
    ];
    for (subject, samples) in subjects {
        let mut plain_args = subject.to_vec();
        plain_args.extend_from_slice(&["--size", "96x72"]);
        let plain = render_png(&session, "plain.png", &plain_args);
        for option in options.into_iter().chain([&["--samples", samples][..]]) {
            let mut args = plain_args.clone();
            args.extend_from_slice(option);
            let changed = render_png(&session, "changed.png", &args);
            assert!(
                changed != plain,
                "{subject:?} {option:?} changed nothing in the image"
            );
        }
    }
    drop(session);
    common::finish_clean(ctx);
}

/// Pixels inside a flat toon band (every pixel within 2 of it the same colour in the
/// single-sample image) whose colour differs in `multi`: multisampling must change only edges.
fn band_interior_differences(single: &image::RgbImage, multi: &image::RgbImage) -> usize {
    let (w, h) = single.dimensions();
    let mut differing = 0;
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let centre = single.get_pixel(x, y);
            let flat =
                (y - 2..=y + 2).all(|j| (x - 2..=x + 2).all(|i| single.get_pixel(i, j) == centre));
            let off = centre
                .0
                .iter()
                .zip(multi.get_pixel(x, y).0)
                .any(|(a, b)| a.abs_diff(b) > 8);
            if flat && off {
                differing += 1;
            }
        }
    }
    differing
}

#[test]
fn four_samples_change_only_band_edges_on_a_smooth_sphere() {
    let Some(ctx) = common::gpu() else { return };
    let session = Session::with_context(ctx.clone());
    let sphere = temp_png("sphere.obj");
    let argv = [
        "crusher",
        "generate",
        "--vertices",
        "20000",
        "--out",
        sphere.to_str().unwrap(),
    ];
    crusher::cli::run_in(&session, Cli::try_parse_from(argv).unwrap().command).unwrap();
    let render = |samples: &str| {
        let args = [
            "--model",
            sphere.to_str().unwrap(),
            "--size",
            "640x480",
            "--samples",
            samples,
        ];
        render_png(&session, &format!("sphere-{samples}"), &args)
    };
    let (single, multi) = (render("1"), render("4"));
    // An extrapolated shade coordinate below 0 was once taken for the debug views' "unshaded"
    // mark: light dashes along triangle edges inside the dark bands (about 230 pixels here).
    let differing = band_interior_differences(&single, &multi);
    assert!(differing == 0, "{differing} band-interior pixels differ");
    // And the 4-sample image as it is now, to the pixel: the dashes were 31 pixels of it.
    common::assert_golden(
        "sphere-4-samples-640x480",
        &multi,
        common::Tolerance::new(8, 0.00002),
    );
    drop(session);
    common::finish_clean(ctx);
}

/// A flat square sheet in the z = 0 plane, 2 units wide, split into an `n`×`n` grid of
/// quads (interior edges that must not be outlined), facing +z.
fn write_sheet(n: usize) -> PathBuf {
    let mut obj = String::from("# a flat open sheet\n");
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (
                -1.0 + 2.0 * i as f32 / n as f32,
                -1.0 + 2.0 * j as f32 / n as f32,
            );
            obj.push_str(&format!("v {x} {y} 0\nvn 0 0 1\n"));
        }
    }
    let at = |i: usize, j: usize| j * (n + 1) + i + 1;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            obj.push_str(&format!(
                "f {a}//{a} {b}//{b} {c}//{c}\nf {a}//{a} {c}//{c} {d}//{d}\n"
            ));
        }
    }
    let path = temp_png("sheet").with_extension("obj");
    std::fs::write(&path, obj).unwrap();
    path
}

#[test]
fn an_open_sheet_is_outlined_along_its_boundary_from_either_side_in_every_path() {
    let Some(ctx) = common::gpu() else { return };
    let sheet = write_sheet(4);
    let sheet = sheet.to_str().unwrap();
    let red = |p: &image::Rgb<u8>| p.0[0] > 200 && p.0[1] < 60 && p.0[2] < 60;
    let background = |p: &image::Rgb<u8>| p.0 == [0, 0, 255];
    {
        let session = Session::with_context(ctx.clone());
        for (eye, path) in [
            ("0,0,4", &["--blend", "top4"][..]),
            ("0,0,-4", &["--blend", "exact"]),
            ("0,0,4", &["--blend", "cpu"]),
            ("0,0,-4", &["--blend", "top4", "--prepass"]),
        ] {
            let mut args = vec![
                "--model",
                sheet,
                "--size",
                "200x200",
                "--samples",
                "1",
                "--eye",
                eye,
                "--target",
                "0,0,0",
                "--outline-color",
                "1,0,0",
                "--background",
                "0,0,1",
            ];
            args.extend_from_slice(path);
            let image = render_png(&session, "sheet", &args);
            // The sheet is the box of what is not background; its ring of outline lies on
            // the box's edge, 2 px wide (the default), and nowhere inside.
            let drawn: Vec<(u32, u32)> = image
                .enumerate_pixels()
                .filter(|(_, _, p)| !background(p))
                .map(|(x, y, _)| (x, y))
                .collect();
            let (x0, x1) = (
                drawn.iter().map(|p| p.0).min().unwrap(),
                drawn.iter().map(|p| p.0).max().unwrap(),
            );
            let (y0, y1) = (
                drawn.iter().map(|p| p.1).min().unwrap(),
                drawn.iter().map(|p| p.1).max().unwrap(),
            );
            let side = (x1 - x0).min(y1 - y0);
            assert!(
                side > 60,
                "{eye} {path:?}: the sheet fills the middle ({side} px)"
            );
            let from_edge = |x: u32, y: u32| (x - x0).min(x1 - x).min(y - y0).min(y1 - y);
            let outline: Vec<(u32, u32)> = image
                .enumerate_pixels()
                .filter(|(_, _, p)| red(p))
                .map(|(x, y, _)| (x, y))
                .collect();
            assert!(
                outline.len() as u32 > 4 * side,
                "{eye} {path:?}: {} outline pixels round a {side}-px sheet",
                outline.len()
            );
            let inside = outline
                .iter()
                .filter(|&&(x, y)| from_edge(x, y) > 3)
                .count();
            assert_eq!(inside, 0, "{eye} {path:?}: outline inside the flat sheet");
            // The ring is closed: every row and column through the sheet crosses it twice.
            let middle = (y0 + y1) / 2;
            let row_hits = (x0..=x1)
                .filter(|&x| red(image.get_pixel(x, middle)))
                .count();
            assert!(
                row_hits >= 2,
                "{eye} {path:?}: the middle row meets the outline {row_hits}×"
            );
        }
        let mut off = vec![
            "--model", sheet, "--size", "200x200", "--eye", "0,0,4", "--target", "0,0,0",
        ];
        off.extend_from_slice(&["--outline-color", "1,0,0", "--outline-width", "0"]);
        let image = render_png(&session, "sheet-no-outline", &off);
        assert_eq!(
            image.pixels().filter(|p| red(p)).count(),
            0,
            "outlines off draw none"
        );
    }
    common::finish_clean(ctx);
}
