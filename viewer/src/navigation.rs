//! Camera navigation as in ParaView and VTK: left-drag orbits about the
//! focal point (the camera's target), the wheel and right-drag dolly toward
//! it, middle- or shift-drag pans, and presets look along an axis. Each is
//! a pure function of the camera, so tests check the geometry directly.

use glam::{DQuat, DVec3};
use protocol::Camera;

/// Radians per point of drag.
pub const RADIANS_PER_POINT: f64 = 0.01;

/// Orbit: horizontal motion turns about the camera's up vector, vertical
/// motion about its right vector; the distance to the target never changes.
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

/// Dolly by `factor` (below 1: closer): the eye moves along its line to the
/// target, or an orthographic view's height scales. The eye never reaches
/// the target: the factor is clamped to a positive range.
pub fn zoom(camera: &Camera, factor: f64) -> Camera {
    let factor = factor.clamp(1e-3, 1e3);
    if let Some(height) = camera.orthographic_height {
        return Camera {
            orthographic_height: Some(height * factor),
            ..*camera
        };
    }
    let target = DVec3::from_array(camera.target);
    let offset = DVec3::from_array(camera.eye) - target;
    Camera {
        eye: (target + offset * factor).to_array(),
        ..*camera
    }
}

/// The dolly factor of a right-drag (`drag_y` points, down zooms in, as
/// in ParaView).
pub fn zoom_factor(points: f64) -> f64 {
    (-points * ZOOM_PER_POINT).exp()
}

/// Dolly rate of a drag: a factor of e per this many points.
pub const ZOOM_PER_POINT: f64 = 0.005;

/// The points egui reports for one notch of a mouse wheel: winit gives a
/// notch as one line, and egui's `InputOptions::line_scroll_speed` (40 on
/// native) turns a line into points; egui's smooth scrolling spreads them
/// over a few frames, which sum to the same.
pub const POINTS_PER_NOTCH: f64 = 40.0;

/// What one wheel notch toward the scene leaves of the distance to the
/// target: a step of 12 %, as ParaView's moderate wheel dolly (three
/// notches keep about two thirds of the distance, not a dive into the box).
pub const WHEEL_ZOOM_PER_NOTCH: f64 = 0.88;

/// The dolly factor of a wheel turn of `scroll` points (up, positive,
/// zooms in): [`WHEEL_ZOOM_PER_NOTCH`] per [`POINTS_PER_NOTCH`], in any
/// number of pieces (a trackpad's or smooth scrolling's small deltas
/// compose to the same factor).
pub fn wheel_zoom_factor(scroll: f64) -> f64 {
    WHEEL_ZOOM_PER_NOTCH.powf(scroll / POINTS_PER_NOTCH)
}

/// Pan: eye and target move together in the view plane so that the scene
/// follows the pointer; `viewport_height` is the image's height in points,
/// which a drag's points are measured against.
pub fn pan(camera: &Camera, drag_x: f64, drag_y: f64, viewport_height: f64) -> Camera {
    let target = DVec3::from_array(camera.target);
    let eye = DVec3::from_array(camera.eye);
    let offset = eye - target;
    let up = DVec3::from_array(camera.up).normalize();
    let right = (-offset).cross(up).normalize();
    let true_up = right.cross(-offset).normalize();
    // World units per point at the target's depth.
    let visible_height = match camera.orthographic_height {
        Some(height) => height,
        None => 2.0 * offset.length() * (camera.vertical_fov_deg.to_radians() / 2.0).tan(),
    };
    let per_point = visible_height / viewport_height.max(1.0);
    let shift = (-right * drag_x + true_up * drag_y) * per_point;
    Camera {
        eye: (eye + shift).to_array(),
        target: (target + shift).to_array(),
        ..*camera
    }
}

/// The axis presets of ParaView's toolbar: look along +X, -X, ... at the
/// target, from the current distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    PlusX,
    MinusX,
    PlusY,
    MinusY,
    PlusZ,
    MinusZ,
}

impl Axis {
    pub const ALL: [Axis; 6] = [
        Axis::PlusX,
        Axis::MinusX,
        Axis::PlusY,
        Axis::MinusY,
        Axis::PlusZ,
        Axis::MinusZ,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Axis::PlusX => "+X",
            Axis::MinusX => "-X",
            Axis::PlusY => "+Y",
            Axis::MinusY => "-Y",
            Axis::PlusZ => "+Z",
            Axis::MinusZ => "-Z",
        }
    }

    /// The viewing direction and the up vector (+Y, or +Z when looking
    /// along Y), as in ParaView.
    fn frame(self) -> (DVec3, DVec3) {
        match self {
            Axis::PlusX => (DVec3::X, DVec3::Y),
            Axis::MinusX => (-DVec3::X, DVec3::Y),
            Axis::PlusY => (DVec3::Y, DVec3::Z),
            Axis::MinusY => (-DVec3::Y, DVec3::Z),
            Axis::PlusZ => (DVec3::Z, DVec3::Y),
            Axis::MinusZ => (-DVec3::Z, DVec3::Y),
        }
    }
}

/// The camera looking along `axis` at its target.
pub fn look_along(camera: &Camera, axis: Axis) -> Camera {
    let target = DVec3::from_array(camera.target);
    let distance = (DVec3::from_array(camera.eye) - target).length();
    let (direction, up) = axis.frame();
    Camera {
        eye: (target - direction * distance).to_array(),
        up: up.to_array(),
        ..*camera
    }
}

/// A camera on the +z axis looking at the unit cube's centre, for tests.
#[cfg(test)]
pub(crate) fn test_camera() -> Camera {
    Camera {
        eye: [0.5, 0.5, 3.0],
        target: [0.5; 3],
        up: [0.0, 1.0, 0.0],
        vertical_fov_deg: 30.0,
        orthographic_height: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbiting_keeps_the_distance_and_turns_the_right_way() {
        let camera = camera();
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

    use super::test_camera as camera;

    #[test]
    fn zoom_moves_the_eye_along_its_line_and_scales_orthographic_views() {
        let closer = zoom(&camera(), 0.5);
        assert_eq!(closer.eye, [0.5, 0.5, 1.75]);
        assert_eq!(closer.target, camera().target);
        assert!(zoom_factor(100.0) < 1.0, "wheel up zooms in");
        assert!((zoom_factor(100.0) * zoom_factor(-100.0) - 1.0).abs() < 1e-15);
        let ortho = Camera {
            orthographic_height: Some(2.0),
            ..camera()
        };
        assert_eq!(zoom(&ortho, 0.25).orthographic_height, Some(0.5));
        assert_eq!(zoom(&ortho, 0.25).eye, ortho.eye);
        // The eye never reaches or passes the target.
        let extreme = zoom(&camera(), 0.0);
        assert!(extreme.eye[2] > 0.5);
    }

    #[test]
    fn three_wheel_notches_keep_two_thirds_of_the_distance() {
        let distance =
            |c: &Camera| (DVec3::from_array(c.eye) - DVec3::from_array(c.target)).length();
        // One notch, as egui reports it, is one step of 12 %.
        let one = zoom(&camera(), wheel_zoom_factor(POINTS_PER_NOTCH));
        assert!((distance(&one) / 2.5 - 0.88).abs() < 1e-12);
        // Three notches, each spread by smooth scrolling over frames of a
        // few points, keep 0.88^3 = 68 % of the distance.
        let mut view = camera();
        for _notch in 0..3 {
            for piece in [13.0, 17.0, 6.5, 3.5] {
                view = zoom(&view, wheel_zoom_factor(piece));
            }
        }
        let kept = distance(&view) / 2.5;
        assert!((kept - 0.88f64.powi(3)).abs() < 1e-12, "{kept}");
        assert!(kept > 0.6, "three notches stay well outside the target");
        // Scrolling back restores the distance; down zooms out.
        for _notch in 0..3 {
            view = zoom(&view, wheel_zoom_factor(-POINTS_PER_NOTCH));
        }
        assert!((distance(&view) - 2.5).abs() < 1e-12);
        assert!(wheel_zoom_factor(-POINTS_PER_NOTCH) > 1.0);
    }

    #[test]
    fn panning_a_full_viewport_height_shifts_by_the_visible_height() {
        let height = 2.0 * 2.5 * (15f64.to_radians()).tan();
        let panned = pan(&camera(), 0.0, 400.0, 400.0);
        assert!(
            (panned.eye[1] - (0.5 + height)).abs() < 1e-12,
            "{:?}",
            panned.eye
        );
        assert!((panned.target[1] - (0.5 + height)).abs() < 1e-12);
        // Dragging right moves the camera left, so the scene follows.
        let right = pan(&camera(), 100.0, 0.0, 400.0);
        assert!(right.eye[0] < 0.5 && right.target[0] < 0.5);
        assert_eq!(right.eye[2], 3.0);
    }

    #[test]
    fn presets_look_along_each_axis_from_the_same_distance() {
        for axis in Axis::ALL {
            let view = look_along(&camera(), axis);
            let offset = DVec3::from_array(view.target) - DVec3::from_array(view.eye);
            let (direction, up) = axis.frame();
            assert!((offset.length() - 2.5).abs() < 1e-12);
            assert!(
                (offset.normalize() - direction).length() < 1e-12,
                "{axis:?}"
            );
            assert!(offset.dot(DVec3::from_array(view.up)).abs() < 1e-12);
            assert_eq!(DVec3::from_array(view.up), up);
        }
    }
}
