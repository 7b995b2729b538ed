//! The inverse of the ray mapping: where a world point appears in a view's
//! image. The renderer's ray of the image position `(px, py)` (pixels,
//! continuous; pixel `(x, y)`'s centre is `(x + 1/2, y + 1/2)`) is built
//! from the [`CameraFrame`] as `u = 2 px / width - 1`, `v = 1 - 2 py /
//! height`, `across = u half_width right + v half_height up`: a pinhole
//! ray leaves the eye along `forward + across`, an orthographic one leaves
//! `eye + across` along `forward`. Solving that for `(px, py)` is all this
//! does, so what the viewer draws over a frame lies on the frame's rays.

use super::CameraFrame;
use crate::message::View;
use glam::{DVec2, DVec3};

/// A view's mapping from the world to its image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    pub frame: CameraFrame,
    pub orthographic: bool,
    pub width: f64,
    pub height: f64,
}

impl Projection {
    /// The projection of `view`, from the very frame its rays are built
    /// from, or why the view has none.
    pub fn new(view: &View) -> Result<Self, String> {
        Ok(Self {
            frame: view.camera_frame()?,
            orthographic: view.camera.orthographic_height.is_some(),
            width: view.width as f64,
            height: view.height as f64,
        })
    }

    /// `point` in camera coordinates: along `right` and `up` and ahead
    /// along `forward`, from the eye, in world units.
    pub fn to_camera(&self, point: DVec3) -> DVec3 {
        let d = point - self.frame.eye;
        let f = &self.frame;
        DVec3::new(d.dot(f.right), d.dot(f.up), d.dot(f.forward))
    }

    /// The image position of a point at camera coordinates `c`, or `None`
    /// where no ray reaches it: at or behind the eye for a pinhole camera
    /// (`c.z <= 0`), behind the eye's plane for an orthographic one.
    pub fn to_image(&self, c: DVec3) -> Option<DVec2> {
        let f = &self.frame;
        let (u, v) = match self.orthographic {
            true if c.z >= 0.0 => (c.x / f.half_width, c.y / f.half_height),
            false if c.z > 0.0 => (c.x / (c.z * f.half_width), c.y / (c.z * f.half_height)),
            _ => return None,
        };
        let image = DVec2::new((u + 1.0) * self.width / 2.0, (1.0 - v) * self.height / 2.0);
        image.is_finite().then_some(image)
    }

    /// The image position of a world point (see [`Projection::to_image`]).
    pub fn project(&self, point: DVec3) -> Option<DVec2> {
        self.to_image(self.to_camera(point))
    }
}
