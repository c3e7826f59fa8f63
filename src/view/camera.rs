//! Cameras and the light: view and projection matrices in Vulkan clip conventions.
//!
//! View space is right-handed and Y-up, as in the demo's OpenGL. The projection is glam's
//! Vulkan perspective (depth 0..1, Y flipped into Vulkan's Y-down clip space), so images are
//! upright and triangles counter-clockwise in view space stay front-facing.

use glam::{Mat4, Vec3};

use crate::mesh::Bounds;

/// The demo's vertical field of view, near and far planes (RENDERWORLD.C).
pub const DEMO_FOV_Y_DEGREES: f32 = 60.0;
/// The demo's near plane.
pub const DEMO_NEAR: f32 = 0.2;
/// The demo's far plane.
pub const DEMO_FAR: f32 = 2000.0;
/// The demo's view angles: 20 degrees about x (pitch) after 90 degrees about y (yaw).
pub const DEMO_PITCH_DEGREES: f32 = 20.0;
/// The demo's yaw (after the pitch in matrix order).
pub const DEMO_YAW_DEGREES: f32 = 90.0;
/// How far above the horizon the default three-quarter view looks down from.
pub const THREE_QUARTER_ELEVATION_DEGREES: f32 = 30.0;
/// The share of the frame a three-quarter view fills, across or high.
pub const THREE_QUARTER_FILL: f32 = 0.9;
/// The share of the frame (across or high) a model must fill for `auto` to keep the demo camera.
pub const DEMO_FILL: f32 = 0.5;
/// The demo's eye-space light direction before normalisation.
pub const DEMO_LIGHT: Vec3 = Vec3::new(0.0, 0.8, 0.3);

/// A perspective camera: a world-to-view matrix and a frustum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// World to view space.
    pub view: Mat4,
    /// Vertical field of view in degrees.
    pub fov_y_degrees: f32,
    /// Near plane distance.
    pub near: f32,
    /// Far plane distance.
    pub far: f32,
}

impl Camera {
    /// Lander's camera exactly, in GL call order: translate (0, 4, -15), rotate 0 about z,
    /// 20 about x, 90 about y (points get the y rotation first).
    #[must_use]
    pub fn demo() -> Self {
        let view = Mat4::from_translation(Vec3::new(0.0, 4.0, -15.0))
            * Mat4::from_rotation_z(0.0)
            * Mat4::from_rotation_x(DEMO_PITCH_DEGREES.to_radians())
            * Mat4::from_rotation_y(DEMO_YAW_DEGREES.to_radians());
        Self {
            view,
            fov_y_degrees: DEMO_FOV_Y_DEGREES,
            near: DEMO_NEAR,
            far: DEMO_FAR,
        }
    }

    /// A camera at `eye` looking at `target`.
    #[must_use]
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, fov_y_degrees: f32) -> Self {
        let view = glam::camera::rh::view::look_at_mat4(eye, target, up);
        let distance = (target - eye).length().max(1e-6);
        Self {
            view,
            fov_y_degrees,
            near: (distance * 0.01).max(1e-4),
            far: distance * 100.0 + 1.0,
        }
    }

    /// The demo's view direction, moved so that `bounds` fill the view at `aspect`.
    #[must_use]
    pub fn fit(bounds: &Bounds, aspect: f32) -> Self {
        let fov_y = DEMO_FOV_Y_DEGREES.to_radians();
        let fov_x = 2.0 * ((fov_y * 0.5).tan() * aspect).atan();
        let radius = (bounds.diagonal() * 0.5).max(1e-6);
        // Distance at which the bounding sphere touches the narrower side of the frustum,
        // with a 10% margin.
        let half_angle = (fov_y.min(fov_x)) * 0.5;
        let distance = radius / half_angle.sin() * 1.1;
        let view = Mat4::from_translation(Vec3::new(0.0, 0.0, -distance))
            * Mat4::from_rotation_x(DEMO_PITCH_DEGREES.to_radians())
            * Mat4::from_rotation_y(DEMO_YAW_DEGREES.to_radians())
            * Mat4::from_translation(-bounds.center());
        Self {
            view,
            fov_y_degrees: DEMO_FOV_Y_DEGREES,
            near: (distance - radius * 1.5).max(distance * 0.01),
            far: distance + radius * 1.5,
        }
    }

    /// The axis along which `bounds` are flat (thinner than 1/1000 of their diagonal), if this
    /// camera sees them edge-on from there (its view direction within 3 degrees of the flat
    /// plane): a sheet that draws as nothing.
    #[must_use]
    pub fn sees_edge_on(&self, bounds: &Bounds) -> Option<usize> {
        let extent = bounds.max - bounds.min;
        let diagonal = extent.length();
        // The view direction in world space: the view matrix's third row, negated.
        let forward = -Vec3::new(self.view.x_axis.z, self.view.y_axis.z, self.view.z_axis.z);
        (0..3).find(|&axis| {
            extent[axis] < 1e-3 * diagonal && forward.normalize_or_zero()[axis].abs() < 0.05
        })
    }

    /// This camera turned nowhere, moved along its view axis and across it so that `bounds`
    /// fill the frame at `aspect` as [`Camera::fit`] fills it (the bounding sphere touches the
    /// narrower side with a 10% margin), centred. What the window's `Home` does.
    #[must_use]
    pub fn framing(&self, bounds: &Bounds, aspect: f32) -> Self {
        let fov_y = self.fov_y_degrees.to_radians();
        let fov_x = 2.0 * ((fov_y * 0.5).tan() * aspect).atan();
        let radius = (bounds.diagonal() * 0.5).max(1e-6);
        let distance = radius / (fov_y.min(fov_x) * 0.5).sin() * 1.1;
        // Keep the rotation; put the centre on the view axis, `distance` ahead.
        let rotation = Mat4::from_mat3(glam::Mat3::from_mat4(self.view));
        let centre = rotation.transform_point3(bounds.center());
        let view = Mat4::from_translation(Vec3::new(0.0, 0.0, -distance) - centre) * rotation;
        Self {
            view,
            fov_y_degrees: self.fov_y_degrees,
            near: (distance - radius * 1.5).max(distance * 0.01),
            far: distance + radius * 1.5,
        }
    }

    /// A three-quarter view from above (from the +x, +y, +z side, 45 degrees round and
    /// [`THREE_QUARTER_ELEVATION_DEGREES`] up), placed so that `points` fill
    /// [`THREE_QUARTER_FILL`] of the frame at `aspect` in the direction they fill most, centred.
    /// No flat model is edge-on from there, whichever axis it is flat along.
    pub fn three_quarter(points: &[Vec3], aspect: f32) -> Self {
        let (azimuth, elevation) = (
            45f32.to_radians(),
            THREE_QUARTER_ELEVATION_DEGREES.to_radians(),
        );
        let towards_eye = Vec3::new(
            azimuth.sin() * elevation.cos(),
            elevation.sin(),
            azimuth.cos() * elevation.cos(),
        );
        let bounds = Bounds::of(points.iter().copied()).unwrap_or(Bounds {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
        });
        let center = bounds.center();
        // The rotation alone (look_at's translation would move the eye a unit further out).
        let rotation = Mat4::from_mat3(glam::Mat3::from_mat4(
            glam::camera::rh::view::look_at_mat4(towards_eye, Vec3::ZERO, Vec3::Y),
        ));
        let rotated: Vec<Vec3> = points
            .iter()
            .map(|&p| rotation.transform_vector3(p - center))
            .collect();
        let tan = glam::Vec2::new(aspect, 1.0)
            * ((DEMO_FOV_Y_DEGREES.to_radians() * 0.5).tan() * THREE_QUARTER_FILL);
        let radius = (bounds.diagonal() * 0.5).max(1e-6);
        // In the rotated frame the eye sits at (o, d) looking down -z, and a point (q, z) is in
        // view along an axis with half-angle tangent t when |q - o| <= t (d - z). For all points
        // at once that needs max(q + t z) - min(q - t z) <= 2 t d: the least d that frames them
        // on each axis, then on each axis the o that centres the outermost points.
        let axis = |k: usize, t: f32| {
            let (plus, minus) = rotated.iter().fold(
                (f32::NEG_INFINITY, f32::NEG_INFINITY),
                |(plus, minus), q| (plus.max(q[k] + t * q.z), minus.max(t * q.z - q[k])),
            );
            (plus + minus) / (2.0 * t)
        };
        let front = rotated
            .iter()
            .map(|q| q.z)
            .fold(f32::NEG_INFINITY, f32::max);
        let distance = axis(0, tan.x)
            .max(axis(1, tan.y))
            .max(front + radius * 1e-3);
        // The outermost points' frame coordinates sum to zero at the centred o; the sum falls
        // as o grows, so bisect for it within the o that keep every point in view.
        let centre = |k: usize, t: f32| {
            let (mut low, mut high) =
                rotated
                    .iter()
                    .fold((f32::NEG_INFINITY, f32::INFINITY), |(low, high), q| {
                        let reach = t * (distance - q.z);
                        (low.max(q[k] - reach), high.min(q[k] + reach))
                    });
            for _ in 0..24 {
                let o = (low + high) * 0.5;
                let (lo, hi) =
                    rotated
                        .iter()
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), q| {
                            let ndc = (q[k] - o) / (t * (distance - q.z));
                            (lo.min(ndc), hi.max(ndc))
                        });
                if lo + hi > 0.0 {
                    low = o;
                } else {
                    high = o;
                }
            }
            (low + high) * 0.5
        };
        let offset = glam::Vec2::new(centre(0, tan.x), centre(1, tan.y));
        let nearest = rotated
            .iter()
            .map(|q| distance - q.z)
            .fold(f32::INFINITY, f32::min);
        let view = Mat4::from_translation(-offset.extend(distance))
            * rotation
            * Mat4::from_translation(-center);
        Self {
            view,
            fov_y_degrees: DEMO_FOV_Y_DEGREES,
            near: (nearest * 0.5).max(distance * 1e-3),
            far: distance + radius * 2.0,
        }
    }

    /// The demo camera when it frames `points` well (all in view, filling at least
    /// [`DEMO_FILL`] of the frame one way and a sixth the other, so a flat model is not seen
    /// edge-on), else [`Camera::three_quarter`]. Returns the camera and whether it is the demo's.
    #[must_use]
    pub fn auto(points: &[Vec3], aspect: f32) -> (Self, bool) {
        let demo = Self::demo();
        let clip = demo.projection(aspect) * demo.view;
        let mut lo = glam::Vec2::splat(f32::INFINITY);
        let mut hi = glam::Vec2::splat(f32::NEG_INFINITY);
        let mut in_front = true;
        for p in points {
            let c = clip * p.extend(1.0);
            if c.w <= demo.near {
                in_front = false;
                break;
            }
            let ndc = c.truncate().truncate() / c.w;
            lo = lo.min(ndc);
            hi = hi.max(ndc);
        }
        let inside =
            in_front && lo.cmpge(glam::Vec2::splat(-1.0)).all() && hi.cmple(glam::Vec2::ONE).all();
        let size = hi - lo;
        if inside && size.max_element() >= 2.0 * DEMO_FILL && size.min_element() >= 2.0 / 6.0 {
            (demo, true)
        } else {
            (Self::three_quarter(points, aspect), false)
        }
    }

    /// Vulkan perspective projection for an image of width/height `aspect`.
    #[must_use]
    pub fn projection(&self, aspect: f32) -> Mat4 {
        glam::camera::rh::proj::vulkan::perspective(
            self.fov_y_degrees.to_radians(),
            aspect,
            self.near,
            self.far,
        )
    }
}

/// A directional light given in eye space, as the demo's is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit direction towards the light, in eye space.
    pub direction_eye: Vec3,
}

impl Light {
    /// The demo's light: (0, 0.8, 0.3) normalised.
    #[must_use]
    pub fn demo() -> Self {
        Self {
            direction_eye: DEMO_LIGHT.normalize(),
        }
    }

    /// A light towards `direction` (eye space), normalised; `None` for a zero or non-finite one.
    #[must_use]
    pub fn new(direction: Vec3) -> Option<Self> {
        let direction_eye = direction.try_normalize()?;
        Some(Self { direction_eye })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_camera_sees_the_lander_car_upper_centre() {
        let camera = Camera::demo();
        let clip =
            camera.projection(626.0 / 428.0) * camera.view * Vec3::new(0.0, 2.0, 0.0).extend(1.0);
        let ndc = clip.truncate() / clip.w;
        // Vulkan clip y points down: the car centre sits in the upper half of the image.
        assert!(ndc.x.abs() < 1e-4, "{ndc}");
        assert!(ndc.y < -0.5 && ndc.y > -0.9, "{ndc}");
        assert!(ndc.z > 0.0 && ndc.z < 1.0);
    }

    #[test]
    fn a_flat_model_is_seen_edge_on_only_from_within_its_plane() {
        let sheet = |axis: usize| {
            let mut max = Vec3::ONE;
            max[axis] = 0.0;
            Bounds {
                min: -Vec3::ONE.with_y(if axis == 1 { 0.0 } else { -1.0 }),
                max,
            }
        };
        let xy = Bounds {
            min: Vec3::new(-1.0, -1.0, 0.0),
            max: Vec3::new(1.0, 1.0, 0.0),
        };
        // The demo's direction looks along x: a sheet in the xy plane is edge-on, in yz not.
        let fit = Camera::fit(&xy, 4.0 / 3.0);
        assert_eq!(fit.sees_edge_on(&xy), Some(2));
        let yz = sheet(0);
        assert_eq!(Camera::fit(&yz, 4.0 / 3.0).sees_edge_on(&yz), None);
        // The three-quarter view sees every sheet.
        for axis in 0..3 {
            let b = sheet(axis);
            let camera = Camera::three_quarter(&b.corners(), 4.0 / 3.0);
            assert_eq!(camera.sees_edge_on(&b), None, "axis {axis}");
        }
    }

    #[test]
    fn framing_keeps_the_direction_and_puts_the_whole_box_in_view() {
        // The demo camera with the car half off the top of its frame (at rest, before it
        // drops), framed: the same rotation, the centre in the middle, every corner inside.
        let car = Bounds {
            min: Vec3::new(-2.6006, 0.0596, -5.2581),
            max: Vec3::new(2.6185, 4.2871, 5.4434),
        };
        let aspect = 626.0 / 428.0;
        let demo = Camera::demo();
        let framed = demo.framing(&car, aspect);
        let rotation = |c: &Camera| glam::Mat3::from_mat4(c.view);
        assert!(rotation(&framed).abs_diff_eq(rotation(&demo), 1e-6));
        assert_eq!(framed.fov_y_degrees, demo.fov_y_degrees);
        let ndc = |p: Vec3| {
            let clip = framed.projection(aspect) * framed.view * p.extend(1.0);
            clip.truncate() / clip.w
        };
        let centre = ndc(car.center());
        assert!(centre.x.abs() < 1e-4 && centre.y.abs() < 1e-4, "{centre}");
        for corner in car.corners() {
            let p = ndc(corner);
            assert!(p.x.abs() < 1.0 && p.y.abs() < 1.0, "{corner} at {p}");
            assert!(p.z > 0.0 && p.z < 1.0, "{corner} at {p}");
        }
    }

    #[test]
    fn auto_keeps_the_demo_camera_only_when_it_frames_the_model() {
        let car = Bounds {
            min: Vec3::new(-2.6006, 0.0596, -5.2581),
            max: Vec3::new(2.6185, 4.2871, 5.4434),
        };
        // At rest the demo shows the car's roof above the top edge (it drops into view)...
        assert!(!Camera::auto(&car.corners(), 4.0 / 3.0).1);
        // ...and frames it once it has fallen to the floor at y = -7.5.
        let settled = Bounds {
            min: car.min - Vec3::Y * 7.5,
            max: car.max - Vec3::Y * 7.5,
        };
        assert!(Camera::auto(&settled.corners(), 4.0 / 3.0).1);
        let cow = Bounds {
            min: Vec3::splat(-0.5),
            max: Vec3::splat(0.5),
        };
        let (camera, is_demo) = Camera::auto(&cow.corners(), 4.0 / 3.0);
        assert!(!is_demo);
        let (lo, hi) = projected_extent(&camera, &cow, 4.0 / 3.0);
        assert!((lo + hi).abs().max_element() < 0.02, "centred: {lo} {hi}");
    }

    /// The NDC extent of `bounds`' corners through `camera`, all of them in front of it.
    fn projected_extent(camera: &Camera, bounds: &Bounds, aspect: f32) -> (glam::Vec2, glam::Vec2) {
        let clip = camera.projection(aspect) * camera.view;
        let mut lo = glam::Vec2::splat(f32::INFINITY);
        let mut hi = glam::Vec2::splat(f32::NEG_INFINITY);
        for p in bounds.corners() {
            let c = clip * p.extend(1.0);
            assert!(c.w > camera.near, "corner {p} behind the near plane");
            let ndc = c.truncate() / c.w;
            assert!(
                (0.0..=1.0).contains(&ndc.z),
                "corner {p} outside the depth range"
            );
            lo = lo.min(ndc.truncate());
            hi = hi.max(ndc.truncate());
        }
        (lo, hi)
    }

    #[test]
    fn the_three_quarter_view_frames_flat_and_long_models_on_every_axis() {
        for aspect in [4.0 / 3.0, 0.5, 2.5] {
            for axis in 0..3 {
                let mut flat = Bounds {
                    min: Vec3::new(-3.0, 10.0, -1.0),
                    max: Vec3::new(5.0, 14.0, 3.0),
                };
                flat.max[axis] = flat.min[axis];
                let mut long = Bounds {
                    min: Vec3::splat(-0.1),
                    max: Vec3::splat(0.1),
                };
                long.max[axis] = 40.0;
                for (bounds, is_flat) in [(flat, true), (long, false)] {
                    let (camera, is_demo) = Camera::auto(&bounds.corners(), aspect);
                    assert!(!is_demo);
                    let (lo, hi) = projected_extent(&camera, &bounds, aspect);
                    assert!(
                        lo.cmpge(glam::Vec2::splat(-1.0)).all() && hi.cmple(glam::Vec2::ONE).all(),
                        "{bounds:?} at {aspect}: {lo} {hi}"
                    );
                    // Most of the frame: one direction filled to at least 80%, and a flat
                    // model not edge-on (at least a tenth of the frame the other way).
                    let size = hi - lo;
                    assert!(size.max_element() >= 1.7, "{bounds:?} at {aspect}: {size}");
                    assert!((lo + hi).abs().max_element() < 0.02, "centred: {lo} {hi}");
                    assert!(
                        !is_flat || size.min_element() >= 0.2,
                        "{bounds:?} at {aspect}: {size}"
                    );
                }
            }
        }
    }
}
