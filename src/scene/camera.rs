//! Cameras and the light: view and projection matrices in Vulkan clip conventions.
//!
//! View space is right-handed and Y-up, as in the demo's OpenGL. The projection is glam's
//! Vulkan perspective (depth 0..1, Y flipped into Vulkan's Y-down clip space), so images are
//! upright and triangles counter-clockwise in view space stay front-facing.

use glam::{Mat4, Vec3};

use crate::mesh::Bounds;

/// The demo's vertical field of view, near and far planes (RENDERWORLD.C).
pub const DEMO_FOV_Y_DEGREES: f32 = 60.0;
pub const DEMO_NEAR: f32 = 0.2;
pub const DEMO_FAR: f32 = 2000.0;
/// The demo's view angles: 20 degrees about x (pitch) after 90 degrees about y (yaw).
pub const DEMO_PITCH_DEGREES: f32 = 20.0;
pub const DEMO_YAW_DEGREES: f32 = 90.0;
/// The demo's eye-space light direction before normalisation.
pub const DEMO_LIGHT: Vec3 = Vec3::new(0.0, 0.8, 0.3);

/// A perspective camera: a world-to-view matrix and a frustum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub view: Mat4,
    pub fov_y_degrees: f32,
    pub near: f32,
    pub far: f32,
}

impl Camera {
    /// Lander's camera exactly, in GL call order: translate (0, 4, -15), rotate 0 about z,
    /// 20 about x, 90 about y (points get the y rotation first).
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

    /// The demo camera when it frames `bounds` well (all in view and at least a sixth of its
    /// height), else [`Camera::fit`]. Returns the camera and whether it is the demo's.
    pub fn auto(bounds: &Bounds, aspect: f32) -> (Self, bool) {
        let demo = Self::demo();
        let clip = demo.projection(aspect) * demo.view;
        let mut lo = glam::Vec2::splat(f32::INFINITY);
        let mut hi = glam::Vec2::splat(f32::NEG_INFINITY);
        let mut in_front = true;
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 {
                    bounds.min.x
                } else {
                    bounds.max.x
                },
                if corner & 2 == 0 {
                    bounds.min.y
                } else {
                    bounds.max.y
                },
                if corner & 4 == 0 {
                    bounds.min.z
                } else {
                    bounds.max.z
                },
            );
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
        if inside && (hi.y - lo.y) >= 2.0 / 6.0 {
            (demo, true)
        } else {
            (Self::fit(bounds, aspect), false)
        }
    }

    /// Vulkan perspective projection for an image of width/height `aspect`.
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
    pub fn demo() -> Self {
        Self {
            direction_eye: DEMO_LIGHT.normalize(),
        }
    }

    /// A light towards `direction` (eye space), normalised; `None` for a zero or non-finite one.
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
    fn auto_keeps_the_demo_camera_only_when_it_frames_the_model() {
        let car = Bounds {
            min: Vec3::new(-2.6006, 0.0596, -5.2581),
            max: Vec3::new(2.6185, 4.2871, 5.4434),
        };
        // At rest the demo shows the car's roof above the top edge (it drops into view)...
        assert!(!Camera::auto(&car, 4.0 / 3.0).1);
        // ...and frames it once it has fallen to the floor at y = -7.5.
        let settled = Bounds {
            min: car.min - Vec3::Y * 7.5,
            max: car.max - Vec3::Y * 7.5,
        };
        assert!(Camera::auto(&settled, 4.0 / 3.0).1);
        let cow = Bounds {
            min: Vec3::splat(-0.5),
            max: Vec3::splat(0.5),
        };
        let (camera, is_demo) = Camera::auto(&cow, 4.0 / 3.0);
        assert!(!is_demo);
        let c = camera.projection(4.0 / 3.0) * camera.view * Vec3::ZERO.extend(1.0);
        assert!((c.truncate() / c.w).truncate().length() < 1e-4);
    }
}
