//! The cartoon taxicab in `assets/taxi/` is authored by this generator.
//!
//! `taxi_asset_is_current` fails when the committed OBJ/MTL differ from what the generator
//! makes; run with `CRUSHER_BLESS=1` to rewrite them after changing the design. The other tests
//! check what the asset promises: 1-5k triangles, every shell closed and consistently wound
//! outwards, and the materials a taxi needs.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::PathBuf;

use glam::Vec3;

/// The taxi sits in the demo car's frame: x across (about 5.2 wide), y up from about 0,
/// z along its length (about 10.4), front towards +z.
const MATERIALS: &[(&str, [f32; 3])] = &[
    ("body", [1.0, 0.8, 0.0]),
    ("window", [0.16, 0.2, 0.28]),
    ("tyre", [0.08, 0.08, 0.08]),
    ("hubcap", [0.72, 0.72, 0.75]),
    ("check_black", [0.06, 0.06, 0.06]),
    ("check_white", [0.95, 0.95, 0.95]),
    ("sign", [0.98, 0.96, 0.86]),
    ("headlight", [1.0, 1.0, 0.78]),
    ("taillight", [0.9, 0.12, 0.1]),
    ("bumper", [0.55, 0.55, 0.6]),
];

#[derive(Default)]
struct Builder {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    /// Triangles as (material, [(position, normal); 3]).
    faces: Vec<(&'static str, [(usize, usize); 3])>,
}

impl Builder {
    fn position(&mut self, p: Vec3) -> usize {
        self.positions.push(p);
        self.positions.len() - 1
    }

    fn normal(&mut self, n: Vec3) -> usize {
        self.normals.push(n.normalize());
        self.normals.len() - 1
    }

    fn quad(&mut self, material: &'static str, corners: [(usize, usize); 4]) {
        let [a, b, c, d] = corners;
        self.faces.push((material, [a, b, c]));
        self.faces.push((material, [a, c, d]));
    }

    /// A rounded box: a cube grid (`cells` per axis) pushed onto a box of `half` extents with
    /// edges rounded by `round` (a fraction of each half extent). `taper` narrows x and z towards
    /// the top. `paint` picks each cell's material from its face normal and cell centre
    /// (in -1..1 cube coordinates).
    fn rounded_box(
        &mut self,
        center: Vec3,
        half: Vec3,
        cells: [i32; 3],
        round: f32,
        taper: f32,
        paint: &dyn Fn(Vec3, Vec3) -> &'static str,
    ) {
        let mut shared: HashMap<[i32; 3], (usize, usize)> = HashMap::new();
        let [nx, ny, nz] = cells;
        let cube = |g: [i32; 3]| {
            Vec3::new(
                2.0 * g[0] as f32 / nx as f32 - 1.0,
                2.0 * g[1] as f32 / ny as f32 - 1.0,
                2.0 * g[2] as f32 / nz as f32 - 1.0,
            )
        };
        let mut vertex = |b: &mut Builder, g: [i32; 3]| {
            *shared.entry(g).or_insert_with(|| {
                let c = cube(g);
                let inner = c.clamp(Vec3::splat(-(1.0 - round)), Vec3::splat(1.0 - round));
                let offset = c - inner;
                let direction = if offset.length() > 0.0 {
                    offset.normalize()
                } else {
                    Vec3::ZERO
                };
                let rounded = inner + direction * round;
                let t = (rounded.y + 1.0) * 0.5;
                let squeeze = 1.0 - taper * t;
                let scale = Vec3::new(half.x * squeeze, half.y, half.z * squeeze);
                let p = center + rounded * scale;
                // Normal of the scaled surface: the inverse-transpose of the scale.
                let n = (direction / scale).normalize();
                (b.position(p), b.normal(n))
            })
        };
        // Each face: (fixed axis, side, first grid axis, second grid axis) with
        // first x second = outward normal, so quads wind counter-clockwise from outside.
        let faces: [(usize, i32, usize, usize); 6] = [
            (0, 1, 1, 2),
            (0, -1, 2, 1),
            (1, 1, 2, 0),
            (1, -1, 0, 2),
            (2, 1, 0, 1),
            (2, -1, 1, 0),
        ];
        for (axis, side, a, b) in faces {
            let extent = [nx, ny, nz];
            for i in 0..extent[a] {
                for j in 0..extent[b] {
                    let at = |di: i32, dj: i32| {
                        let mut g = [0; 3];
                        g[axis] = if side > 0 { extent[axis] } else { 0 };
                        g[a] = i + di;
                        g[b] = j + dj;
                        g
                    };
                    let corners = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
                    let centre = corners.iter().fold(Vec3::ZERO, |s, &g| s + cube(g)) * 0.25;
                    let mut outward = Vec3::ZERO;
                    outward[axis] = side as f32;
                    let material = paint(outward, centre);
                    let v = corners.map(|g| vertex(self, g));
                    self.quad(material, v);
                }
            }
        }
    }

    /// A wheel along x: a tread and two caps, the outer one with a hubcap.
    fn wheel(
        &mut self,
        center: Vec3,
        radius: f32,
        half_width: f32,
        segments: usize,
        outer_side: f32,
    ) {
        let ring = |b: &mut Builder, x: f32, r: f32| -> Vec<usize> {
            (0..segments)
                .map(|s| {
                    let angle = s as f32 / segments as f32 * std::f32::consts::TAU;
                    b.position(center + Vec3::new(x, r * angle.cos(), r * angle.sin()))
                })
                .collect()
        };
        let left = ring(self, -half_width, radius);
        let right = ring(self, half_width, radius);
        // Tread: radial normals, hard edges to the caps.
        let tread_normals: Vec<usize> = (0..segments)
            .map(|s| {
                let angle = s as f32 / segments as f32 * std::f32::consts::TAU;
                self.normal(Vec3::new(0.0, angle.cos(), angle.sin()))
            })
            .collect();
        for s in 0..segments {
            let t = (s + 1) % segments;
            self.quad(
                "tyre",
                [
                    (left[s], tread_normals[s]),
                    (left[t], tread_normals[t]),
                    (right[t], tread_normals[t]),
                    (right[s], tread_normals[s]),
                ],
            );
        }
        for (x, rim, sign) in [(half_width, &right, 1.0f32), (-half_width, &left, -1.0f32)] {
            let normal = self.normal(Vec3::new(sign, 0.0, 0.0));
            let hub = ring(self, x, radius * 0.55);
            let middle = self.position(center + Vec3::new(x, 0.0, 0.0));
            let hub_material = if sign == outer_side { "hubcap" } else { "tyre" };
            for s in 0..segments {
                let t = (s + 1) % segments;
                // rim(s) -> rim(t) turns from +y towards +z: counter-clockwise seen from +x,
                // so the -x cap takes the reverse order.
                let (a, b) = if sign > 0.0 { (s, t) } else { (t, s) };
                self.quad(
                    "tyre",
                    [
                        (rim[a], normal),
                        (rim[b], normal),
                        (hub[b], normal),
                        (hub[a], normal),
                    ],
                );
                self.faces.push((
                    hub_material,
                    [(middle, normal), (hub[a], normal), (hub[b], normal)],
                ));
            }
        }
    }
}

fn build() -> Builder {
    let mut b = Builder::default();
    // Lower body, 4.9 wide, 1.7 tall, 10.2 long: a chequer stripe along both sides, headlights
    // and a bumper at the front, tail lights and a bumper at the back.
    b.rounded_box(
        Vec3::new(0.0, 1.55, 0.0),
        Vec3::new(2.45, 0.85, 5.1),
        [12, 6, 24],
        0.3,
        0.0,
        &|normal, c| {
            let row = ((c.y + 1.0) * 3.0).floor() as i32; // 0..6 from the bottom
            let column = ((c.z + 1.0) * 12.0).floor() as i32;
            if normal.x != 0.0 && (row == 3 || row == 4) {
                if (row + column) % 2 == 0 {
                    "check_black"
                } else {
                    "check_white"
                }
            } else if normal.z != 0.0 && row == 0 {
                "bumper"
            } else if normal.z > 0.0 && row == 4 && c.x.abs() > 0.45 && c.x.abs() < 0.85 {
                "headlight"
            } else if normal.z < 0.0 && row == 4 && c.x.abs() > 0.5 && c.x.abs() < 0.85 {
                "taillight"
            } else {
                "body"
            }
        },
    );
    // Cabin, tapered, with side and front/back windows between yellow pillars.
    b.rounded_box(
        Vec3::new(0.0, 3.05, -0.6),
        Vec3::new(2.1, 0.72, 2.5),
        [8, 4, 10],
        0.25,
        0.18,
        &|normal, c| {
            let upper = c.y > -0.5 && c.y < 0.75;
            let side_window = normal.x != 0.0 && upper && c.z.abs() < 0.8 && c.z.abs() > 0.05;
            let end_window = normal.z != 0.0 && upper && c.x.abs() < 0.75;
            if side_window || end_window {
                "window"
            } else {
                "body"
            }
        },
    );
    // The roof sign.
    b.rounded_box(
        Vec3::new(0.0, 3.98, -0.6),
        Vec3::new(0.9, 0.3, 0.36),
        [2, 2, 2],
        0.2,
        0.0,
        &|_, _| "sign",
    );
    for (x, z) in [(2.2, 3.2), (-2.2, 3.2), (2.2, -3.2), (-2.2, -3.2)] {
        b.wheel(Vec3::new(x, 0.75, z), 0.75, 0.42, 20, f32::signum(x));
    }
    b
}

fn to_obj(b: &Builder) -> (String, String) {
    let mut obj = String::from(
        "# crusher cartoon taxicab, generated by tests/taxi_asset.rs (CRUSHER_BLESS=1 rewrites it)\n\
         # Frame: x across, y up, z along the length, front towards +z; the demo car's frame.\n\
         mtllib taxi.mtl\no taxi\n",
    );
    for p in &b.positions {
        writeln!(obj, "v {:.4} {:.4} {:.4}", p.x, p.y, p.z).unwrap();
    }
    for n in &b.normals {
        writeln!(obj, "vn {:.4} {:.4} {:.4}", n.x, n.y, n.z).unwrap();
    }
    let mut by_material: BTreeMap<&str, Vec<[(usize, usize); 3]>> = BTreeMap::new();
    for (material, face) in &b.faces {
        by_material.entry(material).or_default().push(*face);
    }
    for (material, faces) in by_material {
        writeln!(obj, "usemtl {material}").unwrap();
        for face in faces {
            let [a, b2, c] = face.map(|(p, n)| format!("{}//{}", p + 1, n + 1));
            writeln!(obj, "f {a} {b2} {c}").unwrap();
        }
    }
    let mut mtl = String::from("# crusher cartoon taxicab materials (diffuse colours only)\n");
    for (name, [r, g, bl]) in MATERIALS {
        writeln!(mtl, "\nnewmtl {name}\nKd {r} {g} {bl}").unwrap();
    }
    (obj, mtl)
}

fn asset_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/taxi")
}

#[test]
fn taxi_asset_is_current() {
    let (obj, mtl) = to_obj(&build());
    let dir = asset_dir();
    if std::env::var("CRUSHER_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(dir.join("taxi.obj"), &obj).unwrap();
        std::fs::write(dir.join("taxi.mtl"), &mtl).unwrap();
    }
    let committed_obj = std::fs::read_to_string(dir.join("taxi.obj")).unwrap();
    let committed_mtl = std::fs::read_to_string(dir.join("taxi.mtl")).unwrap();
    assert!(
        committed_obj == obj,
        "assets/taxi/taxi.obj is stale: rerun with CRUSHER_BLESS=1"
    );
    assert!(
        committed_mtl == mtl,
        "assets/taxi/taxi.mtl is stale: rerun with CRUSHER_BLESS=1"
    );
}

#[test]
fn taxi_is_closed_consistently_wound_and_sized() {
    let b = build();
    let triangles = b.faces.len();
    assert!((1000..=5000).contains(&triangles), "{triangles} triangles");
    // Closed and consistently wound: every directed edge appears once and its reverse once.
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for (_, face) in &b.faces {
        for k in 0..3 {
            let edge = (face[k].0, face[(k + 1) % 3].0);
            *directed.entry(edge).or_default() += 1;
        }
    }
    for (&(a, c), &count) in &directed {
        assert_eq!(count, 1, "edge {a}-{c} used {count} times in one direction");
        assert_eq!(directed.get(&(c, a)), Some(&1), "edge {a}-{c} has no twin");
    }
    // Wound outwards: the signed volume of the whole is positive, and each face normal agrees
    // with its corners' normals.
    let mut volume = 0.0f64;
    for (_, face) in &b.faces {
        let [p0, p1, p2] = face.map(|(p, _)| b.positions[p].as_dvec3());
        volume += p0.dot(p1.cross(p2)) / 6.0;
        let face_normal = (p1 - p0).cross(p2 - p0);
        let corner_normals = face
            .iter()
            .fold(glam::DVec3::ZERO, |s, &(_, n)| s + b.normals[n].as_dvec3());
        assert!(
            face_normal.dot(corner_normals) >= 0.0,
            "a face winds against its normals"
        );
    }
    assert!(volume > 50.0, "signed volume {volume}");
}

#[test]
fn taxi_loads_with_every_material() {
    let loaded = crusher::mesh::load_obj(&asset_dir().join("taxi.obj")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let names: Vec<&str> = loaded
        .mesh
        .materials
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    for (name, _) in MATERIALS {
        assert!(
            names.contains(name),
            "material {name} missing from {names:?}"
        );
    }
    let bounds = loaded.mesh.bounds();
    assert!(bounds.min.y > -0.05 && bounds.max.y < 4.4, "{bounds:?}");
    assert!((bounds.max.z - bounds.min.z) > 9.5);
}
