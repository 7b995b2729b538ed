//! Orbiting the camera about its target, as a left-drag does in ParaView:
//! horizontal motion turns about the camera's up vector, vertical motion
//! about its right vector; the distance to the target never changes.

use glam::{DQuat, DVec3};
use protocol::Camera;

/// Radians per point of drag.
pub const RADIANS_PER_POINT: f64 = 0.01;

pub fn orbit(camera: &Camera, drag_x: f64, drag_y: f64) -> Camera {
    let target = DVec3::from_array(camera.target);
    let offset = DVec3::from_array(camera.eye) - target;
    let up = DVec3::from_array(camera.up).normalize();
    let right = (-offset).cross(up).normalize();
    let turn = DQuat::from_axis_angle(up, -drag_x * RADIANS_PER_POINT)
        * DQuat::from_axis_angle(right, -drag_y * RADIANS_PER_POINT);
    let new_offset = turn * offset;
    let new_up = turn * up;
    Camera {
        eye: (target + new_offset).to_array(),
        up: new_up.to_array(),
        ..*camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbiting_keeps_the_distance_and_turns_the_right_way() {
        let camera = Camera {
            eye: [0.5, 0.5, 3.0],
            target: [0.5; 3],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        };
        let turned = orbit(
            &camera,
            std::f64::consts::FRAC_PI_2 / RADIANS_PER_POINT,
            0.0,
        );
        let offset = DVec3::from_array(turned.eye) - DVec3::splat(0.5);
        assert!((offset.length() - 2.5).abs() < 1e-12);
        // Dragging right moves the eye to the left of the scene (-x).
        assert!(
            (offset - DVec3::new(-2.5, 0.0, 0.0)).length() < 1e-12,
            "{offset:?}"
        );
        let tilted = orbit(&camera, 0.0, 10.0);
        assert!(tilted.eye[1] > 0.5, "dragging down lifts the eye");
        assert_eq!(orbit(&camera, 0.0, 0.0), camera);
    }
}
