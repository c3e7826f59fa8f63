//! Scenes of several objects (`[[object]]`): each object's GPU surface equals the CPU's in
//! every blend mode, two cars stacked come to rest one on the other with their surfaces
//! apart, runs are bit-identical whatever the thread count, a scene of one `[[object]]`
//! is the scene of its model, a meteor hits whichever object it falls on, and `profile
//! --objects` repeats a scene on a grid.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use crusher::ffd::{BlendMode, DeformSettings, NormalMode};
use crusher::player::{Instancing, Player, PlayerOverrides};
use crusher::scene::Scene;

/// Two taxis, the second dropped onto the first turned a quarter, and a lander car beside them.
const STACK: &str = r#"
name = "stack"
[lattice]
dims = [4, 4, 4]
padding = 0.03
[simulation]
integrator = "symplectic-euler"
springs = "full"
ks = 150.0
kd = 1.5
mass = 0.3
gravity = [0.0, -16.0, 0.0]
damping = 0.4
friction = "contact"
shape_matching = 8.0
max_step = 0.005
contact_points = 160
[world]
floor = -2.0
restitution = 0.1
friction = 0.6
object_restitution = 0.0
[[object]]
name = "bottom"
model = "builtin:taxi"
position = [0.0, 0.0, 0.0]
[[object]]
name = "top"
model = "builtin:taxi"
position = [0.3, 5.0, 0.2]
rotation = [0.0, 15.0, 0.0]
[[object]]
name = "beside"
model = "builtin:lander-car"
position = [12.0, 0.0, 0.0]
scale = 0.8
[camera]
eye = [20.0, 10.0, 20.0]
target = [0.0, 0.0, 0.0]
[animation]
frames = 240
fps = 30.0
"#;

fn small() -> PlayerOverrides {
    PlayerOverrides {
        size: Some([64, 48]),
        ..PlayerOverrides::default()
    }
}

#[test]
fn every_object_drawn_on_the_gpu_equals_the_cpu_in_every_mode() {
    let Some(ctx) = common::gpu() else { return };
    for instancing in [Instancing::On, Instancing::Off] {
        let scene = Scene::from_text("stack.toml", None, STACK).unwrap();
        assert_eq!(scene.others.len(), 2);
        let diagonal = std::iter::once(scene.lattice.diagonal())
            .chain(scene.others.iter().map(|o| o.lattice.diagonal()))
            .fold(0.0, f64::max);
        let overrides = PlayerOverrides {
            instancing,
            ..small()
        };
        let mut player = Player::new(&ctx, scene, overrides).unwrap();
        // Instanced, the two taxis are one mesh and the car a mesh of its own: two draws a
        // pass, and one per object while one object's colours differ (a heatmap of its CV).
        let (meshes, heatmap_draws) = match instancing {
            Instancing::Off => (3, 3),
            _ => (2, 3),
        };
        assert_eq!(player.mesh_count(), meshes, "{instancing:?}");
        let draws = |player: &mut Player| {
            let output = player.render(crusher::render::Readback::Skip).unwrap();
            output.timings.deform_draws
        };
        assert_eq!(draws(&mut player), meshes as u32);
        let style = player.style;
        player.show_influence(Some(70)).unwrap();
        assert_eq!(draws(&mut player), heatmap_draws);
        player.set_colors(None).unwrap();
        player.style = style;
        assert_eq!(draws(&mut player), meshes as u32);
        let rest: Vec<_> = std::iter::once(player.scene.mesh.surface())
            .chain(player.scene.others.iter().map(|o| o.mesh.surface()))
            .flatten()
            .collect();
        player.advance(25).unwrap();
        for (blend, full_path) in common::blend_paths() {
            let normals = common::normal_modes(blend);
            for normals in normals {
                for prepass in [false, true] {
                    if prepass && blend.deforms_on_host() {
                        continue;
                    }
                    let (settings, context) =
                        common::blend_case(blend, full_path, normals, prepass);
                    common::assert_gpu_equals_cpu(
                        &mut player,
                        settings,
                        &rest,
                        diagonal,
                        1e-3,
                        &context,
                    );
                }
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn render_draws_the_same_frame_instanced_or_a_mesh_per_object() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("objects", "render-instancing");
    let scene = dir.join("stack.toml");
    std::fs::write(&scene, STACK).unwrap();
    let render = |instancing: &str| {
        let out = dir.join(format!("{instancing}.png"));
        let output = common::crusher_command()
            .args(["-v", "render", "--scene"])
            .arg(&scene)
            .args(["--frame", "25", "--size", "96x72", "--instancing"])
            .arg(instancing)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        common::assert_clean_run(&output);
        let log = String::from_utf8_lossy(&output.stderr).into_owned();
        (image::open(&out).unwrap().to_rgba8(), log)
    };
    let ((on, on_log), (off, off_log)) = (render("on"), render("off"));
    assert!(
        on_log.contains("3 objects drawn as 2 deformable meshes"),
        "{on_log}"
    );
    assert!(
        off_log.contains("3 objects drawn as 3 deformable meshes"),
        "{off_log}"
    );
    // The instances place their rest surface on the GPU (f32) where a mesh of its own was
    // placed on the CPU: edge pixels may differ, nothing more.
    let differing = on
        .pixels()
        .zip(off.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 8))
        .count();
    assert!(
        differing * 200 < (96 * 72) as usize,
        "{differing} of {} pixels differ",
        96 * 72
    );
}

#[test]
fn a_taxi_dropped_on_a_taxi_comes_to_rest_on_it_with_their_surfaces_apart() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::from_text("stack.toml", None, STACK).unwrap();
        let mut player = Player::new(&ctx, scene, small()).unwrap();
        let positions = |p: &Player| -> Vec<glam::DVec3> {
            p.world()
                .unwrap()
                .bodies
                .iter()
                .flat_map(|b| b.positions().to_vec())
                .collect()
        };
        let mut before = Vec::new();
        let mut fastest = 0.0f64;
        for frame in 0..240 {
            player.advance(frame).unwrap();
            let now = positions(&player);
            if frame > 210 {
                let moved = now.iter().zip(&before).map(|(a, b)| a.distance(*b));
                fastest = fastest.max(moved.fold(0.0, f64::max) * 30.0);
            }
            before = now;
        }
        // Settled: over the last second no CV moves a tenth of a unit per second (the taxis
        // are 9 units long; a CV's velocity just after a contact is not motion, so this is
        // measured from positions).
        assert!(fastest < 0.1, "the CVs still move at {fastest} units/s");
        let world = player.world().unwrap();
        let lowest = |i: usize| {
            world.bodies[i]
                .positions()
                .iter()
                .map(|p| p.y)
                .fold(f64::INFINITY, f64::min)
        };
        // The top taxi lies on the bottom one, not beside it on the floor.
        assert!(lowest(1) > lowest(0) + 2.0, "{} {}", lowest(1), lowest(0));
        // Apart: fewer than 1% of either taxi's vertices are inside the other's surface.
        let figures = player.interpenetration().unwrap();
        for figure in &figures {
            assert!(
                figure.share() < 0.01,
                "{}: {} of {} vertices inside another object",
                figure.name,
                figure.inside,
                figure.vertices
            );
        }
        assert_eq!(figures.len(), 3);
    }
    common::finish_clean(ctx);
}

/// Two taxis far apart; with `meteor`, a rock dropped onto the second one's roof.
fn two_taxis(meteor: bool) -> String {
    let mut text = STACK
        .replace(
            "position = [0.3, 5.0, 0.2]\nrotation = [0.0, 15.0, 0.0]",
            "position = [14.0, 0.0, 0.0]",
        )
        .replace("model = \"builtin:lander-car\"", "model = \"builtin:taxi\"")
        .replace(
            "position = [12.0, 0.0, 0.0]\nscale = 0.8",
            "position = [-14.0, 0.0, 0.0]",
        );
    // Mesh points that meet the rock (it would fall between the CVs).
    text = text.replace("max_step = 0.005\n", "max_step = 0.005\nproxies = 400\n");
    if meteor {
        text.push_str(
            "[[event]]\nkind = \"meteor\"\ntime = 0.2\nposition = [14.0, 9.0, 0.0]\nvelocity = [0.0, -6.0, 0.0]\nradius = 1.2\n",
        );
    }
    text
}

#[test]
fn a_meteor_dents_the_object_it_falls_on_and_no_other() {
    let Some(ctx) = common::gpu() else { return };
    {
        let play = |meteor: bool| {
            let scene = Scene::from_text("pelted.toml", None, &two_taxis(meteor)).unwrap();
            let mut player = Player::new(&ctx, scene, small()).unwrap();
            let mut lowest_meteor = f64::INFINITY;
            for frame in 0..45 {
                player.advance(frame).unwrap();
                let world = player.world().unwrap();
                if meteor {
                    // One set of meteors: every object's copy is the same after each step.
                    let first = world.bodies[0].meteors();
                    assert!(
                        world.bodies.iter().all(|b| b.meteors() == first),
                        "frame {frame}"
                    );
                    if first[0].active {
                        lowest_meteor = lowest_meteor.min(first[0].position.y);
                    }
                }
            }
            let world = player.world().unwrap();
            let cvs: Vec<Vec<glam::DVec3>> = world
                .bodies
                .iter()
                .map(|b| b.positions().to_vec())
                .collect();
            (cvs, lowest_meteor)
        };
        let (calm, _) = play(false);
        let (pelted, lowest_meteor) = play(true);
        // The taxi at x = 14 is hit; the others never meet the rock and step exactly as before.
        let moved = |i: usize| {
            calm[i]
                .iter()
                .zip(&pelted[i])
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f64::max)
        };
        assert_eq!(
            moved(0),
            0.0,
            "the first taxi felt a meteor that fell elsewhere"
        );
        assert_eq!(
            moved(2),
            0.0,
            "the third taxi felt a meteor that fell elsewhere"
        );
        assert!(moved(1) > 0.05, "the hit taxi moved only {}", moved(1));
        // The rock drawn (the first object's copy) stopped on the hit taxi's roof: it never
        // fell to the floor it would reach if only the first taxi's contacts moved it.
        let roof = calm[1]
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            lowest_meteor > roof - 1.5,
            "the meteor fell to {lowest_meteor}, through a roof at {roof}"
        );
    }
    common::finish_clean(ctx);
}

/// Every file an `animate` of the junkyard writes, with `RAYON_NUM_THREADS` set to `threads`.
fn junkyard_files(threads: &str) -> Vec<(String, Vec<u8>)> {
    let out = common::temp_dir("objects", &format!("junkyard-{threads}"));
    let output = common::crusher_command()
        .env("RAYON_NUM_THREADS", threads)
        .args([
            "animate", "--scene", "junkyard", "--frames", "45", "--size", "80x60",
        ])
        .args(["--dump-lattice", "--no-gif", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| {
            let path = e.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn the_junkyard_is_bit_identical_whatever_the_thread_count() {
    if common::gpu().is_none() {
        return;
    }
    let one = junkyard_files("1");
    // 45 frames, and a lattice per object per frame.
    assert_eq!(one.len(), 45 * 13);
    assert!(
        one.iter()
            .any(|(name, _)| name == "lattice_0044_car-6.json")
    );
    assert!(one == junkyard_files("2"), "1 and 2 threads differ");
}

#[test]
fn a_scene_of_one_object_is_the_scene_of_its_model() {
    if common::gpu().is_none() {
        return;
    }
    let text = crusher::scene::builtin_text("taxi-anvil").unwrap();
    let dir = common::temp_dir("objects", "one-object");
    let as_object = text.replace(
        "model = \"builtin:taxi\"",
        "[[object]]\nmodel = \"builtin:taxi\"",
    );
    assert_ne!(text, as_object);
    std::fs::write(dir.join("one.toml"), as_object).unwrap();
    let render = |scene: &str, out: &str| {
        let output = common::crusher_command()
            .args([
                "render", "--scene", scene, "--frame", "50", "--size", "96x72", "--out",
            ])
            .arg(dir.join(out))
            .output()
            .unwrap();
        common::assert_clean_run(&output);
        std::fs::read(dir.join(out)).unwrap()
    };
    let one = dir.join("one.toml");
    assert!(render("taxi-anvil", "model.png") == render(one.to_str().unwrap(), "object.png"));
}

#[test]
fn deform_of_a_scene_frame_writes_every_object_where_the_player_has_it() {
    let Some(ctx) = common::gpu() else { return };
    let dir = common::temp_dir("objects", "deform-scene");
    let deform = |out: &str, extra: &[&str]| {
        let output = common::crusher_command()
            .args(["deform", "--scene", "junkyard", "--frame", "60", "--out"])
            .arg(dir.join(out))
            .args(extra)
            .output()
            .unwrap();
        common::assert_clean_run(&output);
    };
    deform("pile.obj", &[]);
    deform("pile.glb", &[]);
    deform("pile-top4.gltf", &["--backend", "gpu", "--blend", "top4"]);
    {
        let scene = Scene::load("junkyard").unwrap();
        let mut player = Player::new(
            &ctx,
            scene,
            PlayerOverrides {
                keep_vertex_order: true,
                ..small()
            },
        )
        .unwrap();
        player.advance(60).unwrap();
        let expected = player
            .cpu_surface(&DeformSettings {
                blend: BlendMode::Exact,
                normals: NormalMode::Rest,
                ..DeformSettings::default()
            })
            .unwrap();
        let text = std::fs::read_to_string(dir.join("pile.obj")).unwrap();
        let groups: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("o ")).collect();
        let names: Vec<&str> = player
            .split_by_object(&expected)
            .unwrap()
            .into_iter()
            .map(|(name, _, _)| name)
            .collect();
        assert_eq!(groups, names);
        let positions: Vec<[f32; 3]> = text
            .lines()
            .filter_map(|l| l.strip_prefix("v "))
            .map(|l| {
                let v: Vec<f32> = l.split(' ').map(|x| x.parse().unwrap()).collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        assert_eq!(positions.len(), expected.len());
        for (written, drawn) in positions.iter().zip(&expected) {
            assert_eq!(*written, drawn.position);
        }
        assert!(dir.join("pile.mtl").is_file());
        // Both glTF files hold a node per object, and read back as the same triangles.
        let obj = crusher::assets::load_model(&dir.join("pile.obj")).unwrap();
        for file in ["pile.glb", "pile-top4.gltf"] {
            let gltf = crusher::assets::load_model(&dir.join(file)).unwrap();
            assert_eq!(
                gltf.mesh.triangle_count(),
                obj.mesh.triangle_count(),
                "{file}"
            );
        }
    }
    common::finish_clean(ctx);
    // An animation of the junkyard exported: a node per object, and every file valid.
    let export = dir.join("junkyard.glb");
    let output = common::crusher_command()
        .args([
            "animate", "--scene", "junkyard", "--frames", "3", "--size", "64x48",
        ])
        .args(["--no-gif", "--out"])
        .arg(dir.join("frames"))
        .arg("--export")
        .arg(&export)
        .output()
        .unwrap();
    common::assert_clean_run(&output);
    let validator = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/gltf-validator");
    if !validator.join("node_modules/gltf-validator").is_dir() {
        assert!(
            !common::in_ci(),
            "CI must install tools/gltf-validator (npm ci)"
        );
        return;
    }
    let report = std::process::Command::new("node")
        .arg(validator.join("validate.js"))
        .args([dir.join("pile.glb"), dir.join("pile-top4.gltf"), export])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(report.status.success(), "validator: {text}");
    assert_eq!(text.matches("\"errors\":0").count(), 3, "{text}");
}

#[test]
fn profile_objects_repeats_the_scene_on_a_grid_and_times_its_contacts_apart() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("objects", "profile-objects");
    let profile = |count: &str| {
        let out = dir.join(count);
        let output = common::crusher_command()
            .args(["profile", "--scene", "taxi-anvil", "--objects", count])
            .args(["--instancing", "on"])
            .args(["--modes", "rest,top4", "--frames", "3", "--warmup", "1"])
            .args(["--size", "96x72", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        common::assert_clean_run(&output);
        common::json(&out.join("profile.json"))
    };
    let median = |p: &serde_json::Value, phase: &str| {
        let phases = p["modes"][1]["phases"].as_array().unwrap();
        let entry = phases.iter().find(|e| e[0] == phase).unwrap();
        entry[1]["median"].as_f64().unwrap()
    };
    let one = profile("1");
    let five = profile("5");
    assert_eq!(
        (one["objects"].as_u64(), five["objects"].as_u64()),
        (Some(1), Some(5))
    );
    // The five copies of the taxi are instances of one mesh.
    assert_eq!(five["meshes"].as_u64(), Some(1));
    let taxi = Scene::load("taxi-anvil").unwrap().mesh.vertex_count() as u64;
    assert_eq!(one["vertices"].as_u64(), Some(taxi));
    assert_eq!(five["vertices"].as_u64(), Some(5 * taxi));
    // One object has no contacts to look for; five look for them every sub-step.
    assert_eq!(median(&one, "contacts"), 0.0);
    assert!(median(&five, "contacts") > 0.0);
    // The copies stand apart: none is inside another.
    let scene = Scene::load_replicated("taxi-anvil", None, Default::default(), 5).unwrap();
    let boxes = scene.object_boxes();
    for (i, a) in boxes.iter().enumerate() {
        for b in &boxes[i + 1..] {
            assert!(
                a.max.x < b.min.x || b.max.x < a.min.x || a.max.z < b.min.z || b.max.z < a.min.z
            );
        }
    }
}

#[test]
fn compare_reports_every_object_against_its_own_lattice_and_overall() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::temp_dir("objects", "compare");
    std::fs::write(dir.join("stack.toml"), STACK).unwrap();
    let compare = |scene: &str, out: &str| {
        let output = common::crusher_command()
            .args(["compare", "--scene", scene, "--frame", "40"])
            .args(["--modes", "top4,full64", "--size", "96x72", "--out"])
            .arg(dir.join(out))
            .output()
            .unwrap();
        common::assert_clean_run(&output);
        (
            String::from_utf8_lossy(&output.stdout).into_owned(),
            common::json(&dir.join(out).join("metrics.json")),
        )
    };
    let (table, report) = compare(dir.join("stack.toml").to_str().unwrap(), "stack");
    for mode in report["modes"].as_array().unwrap() {
        let objects = mode["objects"].as_array().unwrap();
        let names: Vec<&str> = objects
            .iter()
            .map(|o| o["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["bottom", "top", "beside"]);
        let largest = objects
            .iter()
            .map(|o| o["vertex"]["max"].as_f64().unwrap())
            .fold(0.0, f64::max);
        assert_eq!(mode["vertex"]["max"].as_f64().unwrap(), largest);
    }
    assert!(table.contains("  beside "), "{table}");
    // A scene of one object reports no per-object rows.
    let (_, single) = compare("taxi-anvil", "single");
    assert!(single["modes"][0].get("objects").is_none());
}

#[test]
fn the_influence_view_shows_a_cv_of_any_object() {
    let Some(ctx) = common::gpu() else { return };
    {
        let scene = Scene::from_text("stack.toml", None, STACK).unwrap();
        let first = scene.lattice.cv_count();
        let total = first
            + scene
                .others
                .iter()
                .map(|o| o.lattice.cv_count())
                .sum::<usize>();
        let mut player = Player::new(&ctx, scene, small()).unwrap();
        player.advance(0).unwrap();
        let shown = player.show_influence(Some(first + 5)).unwrap();
        assert_eq!((shown.object, shown.cv), (1, 5));
        assert!(player.describe_cv(shown).starts_with("top CV 5 "));
        let plain = player
            .render(crusher::render::Readback::Image)
            .unwrap()
            .image;
        let other = player.show_influence(Some(5)).unwrap();
        assert_eq!((other.object, other.cv), (0, 5));
        let first_cv = player
            .render(crusher::render::Readback::Image)
            .unwrap()
            .image;
        assert!(
            plain != first_cv,
            "the heatmap did not move to the other object"
        );
        let error = player.show_influence(Some(total)).unwrap_err().to_string();
        assert!(
            error.contains(&format!("CVs 0 to {}", total - 1)),
            "{error}"
        );
    }
    common::finish_clean(ctx);
}
