//! A scene of many objects (`[[object]]`): each object's own scene file (the scene's with the
//! object's model, `[lattice]` and `[simulation]` fields), resolved like a one-object scene,
//! then placed in the world with its lattice.
//!
//! Invariants: a placement is a rotation, a uniform scale and a translation, so an object's
//! FFD weights are the same before and after placing (its lattice moves with it); an error
//! about a field an object sets names it as `object[N].field`; what a scene of many objects
//! cannot do yet (muscles, skeletons, the demo's collision mode) is refused by name.

use glam::{DQuat, DVec3};

use super::file::{Event, ObjectSection, SceneFile};
use crate::ffd::{Lattice, Palette};
use crate::mesh::Mesh;
use crate::sim::{CollisionMode, SimConfig, World};
use crate::{Error, Result};

/// One object of a scene after the first (the first is the scene's own fields).
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// Its name (`object[N].name`, default `objectN`).
    pub name: String,
    /// The placed model.
    pub mesh: Mesh,
    /// The placed model file's positions (what the lattice was fitted around, placed).
    pub points: Vec<DVec3>,
    /// The placed lattice.
    pub lattice: Lattice,
    /// Its initial palette.
    pub palette: Palette,
    /// Its simulation's constants and world (the scene's planes and anvils, its own proxies).
    pub simulation: Option<(SimConfig, World)>,
}

/// Where an object goes: p ↦ R·(s·(p − c)) + position, c the centre of its rest box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// R.
    pub rotation: DQuat,
    /// s.
    pub scale: f64,
    /// c.
    pub center: DVec3,
    /// Where c goes.
    pub position: DVec3,
}

impl Placement {
    /// `object`'s placement for a model whose file positions are `points`.
    pub fn of(object: &ObjectSection, points: &[DVec3], field: &str) -> Result<Self> {
        let (min, max) = points.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let center = (min + max) * 0.5;
        let position = object.position.map_or(center, DVec3::from) + DVec3::from(object.offset);
        if !(position.is_finite() && object.rotation.iter().all(|a| a.is_finite())) {
            return Err(Error::field(
                "scene",
                format!("{field}.position"),
                "position and rotation must be finite",
            ));
        }
        if !(object.scale.is_finite() && object.scale > 0.0) {
            return Err(Error::field(
                "scene",
                format!("{field}.scale"),
                format!("must be a positive number, not {}", object.scale),
            ));
        }
        let [x, y, z] = object.rotation.map(f64::to_radians);
        Ok(Self {
            rotation: DQuat::from_rotation_z(z)
                * DQuat::from_rotation_y(y)
                * DQuat::from_rotation_x(x),
            scale: object.scale,
            center,
            position,
        })
    }

    /// Where the point `p` goes.
    #[must_use]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * ((p - self.center) * self.scale) + self.position
    }

    /// Whether it moves nothing.
    #[must_use]
    pub fn is_identity(&self) -> bool {
        self.rotation == DQuat::IDENTITY && self.scale == 1.0 && self.position == self.center
    }

    /// `lattice` placed: its frame turned by R, its box scaled by s and moved, so each point
    /// keeps its (u, v, w) and so its weights.
    #[must_use]
    pub fn lattice(&self, lattice: &Lattice) -> Lattice {
        let rotation = (self.rotation * lattice.rotation).normalize();
        let shift = self.position - self.rotation * (self.center * self.scale);
        Lattice {
            rotation,
            min: lattice.min * self.scale + rotation.inverse() * shift,
            extent: lattice.extent * self.scale,
            ..*lattice
        }
    }

    /// `mesh` placed: positions moved, normals turned.
    #[must_use]
    pub fn mesh(&self, mesh: &Mesh) -> Mesh {
        let mut placed = mesh.clone();
        for p in &mut placed.positions {
            *p = self.apply(p.as_dvec3()).as_vec3();
        }
        for n in &mut placed.normals {
            *n = (self.rotation * n.as_dvec3()).as_vec3().normalize_or_zero();
        }
        placed
    }

    /// A palette's CV offsets turned and scaled with the lattice (rotations conjugated).
    #[must_use]
    pub fn palette(&self, palette: &Palette) -> Palette {
        let mut placed = palette.clone();
        for t in &mut placed.transforms {
            t.translate = self.rotation * (t.translate * self.scale);
            t.rotate = (self.rotation * t.rotate * self.rotation.inverse()).normalize();
        }
        placed
    }

    /// A world's proxy points and shell placed with their object (their weights do not
    /// change).
    pub fn world(&self, world: &mut World) {
        if let Some(proxies) = world.proxies.as_mut() {
            for p in &mut proxies.rest {
                *p = self.apply(*p);
            }
        }
        if let Some(shell) = world.shell.as_mut() {
            for p in &mut shell.rest {
                *p = self.apply(*p);
            }
            shell.radius *= self.scale;
        }
    }
}

/// The scene file object `index` is resolved from: `file` with the object's model and its
/// `[lattice]` and `[simulation]` fields, and no objects.
pub(super) fn object_file(file: &SceneFile, index: usize) -> Result<SceneFile> {
    let object = &file.objects[index];
    let field = format!("object[{index}]");
    let mut own = file.clone();
    own.model = Some(object.model.clone());
    own.objects = Vec::new();
    own.lattice = file.lattice.overridden_by(&object.lattice);
    own.simulation = file.simulation_with(&object.simulation, &format!("{field}.simulation"))?;
    Ok(own)
}

/// The most objects `crusher profile --objects` makes.
pub const MAX_REPLICAS: usize = 4096;

/// A resolved object's rest lattice box in the world: what its grid cell must hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectBox {
    /// The box's lowest corner.
    pub min: DVec3,
    /// Its highest corner.
    pub max: DVec3,
}

/// What [`replicated`] made.
#[derive(Debug, Clone)]
pub struct Replicas {
    /// The scene file of `count` objects.
    pub file: SceneFile,
    /// Half the grid's width: the farthest any copy's box reaches from the origin in x or z.
    pub half_extent: f64,
    /// The world's walls were taken down (the floor kept): the grid is wider than they are.
    pub walls_removed: bool,
}

/// `file` with its objects (or its one model, as an object) repeated in order to `count`
/// objects, each copy in its own cell of a square grid in x and z centred on the origin, at
/// its own height and turned as the original; `boxes` are the resolved originals' boxes, in
/// order. Cells are a quarter wider than the widest box, so no two copies touch at rest.
/// Copies after the first round are named `NAME-k`. The camera becomes the three-quarter view
/// fitted over every object; walls the grid does not fit in are taken down.
pub fn replicated(file: &SceneFile, boxes: &[ObjectBox], count: usize) -> Result<Replicas> {
    if !(1..=MAX_REPLICAS).contains(&count) {
        return Err(Error::Invalid(format!(
            "--objects {count}: give 1 to {MAX_REPLICAS} objects"
        )));
    }
    let originals: Vec<ObjectSection> = if file.objects.is_empty() {
        let model = file.model.clone().unwrap_or_default();
        vec![ObjectSection {
            name: None,
            model,
            position: None,
            rotation: [0.0; 3],
            scale: 1.0,
            offset: [0.0; 3],
            lattice: super::file::LatticeSection::default(),
            simulation: toml::Table::new(),
        }]
    } else {
        file.objects.clone()
    };
    if boxes.len() != originals.len() {
        return Err(Error::Invalid(format!(
            "{} object boxes for {} objects",
            boxes.len(),
            originals.len()
        )));
    }
    let widest = boxes
        .iter()
        .map(|b| (b.max.x - b.min.x).max(b.max.z - b.min.z))
        .fold(0.0, f64::max);
    let cell = widest.max(1e-6) * 1.25;
    let columns = (count as f64).sqrt().ceil() as usize;
    let rows = count.div_ceil(columns);
    let mut objects = Vec::with_capacity(count);
    let mut half_extent: f64 = 0.0;
    for index in 0..count {
        let original = index % originals.len();
        let round = index / originals.len();
        let mut copy = originals[original].clone();
        let name = name_of(file, original);
        copy.name = Some(match round {
            0 => name,
            k if name.len() + 1 + k.to_string().len() <= 64 => format!("{name}-{k}"),
            _ => format!("object{index}"),
        });
        let (column, row) = (index % columns, index / columns);
        let cell_x = (column as f64 - (columns - 1) as f64 / 2.0) * cell;
        let cell_z = (row as f64 - (rows - 1) as f64 / 2.0) * cell;
        let b = boxes[original];
        let center = (b.min + b.max) * 0.5;
        let shift = DVec3::new(cell_x - center.x, 0.0, cell_z - center.z);
        copy.offset = (DVec3::from(copy.offset) + shift).to_array();
        for corner in [b.min + shift, b.max + shift] {
            half_extent = half_extent.max(corner.x.abs()).max(corner.z.abs());
        }
        objects.push(copy);
    }
    let mut out = file.clone();
    out.model = None;
    out.objects = objects;
    out.camera = super::file::CameraSection {
        preset: Some("three-quarter".into()),
        ..super::file::CameraSection::default()
    };
    let walls_removed = out.world.size.is_some_and(|size| half_extent > size / 2.0);
    if walls_removed {
        out.world.floor = out.world.size.map(|size| -size / 2.0);
        out.world.size = None;
        out.world.draw_box = false;
    }
    Ok(Replicas {
        file: out,
        half_extent,
        walls_removed,
    })
}

/// Refuses what a scene of many objects cannot do yet, naming the field.
pub(super) fn check_many(file: &SceneFile) -> Result<()> {
    for (i, object) in file.objects.iter().enumerate() {
        if let Some(name) = object.name.as_deref().filter(|n| !is_object_name(n)) {
            return Err(Error::field(
                "scene",
                format!("object[{i}].name"),
                format!(
                    "`{name}`: a name is 1 to 64 letters, digits, `-` and `_` (it names files)"
                ),
            ));
        }
    }
    if file.objects.len() < 2 {
        return refuse_sleep(file, "scene");
    }
    let refuse = |field: String, what: &str| {
        Err(Error::field(
            "scene",
            field,
            format!("{what} in a scene of several [[object]]s is not supported yet"),
        ))
    };
    let meteors = file
        .events
        .iter()
        .any(|event| matches!(event, Event::Meteor(_) | Event::Storm(_)));
    if !file.muscles.is_empty() {
        return refuse("muscle".into(), "a muscle");
    }
    if file.skeleton.is_some() {
        return refuse("skeleton".into(), "a skeleton");
    }
    for i in 0..file.objects.len() {
        let field = format!("object[{i}]");
        let own = object_file(file, i)?;
        if own.simulation.enabled != file.simulation.enabled {
            return Err(Error::field(
                "scene",
                format!("{field}.simulation.enabled"),
                "every object of a scene simulates, or none does",
            ));
        }
        if meteors && own.simulation.gravity != file.simulation.gravity {
            return Err(Error::field(
                "scene",
                format!("{field}.simulation.gravity"),
                "meteors fall with the scene's gravity, which every object of a scene with meteors shares",
            ));
        }
        if own.simulation.enabled && own.simulation.collision == CollisionMode::Lander {
            return refuse(
                format!("{field}.simulation.collision"),
                "the demo's collision mode (\"lander\", whose steps each lattice halves alone)",
            );
        }
    }
    let mut names: Vec<String> = (0..file.objects.len()).map(|i| name_of(file, i)).collect();
    names.sort();
    if let Some(pair) = names.windows(2).find(|w| w[0] == w[1]) {
        let index = (0..file.objects.len())
            .filter(|&i| name_of(file, i) == pair[0])
            .nth(1)
            .unwrap_or(0);
        return Err(Error::field(
            "scene",
            format!("object[{index}].name"),
            format!("`{}` names another object too: names must differ", pair[0]),
        ));
    }
    Ok(())
}

/// Refuses `sleep` in a scene of one object (with or without `[[object]]`), which never sleeps;
/// the error names `source`.
pub(super) fn refuse_sleep(file: &SceneFile, source: &str) -> Result<()> {
    let field = if file.simulation.sleep.is_some() {
        Some("simulation.sleep".to_string())
    } else {
        file.objects
            .iter()
            .position(|o| o.simulation.contains_key("sleep"))
            .map(|i| format!("object[{i}].simulation.sleep"))
    };
    match field {
        Some(field) => Err(Error::field(
            source,
            field,
            "objects sleep only in a scene of several [[object]]s: a lone object never does",
        )),
        None => Ok(()),
    }
}

/// Whether `name` may name an object: 1 to 64 ASCII letters, digits, `-` and `_`, as it
/// names files (`lattice_0001_car-1.json`).
#[must_use]
pub fn is_object_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

/// Object `index`'s name.
pub(super) fn name_of(file: &SceneFile, index: usize) -> String {
    file.objects
        .get(index)
        .and_then(|o| o.name.clone())
        .unwrap_or_else(|| format!("object{index}"))
}

/// An error from resolving object `index`'s own scene file, renamed to the object's field
/// where the object set it (`lattice.dims` → `object[1].lattice.dims`; `model` always).
pub(super) fn object_error(file: &SceneFile, index: usize, error: Error) -> Error {
    let Error::Field {
        source_name,
        field,
        reason,
    } = error
    else {
        return error;
    };
    let object = &file.objects[index];
    let set_by_object = |section: &str, table: Option<toml::Table>| {
        field
            .strip_prefix(section)
            .and_then(|rest| rest.strip_prefix('.'))
            .and_then(|key| key.split(['.', '[']).next())
            .is_some_and(|key| table.is_some_and(|t| t.contains_key(key)))
    };
    let own = field == "model"
        || set_by_object("lattice", toml::Table::try_from(&object.lattice).ok())
        || set_by_object("simulation", Some(object.simulation.clone()));
    let field = if own {
        format!("object[{index}].{field}")
    } else {
        field
    };
    Error::Field {
        source_name,
        field,
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::{BoxFit, OutsidePolicy};

    #[test]
    fn a_placed_point_keeps_its_place_in_the_placed_lattice() {
        let points = [
            DVec3::new(-1.0, 0.0, -2.0),
            DVec3::new(3.0, 1.5, 2.0),
            DVec3::new(0.5, 0.2, 0.1),
        ];
        let lattice =
            Lattice::around(&points, [4, 3, 5], BoxFit::default(), OutsidePolicy::Clamp).unwrap();
        let object: ObjectSection = toml::from_str(
            "model = \"m\"\nposition = [10.0, -4.0, 2.0]\nrotation = [20.0, 135.0, -40.0]\nscale = 2.5\n",
        )
        .unwrap();
        let placement = Placement::of(&object, &points, "object[0]").unwrap();
        let placed = placement.lattice(&lattice);
        for &p in &points {
            let before = lattice.local(p);
            let after = placed.local(placement.apply(p));
            assert!((before - after).length() < 1e-12, "{before} {after}");
        }
        // The box centre goes to `position`.
        let center = (points[0] + points[1]) * 0.5;
        assert!((placement.apply(center) - DVec3::new(10.0, -4.0, 2.0)).length() < 1e-12);
        // CVs are placed like points.
        for i in 0..lattice.cv_count() {
            let moved = placement.apply(lattice.rest_position(i));
            assert!((moved - placed.rest_position(i)).length() < 1e-10);
        }
    }

    #[test]
    fn a_placed_copy_of_an_object_is_found_to_be_its_instance() {
        use crate::deformable::Deformable;
        let mesh = crate::mesh::generate::ellipsoid(
            &crate::mesh::Bounds {
                min: glam::Vec3::new(-2.0, -1.0, -1.5),
                max: glam::Vec3::new(2.0, 1.0, 1.5),
            },
            200,
            [0.5; 3],
        );
        let points: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let lattice =
            Lattice::around(&points, [4, 4, 4], BoxFit::default(), OutsidePolicy::Clamp).unwrap();
        let place = |text: &str| {
            let object: ObjectSection = toml::from_str(text).unwrap();
            let placement = Placement::of(&object, &points, "object[1]").unwrap();
            (
                placement.mesh(&mesh),
                placement.lattice(&lattice),
                placement,
            )
        };
        let first = Deformable::new(&mesh, &lattice, None).unwrap();
        let (copy, copy_lattice, placement) = place(
            "model = \"m\"\nposition = [12.0, 3.0, -4.0]\nrotation = [10.0, 75.0, 0.0]\nscale = 0.8\n",
        );
        let own = Deformable::new(&copy, &copy_lattice, None).unwrap();
        let to_instance = own
            .placement_from(&first)
            .expect("a placed copy is an instance");
        for &p in &points {
            let error = (to_instance.transform_point3(p) - placement.apply(p)).length();
            assert!(error < 1e-9, "{error}");
        }
        // Another kind of lattice, or a vertex moved, is no copy.
        let other_dims =
            Lattice::around(&points, [3, 4, 4], BoxFit::default(), OutsidePolicy::Clamp).unwrap();
        let other = Deformable::new(&copy, &placement.lattice(&other_dims), None).unwrap();
        assert!(other.placement_from(&first).is_none());
        let mut moved = copy.clone();
        moved.positions[7].y += 0.01;
        let moved = Deformable::new(&moved, &copy_lattice, None).unwrap();
        assert!(moved.placement_from(&first).is_none());
    }

    #[test]
    fn replicas_fill_a_grid_of_cells_apart_and_keep_their_heights() {
        let text = "name = \"t\"\n[world]\nsize = 20.0\n[[object]]\nname = \"a\"\nmodel = \"m\"\nposition = [0.0, 3.0, 0.0]\n[[object]]\nmodel = \"m\"\nposition = [1.0, 9.0, 0.0]\n";
        let file = SceneFile::parse("t.toml", text).unwrap();
        let boxes = [
            ObjectBox {
                min: DVec3::new(-2.0, 1.0, -1.0),
                max: DVec3::new(2.0, 5.0, 1.0),
            },
            ObjectBox {
                min: DVec3::new(-1.0, 7.0, -1.0),
                max: DVec3::new(3.0, 11.0, 1.0),
            },
        ];
        let replicas = replicated(&file, &boxes, 7).unwrap();
        let objects = &replicas.file.objects;
        let names: Vec<&str> = objects.iter().map(|o| o.name.as_deref().unwrap()).collect();
        assert_eq!(
            names,
            [
                "a",
                "object1",
                "a-1",
                "object1-1",
                "a-2",
                "object1-2",
                "a-3"
            ]
        );
        // Each copy's box, moved by its offset: 5 units wide cells (4 × 1.25), 3 columns.
        let placed: Vec<ObjectBox> = objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let shift = DVec3::from(o.offset);
                ObjectBox {
                    min: boxes[i % 2].min + shift,
                    max: boxes[i % 2].max + shift,
                }
            })
            .collect();
        for (i, a) in placed.iter().enumerate() {
            assert_eq!(a.min.y, boxes[i % 2].min.y, "heights are kept");
            for b in &placed[i + 1..] {
                let apart = a.max.x < b.min.x
                    || b.max.x < a.min.x
                    || a.max.z < b.min.z
                    || b.max.z < a.min.z;
                assert!(apart, "{a:?} {b:?}");
            }
        }
        let center = |b: &ObjectBox| (b.min + b.max) * 0.5;
        assert_eq!(center(&placed[0]).x, -5.0);
        assert_eq!(center(&placed[4]).x, 0.0);
        assert_eq!(center(&placed[4]).z, 0.0);
        // Three cells of 5 units reach 7 units from the centre, inside walls 20 apart.
        assert!(!replicas.walls_removed && replicas.file.world.size == Some(20.0));
        let wide = replicated(&file, &boxes, 40).unwrap();
        assert!(wide.walls_removed);
        assert_eq!(
            (wide.file.world.size, wide.file.world.floor),
            (None, Some(-10.0))
        );
        assert!(replicated(&file, &boxes, 0).is_err());
        assert!(replicated(&file, &boxes, MAX_REPLICAS + 1).is_err());
    }

    #[test]
    fn a_bad_scale_is_named() {
        let object: ObjectSection = toml::from_str("model = \"m\"\nscale = 0.0\n").unwrap();
        let error = Placement::of(&object, &[DVec3::ZERO, DVec3::ONE], "object[3]")
            .unwrap_err()
            .to_string();
        assert!(error.contains("object[3].scale"), "{error}");
    }
}
