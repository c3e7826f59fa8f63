//! glTF models: loading, skinning against an independent f64 reference, scenes, and bad files.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

use base64::Engine;
use crusher::render::Readback;
use glam::{DMat4, DQuat, DVec3};
use serde_json::Value;

/// A sample from `assets/models/gltf/`, or one of the test's own in `tests/data/gltf/`.
fn sample(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let own = root.join(format!("tests/data/gltf/{name}.gltf"));
    if own.is_file() {
        own
    } else {
        root.join(format!("assets/models/gltf/{name}.gltf"))
    }
}

/// A second, deliberately plain reading of a glTF file: serde_json and base64 only, floats
/// and u8/u16 components, straight from the accessors.
struct Reference {
    json: Value,
    buffers: Vec<Vec<u8>>,
}

impl Reference {
    fn read(path: &Path) -> Self {
        let json: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let buffers = json["buffers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| {
                let uri = b["uri"].as_str().unwrap();
                let data = uri.split_once(";base64,").unwrap().1;
                base64::engine::general_purpose::STANDARD
                    .decode(data)
                    .unwrap()
            })
            .collect();
        Self { json, buffers }
    }

    /// Accessor `index` as rows of f64 (normalised integers are not used by the samples).
    fn accessor(&self, index: usize) -> Vec<Vec<f64>> {
        let a = &self.json["accessors"][index];
        let view = &self.json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let buffer = &self.buffers[view["buffer"].as_u64().unwrap() as usize];
        let width = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            "MAT4" => 16,
            other => panic!("{other}"),
        };
        let size = match a["componentType"].as_u64().unwrap() {
            5121 => 1,
            5123 => 2,
            5125 | 5126 => 4,
            other => panic!("{other}"),
        };
        let stride = view["byteStride"]
            .as_u64()
            .map_or(width * size, |s| s as usize);
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        (0..a["count"].as_u64().unwrap() as usize)
            .map(|i| {
                (0..width)
                    .map(|c| {
                        let at = start + i * stride + c * size;
                        let b = &buffer[at..at + size];
                        match (a["componentType"].as_u64().unwrap(), size) {
                            (5126, _) => f64::from(f32::from_le_bytes(b.try_into().unwrap())),
                            (5125, _) => f64::from(u32::from_le_bytes(b.try_into().unwrap())),
                            (_, 2) => f64::from(u16::from_le_bytes(b.try_into().unwrap())),
                            _ => f64::from(b[0]),
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// Node `n`'s local matrix at time `t` with animation 0 applied (linear keys, slerp).
    fn local(&self, n: usize, t: f64) -> DMat4 {
        let node = &self.json["nodes"][n];
        if let Some(m) = node["matrix"].as_array() {
            let m: Vec<f64> = m.iter().map(|v| v.as_f64().unwrap()).collect();
            return DMat4::from_cols_slice(&m);
        }
        let get = |key: &str, default: Vec<f64>| {
            node[key]
                .as_array()
                .map_or(default, |a| a.iter().map(|v| v.as_f64().unwrap()).collect())
        };
        let mut translation = get("translation", vec![0.0; 3]);
        let mut rotation = get("rotation", vec![0.0, 0.0, 0.0, 1.0]);
        let mut scale = get("scale", vec![1.0; 3]);
        if let Some(animation) = self.json["animations"].get(0) {
            for channel in animation["channels"].as_array().unwrap() {
                if channel["target"]["node"].as_u64() != Some(n as u64) {
                    continue;
                }
                let sampler = &animation["samplers"][channel["sampler"].as_u64().unwrap() as usize];
                let times: Vec<f64> = self
                    .accessor(sampler["input"].as_u64().unwrap() as usize)
                    .into_iter()
                    .map(|r| r[0])
                    .collect();
                let values = self.accessor(sampler["output"].as_u64().unwrap() as usize);
                let k = times.iter().filter(|&&k| k <= t).count();
                let value = if k == 0 {
                    values[0].clone()
                } else if k == times.len() {
                    values[k - 1].clone()
                } else {
                    let s = (t - times[k - 1]) / (times[k] - times[k - 1]);
                    let (a, b) = (&values[k - 1], &values[k]);
                    if a.len() == 4 {
                        let qa = DQuat::from_xyzw(a[0], a[1], a[2], a[3]);
                        let qb = DQuat::from_xyzw(b[0], b[1], b[2], b[3]);
                        qa.slerp(qb, s).to_array().to_vec()
                    } else {
                        a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
                    }
                };
                match channel["target"]["path"].as_str().unwrap() {
                    "translation" => translation = value,
                    "rotation" => rotation = value,
                    "scale" => scale = value,
                    _ => {}
                }
            }
        }
        DMat4::from_scale_rotation_translation(
            DVec3::from_slice(&scale),
            DQuat::from_slice(&rotation).normalize(),
            DVec3::from_slice(&translation),
        )
    }

    /// Node `n`'s global matrix at `t`.
    fn global(&self, n: usize, t: f64) -> DMat4 {
        let parent = self.json["nodes"].as_array().unwrap().iter().position(|p| {
            p["children"]
                .as_array()
                .is_some_and(|c| c.iter().any(|c| c.as_u64() == Some(n as u64)))
        });
        let local = self.local(n, t);
        parent.map_or(local, |p| self.global(p, t) * local)
    }

    /// Each vertex's morph offset Σ wₖ·Δₖ of `primitive` (drawn by `node`) at `t`: the mesh's
    /// default weights, or animation 0's LINEAR `weights` channel on the node.
    fn morph_offsets(&self, node: usize, primitive: &Value, t: f64, count: usize) -> Vec<DVec3> {
        let mut out = vec![DVec3::ZERO; count];
        let Some(targets) = primitive["targets"].as_array() else {
            return out;
        };
        let mesh =
            &self.json["meshes"][self.json["nodes"][node]["mesh"].as_u64().unwrap() as usize];
        let n = targets.len();
        let mut weights: Vec<f64> = (0..n)
            .map(|k| mesh["weights"][k].as_f64().unwrap_or(0.0))
            .collect();
        if let Some(animation) = self.json["animations"].get(0) {
            for channel in animation["channels"].as_array().unwrap() {
                if channel["target"]["node"].as_u64() != Some(node as u64)
                    || channel["target"]["path"] != "weights"
                {
                    continue;
                }
                let sampler = &animation["samplers"][channel["sampler"].as_u64().unwrap() as usize];
                let times: Vec<f64> = self
                    .accessor(sampler["input"].as_u64().unwrap() as usize)
                    .into_iter()
                    .map(|r| r[0])
                    .collect();
                let values: Vec<f64> = self
                    .accessor(sampler["output"].as_u64().unwrap() as usize)
                    .into_iter()
                    .map(|r| r[0])
                    .collect();
                let k = times.iter().filter(|&&k| k <= t).count();
                for (j, w) in weights.iter_mut().enumerate() {
                    *w = if k == 0 {
                        values[j]
                    } else if k == times.len() {
                        values[(k - 1) * n + j]
                    } else {
                        let s = (t - times[k - 1]) / (times[k] - times[k - 1]);
                        values[(k - 1) * n + j] * (1.0 - s) + values[k * n + j] * s
                    };
                }
            }
        }
        for (k, target) in targets.iter().enumerate() {
            let deltas = self.accessor(target["POSITION"].as_u64().unwrap() as usize);
            for (o, d) in out.iter_mut().zip(&deltas) {
                *o += DVec3::from_slice(d) * weights[k];
            }
        }
        out
    }

    /// The skinned positions of the (one) skinned mesh at `t`, in scene space: Σ w·G_j·IBM_j·v
    /// with the weights divided by their sum.
    fn skinned(&self, t: f64) -> Vec<DVec3> {
        let nodes = self.json["nodes"].as_array().unwrap();
        let node = nodes.iter().position(|n| n.get("skin").is_some()).unwrap();
        let skin = &self.json["skins"][nodes[node]["skin"].as_u64().unwrap() as usize];
        let joints: Vec<usize> = skin["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j.as_u64().unwrap() as usize)
            .collect();
        let binds = self.accessor(skin["inverseBindMatrices"].as_u64().unwrap() as usize);
        let matrices: Vec<DMat4> = joints
            .iter()
            .zip(&binds)
            .map(|(&j, b)| self.global(j, t) * DMat4::from_cols_slice(b))
            .collect();
        let mesh = &self.json["meshes"][nodes[node]["mesh"].as_u64().unwrap() as usize];
        let mut out = Vec::new();
        for primitive in mesh["primitives"].as_array().unwrap() {
            let attr = &primitive["attributes"];
            let at = |k: &str| self.accessor(attr[k].as_u64().unwrap() as usize);
            let (positions, mut joint_rows, mut weight_rows) =
                (at("POSITION"), at("JOINTS_0"), at("WEIGHTS_0"));
            if attr.get("JOINTS_1").is_some() {
                for (row, more) in joint_rows.iter_mut().zip(at("JOINTS_1")) {
                    row.extend(more);
                }
                for (row, more) in weight_rows.iter_mut().zip(at("WEIGHTS_1")) {
                    row.extend(more);
                }
            }
            let offsets = self.morph_offsets(node, primitive, t, positions.len());
            for (((p, j), w), offset) in positions
                .iter()
                .zip(&joint_rows)
                .zip(&weight_rows)
                .zip(&offsets)
            {
                let v = DVec3::from_slice(p) + *offset;
                let total: f64 = w.iter().sum();
                let mut x = DVec3::ZERO;
                for (joint, weight) in j.iter().zip(w) {
                    x += matrices[*joint as usize].transform_point3(v) * (weight / total);
                }
                out.push(x);
            }
        }
        out
    }
}

/// Crusher's skinning of a loaded sample at `t`: Σ w·S_b·x over its own skin, after its
/// morph targets (animation 0's weights).
fn crusher_skinned(loaded: &crusher::assets::LoadedModel, t: f64) -> Vec<DVec3> {
    let model = loaded.gltf.as_ref().unwrap();
    let skeleton = model.skeleton_playing(None).unwrap().unwrap();
    let skinning = skeleton.skinning_matrices(t);
    let skin = model.skin.as_ref().unwrap();
    let points = match &model.morph {
        Some(morph) => {
            let weights = morph.weights(Some(0), skeleton.animation_time(t));
            morph.apply(&weights, &model.points, &model.points).0
        }
        None => model.points.clone(),
    };
    points
        .iter()
        .zip(&skin.vertices)
        .map(|(x, inf)| {
            inf.bones
                .iter()
                .zip(&inf.weights)
                .map(|(&b, &w)| skinning[b as usize].transform_point3(*x) * w)
                .sum()
        })
        .collect()
}

#[test]
fn skinning_matches_an_independent_reference_at_several_times() {
    for name in [
        "SimpleSkin",
        "RiggedSimple",
        "RiggedFigure",
        "CesiumMan",
        "morph-cylinder",
        "figure-6-influences",
    ] {
        let path = sample(name);
        let loaded = crusher::assets::load_model(&path).unwrap();
        let reference = Reference::read(&path);
        let diagonal = {
            let b = loaded.mesh.bounds();
            f64::from(b.diagonal())
        };
        let duration = loaded
            .gltf
            .as_ref()
            .unwrap()
            .skeleton_playing(None)
            .unwrap()
            .unwrap()
            .duration();
        let mut worst: f64 = 0.0;
        for step in 0..5 {
            // Inside the clip (the reference does not loop).
            let t = duration * f64::from(step) / 4.0 * 0.999;
            let expected = reference.skinned(t);
            let got = crusher_skinned(&loaded, t);
            assert_eq!(got.len(), expected.len(), "{name}");
            for (g, e) in got.iter().zip(&expected) {
                worst = worst.max((*g - *e).length() / diagonal);
            }
        }
        println!("{name}: worst skinning difference {worst:.2e} of the diagonal");
        assert!(worst <= 1e-5, "{name}: {worst:e}");
    }
}

#[test]
fn cesium_man_weights_are_normalised_with_one_warning() {
    let loaded = crusher::assets::load_model(&sample("CesiumMan")).unwrap();
    let warnings: Vec<&String> = loaded
        .warnings
        .iter()
        .filter(|w| w.contains("do not sum to 1"))
        .collect();
    assert_eq!(warnings.len(), 1, "{:?}", loaded.warnings);
    assert!(warnings[0].contains("210 vertices"), "{}", warnings[0]);
    let skin = loaded.gltf.as_ref().unwrap().skin.as_ref().unwrap();
    for v in &skin.vertices {
        assert!((v.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    assert_eq!(loaded.mesh.vertex_count(), 3273);
    assert_eq!(loaded.mesh.triangle_count(), 4672);
}

#[test]
fn gpu_matches_the_layered_cpu_reference_on_a_gltf_rig() {
    use crusher::ffd::{BlendMode, DeformSettings, FullPath, NormalMode, PruneMode};
    use crusher::player::{Player, PlayerOverrides};
    let Some(ctx) = common::gpu() else { return };
    {
        // Six joints a vertex: more than a top-4 palette row holds, all eight skin slots.
        let dir = common::temp_dir("gltf", "influences");
        let figure = dir.join("figure.toml");
        let text = format!(
            "model = {:?}\n[lattice]\ndims = [4, 4, 4]\n[skeleton]\njoints = 8\n\
             [simulation]\nenabled = true\ngravity = [0.0, -3.0, 0.0]\n[animation]\nframes = 40\nfps = 30.0\n",
            sample("figure-6-influences").display().to_string()
        );
        std::fs::write(&figure, text).unwrap();
        let figure = figure.to_str().unwrap().to_owned();
        // Mid-stride, the head squashed by its muscles; mid-swing, the lattice on the joint that
        // owns most vertices sagging.
        for (spec, frame) in [("cesium-walk", 13), (figure.as_str(), 20)] {
            let scene = crusher::scene::Scene::load(spec).unwrap();
            assert!(
                scene.skeleton.as_ref().unwrap().skin.is_some(),
                "the file's own skin"
            );
            let diagonal = scene.lattice.diagonal();
            let overrides = PlayerOverrides {
                size: Some([96, 72]),
                ..PlayerOverrides::default()
            };
            let mut player = Player::new(&ctx, scene, overrides).unwrap();
            player.advance(frame).unwrap();
            let rest = player.deformable().source.rest.clone();
            let top = |k| BlendMode::Top {
                k,
                mode: PruneMode::Renormalized,
            };
            let cases = [
                (top(4), NormalMode::Blended, false),
                (top(8), NormalMode::Rest, true),
                (BlendMode::Joints, NormalMode::Blended, false),
                (BlendMode::Full64, NormalMode::Blended, false),
                (BlendMode::Full64, NormalMode::Blended, true),
                (BlendMode::Exact, NormalMode::Jacobian, false),
                (BlendMode::Exact, NormalMode::Jacobian, true),
                (BlendMode::Cpu, NormalMode::Jacobian, false),
            ];
            for (blend, normals, prepass) in cases {
                let settings = DeformSettings {
                    blend,
                    normals,
                    prepass,
                    full_path: FullPath::Auto,
                    capture: true,
                };
                let context = format!("{spec} {blend} {} prepass {prepass}", normals.name());
                common::assert_gpu_equals_cpu(
                    &mut player,
                    settings,
                    &rest,
                    diagonal,
                    0.1,
                    &context,
                );
            }
        }
    }
    common::finish_clean(ctx);
}

/// Runs crusher with `args`, asserting success.
fn crusher(args: &[&str]) {
    let out = common::crusher_command().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "crusher {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `crusher deform --model MODEL --lattice LATTICE EXTRA... --out OUT`, asserting success.
fn deform(model: &str, lattice: &str, extra: &[&str], out: &str) {
    let mut args = vec!["deform", "--model", model, "--lattice", lattice];
    args.extend_from_slice(extra);
    args.extend(["--out", out]);
    crusher(&args);
}

/// A lattice file that squashes the top of whatever it is fitted around and bulges its sides.
fn squash_lattice(dir: &Path) -> PathBuf {
    let mut cvs = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            for _k in 0..4 {
                let mut t = [0.0, 0.0, 0.0];
                if j == 3 {
                    t[1] = -0.25;
                }
                if (j == 1 || j == 2) && (i == 0 || i == 3) {
                    t[0] = if i == 0 { -0.08 } else { 0.08 };
                }
                cvs.push(serde_json::json!({ "translate": t }));
            }
        }
    }
    let path = dir.join("squash.json");
    let lattice = serde_json::json!({ "dims": [4, 4, 4], "padding": 0.02, "cvs": cvs });
    std::fs::write(&path, lattice.to_string()).unwrap();
    path
}

fn obj_positions(path: &Path) -> Vec<DVec3> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            DVec3::new(c[0], c[1], c[2])
        })
        .collect()
}

#[test]
fn deform_writes_the_same_file_back_posed_and_squashed() {
    let dir = common::temp_dir("gltf", "deform");
    let lattice = squash_lattice(&dir);
    let model = sample("RiggedFigure");
    let (model, lattice) = (model.to_str().unwrap(), lattice.to_str().unwrap());
    let out = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    deform(
        model,
        lattice,
        &["--time", "0.6", "--normals", "blended"],
        &out("posed.gltf"),
    );
    deform(
        model,
        lattice,
        &["--time", "0.6", "--normals", "blended"],
        &out("posed.obj"),
    );
    deform(model, lattice, &["--blend", "top4"], &out("rest.glb"));
    deform(
        "builtin:cesium-man",
        lattice,
        &["--backend", "gpu", "--blend", "full64"],
        &out("cesium.glb"),
    );

    // The written file, skinned at --time, is the posed and squashed figure the OBJ holds.
    let written = crusher::assets::load_model(Path::new(&out("posed.gltf"))).unwrap();
    let posed = obj_positions(Path::new(&out("posed.obj")));
    let original = crusher::assets::load_model(Path::new(model)).unwrap();
    let diagonal = f64::from(original.mesh.bounds().diagonal());
    let replayed = crusher_skinned(&written, 0.6);
    assert_eq!(replayed.len(), posed.len());
    let worst = replayed
        .iter()
        .zip(&posed)
        .map(|(a, b)| (*a - *b).length() / diagonal)
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "replayed vs OBJ: {worst:e}");
    // And it really is squashed: the pose alone is not what the OBJ holds.
    let unsquashed = crusher_skinned(&original, 0.6);
    let moved = unsquashed
        .iter()
        .zip(&posed)
        .map(|(a, b)| (*a - *b).length() / diagonal)
        .fold(0.0, f64::max);
    assert!(moved > 0.02, "the lattice moved nothing ({moved})");
    // Without --lattice, --time writes the pose alone.
    crusher(&[
        "deform",
        "--model",
        model,
        "--time",
        "0.6",
        "--out",
        &out("pose-only.obj"),
    ]);
    let pose_only = obj_positions(Path::new(&out("pose-only.obj")));
    assert_eq!(pose_only.len(), unsquashed.len());
    let worst = unsquashed
        .iter()
        .zip(&pose_only)
        .map(|(a, b)| (*a - *b).length() / diagonal)
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-5,
        "the pose alone vs the skinned reference: {worst:e}"
    );
    // Everything but positions, normals (and normalised weights) is kept.
    let before: Value = serde_json::from_slice(&std::fs::read(model).unwrap()).unwrap();
    let after: Value = serde_json::from_slice(&std::fs::read(out("posed.gltf")).unwrap()).unwrap();
    for key in [
        "nodes",
        "skins",
        "animations",
        "materials",
        "meshes",
        "scenes",
        "scene",
    ] {
        assert_eq!(before[key], after[key], "{key} changed");
    }
    assert_eq!(
        written.mesh.triangle_count(),
        original.mesh.triangle_count()
    );

    // The GLB keeps CesiumMan's texture, moved from a data URI into its binary chunk.
    let cesium = crusher::assets::load_model(Path::new(&out("cesium.glb"))).unwrap();
    let texture = cesium.mesh.texture.as_ref().unwrap();
    assert_eq!((texture.width, texture.height), (1024, 1024));

    // The same round trip through the morph layer: the written file's base shape has the
    // offsets taken off again, so morph + skin at --time give the OBJ.
    let morphed = sample("morph-cylinder");
    let morphed = morphed.to_str().unwrap();
    deform(morphed, lattice, &["--time", "0.8"], &out("morph.gltf"));
    deform(morphed, lattice, &["--time", "0.8"], &out("morph.obj"));
    let written = crusher::assets::load_model(Path::new(&out("morph.gltf"))).unwrap();
    let posed = obj_positions(Path::new(&out("morph.obj")));
    let diagonal = f64::from(written.mesh.bounds().diagonal());
    let worst = crusher_skinned(&written, 0.8)
        .iter()
        .zip(&posed)
        .map(|(a, b)| (*a - *b).length() / diagonal)
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "morph round trip: {worst:e}");

    // Every file crusher wrote passes the Khronos validator with no errors.
    let validator = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/gltf-validator");
    if !validator.join("node_modules/gltf-validator").is_dir() {
        assert!(
            !common::in_ci(),
            "CI must install tools/gltf-validator (npm ci)"
        );
        eprintln!("skipping the glTF validator: run `npm ci` in tools/gltf-validator");
        return;
    }
    let report = std::process::Command::new("node")
        .arg(validator.join("validate.js"))
        .args([
            out("posed.gltf"),
            out("rest.glb"),
            out("cesium.glb"),
            out("morph.gltf"),
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&report.stdout);
    println!("{text}");
    assert!(
        report.status.success(),
        "validator: {text} {}",
        String::from_utf8_lossy(&report.stderr)
    );
    assert_eq!(text.matches("\"errors\":0").count(), 4, "{text}");
}

#[test]
fn animate_export_plays_the_captured_frames_back() {
    use crusher::ffd::DeformSettings;
    use crusher::player::{Player, PlayerOverrides};
    let Some(ctx) = common::gpu() else { return };
    let dir = common::temp_dir("gltf", "export");
    let path = dir.join("walk.gltf");
    {
        let scene = crusher::scene::Scene::load("cesium-walk").unwrap();
        let overrides = PlayerOverrides {
            size: Some([64, 48]),
            ..PlayerOverrides::default()
        };
        let mut player = Player::new(&ctx, scene, overrides).unwrap();
        let mut frames = Vec::new();
        for k in 0..6 {
            player.advance(k * 4).unwrap();
            let settings = DeformSettings {
                capture: true,
                ..player.settings
            };
            let style = player.style;
            frames.push(
                player
                    .render_with(settings, &style, Readback::Skip)
                    .unwrap()
                    .captured
                    .unwrap(),
            );
        }
        crusher::gltf_io::export::write_animation(player.mesh(), &frames, 7.5, "walk", &path)
            .unwrap();
        // Read back plainly: base + target k is frame k + 1, and the STEP weights animation
        // turns on target k - 1 alone at frame k's time.
        let file = Reference::read(&path);
        let primitive = &file.json["meshes"][0]["primitives"][0];
        let base = file.accessor(primitive["attributes"]["POSITION"].as_u64().unwrap() as usize);
        for (k, frame) in frames.iter().enumerate() {
            let delta = match k {
                0 => vec![vec![0.0; 3]; base.len()],
                _ => file
                    .accessor(primitive["targets"][k - 1]["POSITION"].as_u64().unwrap() as usize),
            };
            for ((b, d), v) in base.iter().zip(&delta).zip(frame) {
                for c in 0..3 {
                    let played = (b[c] + d[c]) as f32;
                    assert!(
                        (played - v.position[c]).abs() <= 1e-6,
                        "frame {k}: {played} vs {}",
                        v.position[c]
                    );
                }
            }
        }
        // The texture and its coordinates come along.
        assert_eq!(file.json["images"][0]["mimeType"], "image/png");
        assert_eq!(
            file.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"],
            0
        );
        let uv = file.accessor(primitive["attributes"]["TEXCOORD_0"].as_u64().unwrap() as usize);
        assert_eq!(uv.len(), base.len());
        // crusher's own morph layer plays the export back: frame k at its time.
        let played = crusher::assets::load_model(&path).unwrap();
        let model = played.gltf.as_ref().unwrap();
        let morph = model.morph.as_ref().unwrap();
        assert!(played.mesh.texture.is_some());
        for (k, frame) in frames.iter().enumerate() {
            let weights = morph.weights(Some(0), k as f64 / 7.5);
            let (p, _) = morph.apply(&weights, &model.points, &model.points);
            for (a, v) in p.iter().zip(frame) {
                let v = glam::Vec3::from(v.position).as_dvec3();
                assert!((*a - v).length() < 1e-5, "played frame {k}: {a} vs {v}");
            }
        }
        let sampler = &file.json["animations"][0]["samplers"][0];
        assert_eq!(sampler["interpolation"], "STEP");
        let times = file.accessor(sampler["input"].as_u64().unwrap() as usize);
        let weights = file.accessor(sampler["output"].as_u64().unwrap() as usize);
        assert_eq!(times.len(), 6);
        assert!((times[2][0] - 2.0 / 7.5).abs() < 1e-6);
        for k in 0..6 {
            let row: Vec<f64> = weights[k * 5..(k + 1) * 5].iter().map(|w| w[0]).collect();
            let expected: Vec<f64> = (0..5)
                .map(|t| f64::from(u8::from(k > 0 && t == k - 1)))
                .collect();
            assert_eq!(row, expected, "weights at frame {k}");
        }
    }
    common::finish_clean(ctx);
    let validator = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/gltf-validator");
    if validator.join("node_modules/gltf-validator").is_dir() {
        let report = std::process::Command::new("node")
            .arg(validator.join("validate.js"))
            .arg(&path)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&report.stdout);
        assert!(
            report.status.success() && text.contains("\"errors\":0"),
            "validator: {text}"
        );
    } else {
        assert!(
            !common::in_ci(),
            "CI must install tools/gltf-validator (npm ci)"
        );
    }
}

#[test]
fn golden_frames_of_the_samples_in_their_own_scenes() {
    use crusher::player::{Player, PlayerOverrides};
    let Some(ctx) = common::gpu() else { return };
    {
        for (name, picks) in [("RiggedFigure", [0, 15, 30]), ("RiggedSimple", [0, 20, 45])] {
            let path = sample(name);
            let loaded = crusher::assets::load_model(&path).unwrap();
            let scene = crusher::scene::Scene::for_model(&path, loaded).unwrap();
            let overrides = PlayerOverrides {
                size: Some([160, 120]),
                ..PlayerOverrides::default()
            };
            let mut player = Player::new(&ctx, scene, overrides).unwrap();
            for k in picks {
                player.advance(k).unwrap();
                let image = player.render(Readback::Image).unwrap().image;
                let rgb = image::DynamicImage::ImageRgba8(image).into_rgb8();
                common::assert_golden(
                    &format!("gltf-{name}-{k:04}-160x120"),
                    &rgb,
                    common::Tolerance::new(24, 0.005),
                );
            }
        }
    }
    common::finish_clean(ctx);
}

#[test]
fn morph_targets_come_first_then_the_skin_then_the_lattice_on_the_gpu_too() {
    use crusher::ffd::{BlendMode, DeformSettings, FullPath, NormalMode, PruneMode};
    use crusher::player::{Player, PlayerOverrides};
    let path = sample("morph-cylinder");
    let loaded = crusher::assets::load_model(&path).unwrap();
    let morph = loaded.gltf.as_ref().unwrap().morph.as_ref().unwrap();
    assert_eq!(morph.default_weights, vec![0.25, 0.0]);
    let w = morph.weights(Some(0), 0.8);
    assert!(
        (w[0] - 1.0).abs() < 1e-6 && (w[1] - 0.3).abs() < 1e-6,
        "{w:?}"
    );
    let diagonal = f64::from(loaded.mesh.bounds().diagonal());
    let reach = morph.targets[0]
        .positions
        .iter()
        .map(|d| d.length())
        .fold(0.0, f64::max);
    assert!(
        reach > 0.01 * diagonal,
        "target 0 bulges by {reach} of {diagonal}"
    );

    let Some(ctx) = common::gpu() else { return };
    {
        let dir = common::temp_dir("gltf", "morph");
        let scene_path = dir.join("morph.toml");
        let text = format!(
            "model = {:?}\n[lattice]\ndims = [4, 4, 4]\n[skeleton]\nlattice_bone = \"Bone.001\"\n\
             [simulation]\nenabled = true\ngravity = [0.0, -4.0, 0.0]\n[animation]\nframes = 40\nfps = 30.0\n",
            path.display().to_string()
        );
        std::fs::write(&scene_path, text).unwrap();
        let scene = crusher::scene::Scene::load(scene_path.to_str().unwrap()).unwrap();
        assert!(scene.morph.is_some());
        let overrides = PlayerOverrides {
            size: Some([96, 72]),
            keep_vertex_order: true,
            ..PlayerOverrides::default()
        };
        let mut player = Player::new(&ctx, scene, overrides).unwrap();
        player.advance(24).unwrap();
        let base = player.mesh().surface();
        let top = |k| BlendMode::Top {
            k,
            mode: PruneMode::Renormalized,
        };
        for (blend, normals, prepass) in [
            (top(4), NormalMode::Blended, false),
            (BlendMode::Full64, NormalMode::Blended, true),
            (BlendMode::Exact, NormalMode::Jacobian, false),
            (BlendMode::Exact, NormalMode::Jacobian, true),
            (BlendMode::Cpu, NormalMode::Blended, false),
        ] {
            let settings = DeformSettings {
                blend,
                normals,
                prepass,
                full_path: FullPath::Auto,
                capture: true,
            };
            let context = format!("{blend} {} prepass {prepass}", normals.name());
            common::assert_gpu_equals_cpu(&mut player, settings, &base, diagonal, 0.05, &context);
        }
        // The shape the deformers were given is the file's base plus its offsets at the frame's
        // weights (the player keeps glTF's vertex order here).
        let t = 24.0 / 30.0;
        let weights = morph.weights(Some(0), t);
        let (expected, _) = morph.apply(
            &weights,
            &loaded.gltf.as_ref().unwrap().points,
            &loaded.gltf.as_ref().unwrap().points,
        );
        let shape = player.deformable().source.rest_points();
        let worst = shape
            .iter()
            .zip(&expected)
            .map(|(a, b)| (*a - *b).length() / diagonal)
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "the morphed shape: {worst:e}");
    }
    common::finish_clean(ctx);
}

#[test]
fn bin_files_glb_strips_and_fans_load_like_the_embedded_file() {
    let dir = common::temp_dir("gltf", "forms");
    let embedded = crusher::assets::load_model(&sample("SimpleSkin")).unwrap();
    // The same file with its buffers as .bin files beside it (one with a %-escaped name).
    let mut doc: Value =
        serde_json::from_slice(&std::fs::read(sample("SimpleSkin")).unwrap()).unwrap();
    for (i, buffer) in doc["buffers"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        let uri = buffer["uri"].as_str().unwrap().to_owned();
        let data = base64::engine::general_purpose::STANDARD
            .decode(uri.split_once(";base64,").unwrap().1)
            .unwrap();
        let name = format!("buffer {i}.bin");
        std::fs::write(dir.join(&name), data).unwrap();
        buffer["uri"] = Value::from(name.replace(' ', "%20"));
    }
    let external = dir.join("external.gltf");
    std::fs::write(&external, doc.to_string()).unwrap();
    let loaded = crusher::assets::load_model(&external).unwrap();
    assert_eq!(loaded.mesh.positions, embedded.mesh.positions);
    assert_eq!(loaded.mesh.indices, embedded.mesh.indices);

    // A GLB crusher wrote loads back with the same triangles.
    let out = dir.join("rest.glb");
    deform(
        sample("SimpleSkin").to_str().unwrap(),
        "lander",
        &[],
        out.to_str().unwrap(),
    );
    let glb = crusher::assets::load_model(&out).unwrap();
    assert_eq!(glb.mesh.indices, embedded.mesh.indices);
    assert_eq!(glb.mesh.vertex_count(), embedded.mesh.vertex_count());

    // A strip and a fan over the same five points, indexed by u8 and by u32 (the samples use
    // u16): three triangles each, wound as glTF says (strip: every other one flipped; fan:
    // around the first vertex).
    let points: Vec<f32> = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 2.0, 0.0],
    ]
    .iter()
    .flatten()
    .copied()
    .collect();
    let mut bytes: Vec<u8> = points.iter().flat_map(|f| f.to_le_bytes()).collect();
    bytes.extend([0u8, 1, 2, 3, 4, 0, 0, 0]);
    bytes.extend((0u32..5).flat_map(u32::to_le_bytes));
    let strips = serde_json::json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [{ "mesh": 0 }, { "mesh": 1, "translation": [5.0, 0.0, 0.0] }],
        "meshes": [
            { "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "mode": 5 }] },
            { "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 2, "mode": 6 }] }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 2.0, 0.0] },
            { "bufferView": 1, "componentType": 5121, "count": 5, "type": "SCALAR" },
            { "bufferView": 2, "componentType": 5125, "count": 5, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteLength": 60 },
            { "buffer": 0, "byteOffset": 60, "byteLength": 5 },
            { "buffer": 0, "byteOffset": 68, "byteLength": 20 }
        ],
        "buffers": [{ "byteLength": bytes.len(), "uri": format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bytes)) }]
    });
    let strips_path = dir.join("strips.gltf");
    std::fs::write(&strips_path, strips.to_string()).unwrap();
    let loaded = crusher::assets::load_model(&strips_path).unwrap();
    assert_eq!(
        loaded.mesh.indices,
        vec![0, 1, 2, 2, 1, 3, 2, 3, 4, 5, 6, 7, 5, 7, 8, 5, 8, 9],
        "strip then fan (the second node's vertices from 5)"
    );
    assert_eq!(
        loaded.mesh.positions[5],
        glam::Vec3::new(5.0, 0.0, 0.0),
        "node transforms apply"
    );
}
