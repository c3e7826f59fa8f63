//! A scene of many objects (`[[object]]`): each object's own scene file (the scene's with the
//! object's model, `[lattice]` and `[simulation]` fields), resolved like a one-object scene,
//! then placed in the world with its lattice.
//!
//! Invariants: a placement is a rotation, a uniform scale and a translation, so an object's
//! FFD weights are the same before and after placing (its lattice moves with it); an error
//! about a field an object sets names it as `object[N].field`; what a scene of many objects
//! cannot do yet (meteors, muscles, skeletons, the demo's collision mode) is refused by name.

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
        let position = object.position.map_or(center, DVec3::from);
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
        return Ok(());
    }
    let refuse = |field: String, what: &str| {
        Err(Error::field(
            "scene",
            field,
            format!("{what} in a scene of several [[object]]s is not supported yet"),
        ))
    };
    for (i, event) in file.events.iter().enumerate() {
        if matches!(event, Event::Meteor(_) | Event::Storm(_)) {
            return refuse(
                format!("event[{i}]"),
                "a meteor (whose flight would be each object's own)",
            );
        }
    }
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
    fn a_bad_scale_is_named() {
        let object: ObjectSection = toml::from_str("model = \"m\"\nscale = 0.0\n").unwrap();
        let error = Placement::of(&object, &[DVec3::ZERO, DVec3::ONE], "object[3]")
            .unwrap_err()
            .to_string();
        assert!(error.contains("object[3].scale"), "{error}");
    }
}
