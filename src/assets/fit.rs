//! Putting a model in a scene's place: its bounds, the quarter turns that lay its longest extent
//! along the place's longest (`--fit rotate`), and the uniform scale and move that fit it
//! inside ([`Fit`], [`fit_into_place`]).

use glam::{DMat4, DVec3};

use super::loaded::LoadedModel;
use crate::{Error, Result};

/// The smallest and largest coordinates of `points`, or `None` when there are none.
#[must_use]
pub fn point_bounds(points: &[DVec3]) -> Option<(DVec3, DVec3)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
    )
}

/// Turns every position and normal of `model` by `rotation` about the origin.
fn rotate_model(model: &mut LoadedModel, rotation: glam::DMat3) {
    let turn = |p: [f64; 3]| (rotation * DVec3::from(p)).to_array();
    for p in model
        .scan
        .positions
        .iter_mut()
        .chain(&mut model.scan.normals)
    {
        *p = turn(*p);
    }
    let single = rotation.as_mat3();
    for p in model
        .mesh
        .positions
        .iter_mut()
        .chain(&mut model.mesh.normals)
    {
        *p = single * *p;
    }
    if let Some(gltf) = &mut model.gltf {
        gltf.rotate(rotation);
    }
}

/// How a model was moved into another's place by [`fit_into_place`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The uniform scale applied.
    pub scale: f64,
    /// The translation applied after scaling.
    pub offset: DVec3,
}

/// How `--model` goes into a scene's place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fit {
    /// Scaled and moved, turned nowhere.
    #[default]
    Place,
    /// Turned first (a quarter-turn rotation) so that its longest extent lies along the
    /// place's longest, and its second along the second; then scaled to fit inside the place
    /// on every axis.
    Rotate,
}

impl std::fmt::Display for Fit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Fit::Place => "place",
            Fit::Rotate => "rotate",
        })
    }
}

impl std::str::FromStr for Fit {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "place" => Ok(Fit::Place),
            "rotate" => Ok(Fit::Rotate),
            other => Err(format!("unknown fit `{other}`: use place or rotate")),
        }
    }
}

/// The quarter-turn rotation that lays the extents `from` sorted longest first along the axes
/// of `to` sorted longest first (a proper rotation: the shortest axis's sign keeps it so).
#[must_use]
pub fn axis_rotation(from: DVec3, to: DVec3) -> glam::DMat3 {
    let order = |v: DVec3| {
        let mut axes = [0usize, 1, 2];
        // Longest first; ties keep the axis order, so equal extents are not turned.
        axes.sort_by(|&a, &b| v[b].total_cmp(&v[a]));
        axes
    };
    let (from_order, to_order) = (order(from), order(to));
    let mut columns = [DVec3::ZERO; 3];
    for (f, t) in from_order.iter().zip(&to_order) {
        // The model's axis f becomes the place's axis t.
        columns[*f][*t] = 1.0;
    }
    let mut rotation = glam::DMat3::from_cols(columns[0], columns[1], columns[2]);
    if rotation.determinant() < 0.0 {
        let shortest = from_order[2];
        columns[shortest] = -columns[shortest];
        rotation = glam::DMat3::from_cols(columns[0], columns[1], columns[2]);
    }
    rotation
}

/// Scales `model` uniformly and moves it so that it sits where a model with file positions
/// `place` sat: the same centre across x and z, the same bottom (lowest y), and the same largest
/// extent; with [`Fit::Rotate`] it is first turned by [`axis_rotation`] (normals too) and
/// scaled to fit inside the place on every axis. Normals are unchanged by a uniform positive
/// scale. Both models must have extent (see [`super::load_model_from`]).
pub fn fit_into_place(model: &mut LoadedModel, place: &[DVec3], fit: Fit) -> Result<Placement> {
    if fit == Fit::Rotate
        && let Some(((lo, hi), (place_lo, place_hi))) =
            point_bounds(&model.lattice_points()).zip(point_bounds(place))
    {
        let rotation = axis_rotation(hi - lo, place_hi - place_lo);
        rotate_model(model, rotation);
    }
    let points = model.lattice_points();
    let ((lo, hi), (place_lo, place_hi)) = point_bounds(&points)
        .zip(point_bounds(place))
        .ok_or_else(|| Error::Invalid("a model to fit has no vertices".into()))?;
    let (size, place_size) = ((hi - lo).max_element(), (place_hi - place_lo).max_element());
    if !(size > 0.0 && place_size > 0.0) {
        return Err(Error::Invalid(format!(
            "model `{}` has no extent to fit",
            model.mesh.name
        )));
    }
    let scale = match fit {
        Fit::Place => place_size / size,
        // Turned to the place's axes, it is also made to fit inside the place on every axis.
        Fit::Rotate => {
            let (extent, place_extent) = (hi - lo, place_hi - place_lo);
            (0..3)
                .filter(|&axis| extent[axis] > 0.0)
                .map(|axis| place_extent[axis] / extent[axis])
                .fold(place_size / size, f64::min)
        }
    };
    let anchor = |lo: DVec3, hi: DVec3| DVec3::new((lo.x + hi.x) * 0.5, lo.y, (lo.z + hi.z) * 0.5);
    let offset = anchor(place_lo, place_hi) - anchor(lo, hi) * scale;
    let place_point = |p: DVec3| p * scale + offset;
    for p in &mut model.scan.positions {
        *p = place_point(DVec3::from(*p)).to_array();
    }
    for p in &mut model.mesh.positions {
        *p = place_point(p.as_dvec3()).as_vec3();
    }
    if let Some(gltf) = &mut model.gltf {
        gltf.place(DMat4::from_translation(offset) * DMat4::from_scale(DVec3::splat(scale)));
    }
    Ok(Placement { scale, offset })
}
