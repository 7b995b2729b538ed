//! The camera's frame: the orthonormal axes a view's rays are built from.
//! The render ranks build their rays from exactly this, and the relay
//! builds it too before it forwards a view, so that a view the relay accepts
//! is one every rank can render: a rank that failed on it would end the job.

pub mod projection;

use crate::message::{Camera, View};
use glam::DVec3;

/// Largest magnitude of a camera coordinate, in world units. Far beyond any
/// scene's box, and small enough that squared lengths never overflow and a
/// ray's entry point keeps about 1e-4 of a unit of precision.
pub const MAX_COORDINATE: f64 = 1e12;

/// Below this sine of the angle between `up` and the viewing direction the
/// two count as parallel: the roll is then undefined.
const MIN_UP_SINE: f64 = 1e-9;

/// A view's camera as unit axes and the image's half extents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraFrame {
    pub eye: DVec3,
    /// Unit viewing direction, eye to target.
    pub forward: DVec3,
    /// Unit image axes: `right` points along +x of the image, `up` along -y.
    pub right: DVec3,
    pub up: DVec3,
    /// Half the image's extent along `right` and `up`: at distance 1 for a
    /// pinhole camera, in world units for an orthographic one.
    pub half_width: f64,
    pub half_height: f64,
}

impl CameraFrame {
    /// The frame of `camera` for an image of `width` x `height` (both at
    /// least 1), or why there is none. Every axis it returns is finite and
    /// of unit length, and both half extents are finite and positive.
    pub fn new(camera: &Camera, width: u32, height: u32) -> Result<Self, String> {
        let coordinates = camera.eye.iter().chain(&camera.target).chain(&camera.up);
        if !coordinates.clone().all(|v| v.is_finite()) {
            return Err("camera has a non-finite coordinate".into());
        }
        if coordinates.clone().any(|v| v.abs() > MAX_COORDINATE) {
            return Err(format!(
                "camera has a coordinate beyond {MAX_COORDINATE:e} world units"
            ));
        }
        let eye = DVec3::from_array(camera.eye);
        let sight = DVec3::from_array(camera.target) - eye;
        if sight == DVec3::ZERO {
            return Err("camera eye equals its target: it looks nowhere".into());
        }
        let forward = sight.normalize();
        let up_given = DVec3::from_array(camera.up);
        let right = forward.cross(up_given);
        // Written so that NaN lengths count as parallel too.
        let rolls = right.length() > MIN_UP_SINE * up_given.length();
        if !rolls {
            return Err(
                "camera up vector is zero or parallel to its viewing direction: the roll is undefined"
                    .into(),
            );
        }
        let right = right.normalize();
        let up = right.cross(forward);
        let half_height = match camera.orthographic_height {
            Some(height) => height / 2.0,
            None => (camera.vertical_fov_deg.to_radians() * 0.5).tan(),
        };
        let half_width = half_height * width as f64 / height as f64;
        let frame = Self {
            eye,
            forward,
            right,
            up,
            half_width,
            half_height,
        };
        frame.check()?;
        Ok(frame)
    }

    /// The guarantees of [`CameraFrame::new`], checked on the result rather
    /// than argued from the inputs.
    fn check(&self) -> Result<(), String> {
        let unit = |v: DVec3| v.is_finite() && (v.length() - 1.0).abs() < 1e-9;
        if !(unit(self.forward) && unit(self.right) && unit(self.up)) {
            return Err("camera axes are degenerate (not finite unit vectors)".into());
        }
        let extent_ok = |e: f64| e.is_finite() && e > 0.0;
        if !(extent_ok(self.half_width) && extent_ok(self.half_height)) {
            return Err(format!(
                "camera image extent {} x {} is not finite and positive",
                2.0 * self.half_width,
                2.0 * self.half_height
            ));
        }
        Ok(())
    }
}

impl View {
    /// The frame this view's rays are built from (see [`View::validate`]).
    pub fn camera_frame(&self) -> Result<CameraFrame, String> {
        self.validate_image_and_lens()?;
        CameraFrame::new(&self.camera, self.width, self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> View {
        View {
            camera: Camera {
                eye: [2.0, 1.5, 2.5],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: None,
            },
            width: 64,
            height: 48,
            pixel_format: Default::default(),
        }
    }

    fn refusal(change: impl FnOnce(&mut View)) -> String {
        let mut view = view();
        change(&mut view);
        view.validate()
            .expect_err("a degenerate view must be refused")
    }

    #[test]
    fn every_view_a_rank_cannot_build_a_camera_from_is_refused_by_name() {
        assert!(refusal(|v| v.camera.up = [0.0, 1e-300, 0.0]).contains("up vector"));
        assert!(refusal(|v| v.camera.up = [0.0; 3]).contains("up vector"));
        // `up` along the viewing direction.
        assert!(refusal(|v| v.camera.up = [-1.5, -1.0, -2.0]).contains("parallel"));
        assert!(refusal(|v| v.camera.eye = [1e300, 0.0, 0.0]).contains("beyond"));
        assert!(refusal(|v| v.camera.up = [1e300; 3]).contains("beyond"));
        assert!(refusal(|v| v.camera.target = [f64::NAN; 3]).contains("non-finite"));
        assert!(refusal(|v| v.camera.target = v.camera.eye).contains("nowhere"));
    }

    #[test]
    fn extreme_but_sound_views_give_unit_axes() {
        let mut far = view();
        far.camera.eye = [MAX_COORDINATE, -MAX_COORDINATE, MAX_COORDINATE];
        far.camera.up = [0.0, 1e-6, 0.0];
        let frame = far.camera_frame().unwrap();
        assert!((frame.forward.length() - 1.0).abs() < 1e-15);
        assert!(frame.forward.dot(frame.up).abs() < 1e-12);
        let mut thin = view();
        (thin.width, thin.height) = (16384, 1);
        thin.camera.vertical_fov_deg = 179.999;
        let frame = thin.camera_frame().unwrap();
        assert!(frame.half_width.is_finite() && frame.half_width > frame.half_height);
        // A subnormal extent: every ray alike, but every ray sound.
        let mut tiny = view();
        tiny.camera.orthographic_height = Some(1e-320);
        assert!(tiny.camera_frame().unwrap().half_width > 0.0);
        tiny.camera.orthographic_height = None;
        tiny.camera.vertical_fov_deg = 1e-320;
        assert!(tiny.camera_frame().unwrap().half_height > 0.0);
    }
}
