//! The pinhole camera. Pixel (0, 0) is the top-left corner of the image; the
//! ray of pixel (x, y) passes through its centre (x + 1/2, y + 1/2); the ray
//! direction has unit length, so the ray parameter is world distance.

use glam::DVec3;
use protocol::View;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub direction: DVec3,
}

impl Ray {
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + t * self.direction
    }

    /// The parameter interval inside the unit cube `[0, 1]^3`, if the ray
    /// meets it ahead of the origin (slab method; an origin inside the cube
    /// clips at t = 0).
    pub fn clip_to_unit_cube(&self) -> Option<(f64, f64)> {
        let (mut enter, mut leave) = (0.0f64, f64::INFINITY);
        for j in 0..3 {
            let (o, d) = (self.origin[j], self.direction[j]);
            if d == 0.0 {
                if !(0.0..=1.0).contains(&o) {
                    return None;
                }
                continue;
            }
            let (a, b) = ((0.0 - o) / d, (1.0 - o) / d);
            enter = enter.max(a.min(b));
            leave = leave.min(a.max(b));
        }
        (enter < leave).then_some((enter, leave))
    }
}

/// A camera ready to make rays for one image size.
#[derive(Clone, Copy, Debug)]
pub struct PinholeCamera {
    eye: DVec3,
    forward: DVec3,
    /// Image-plane axes at distance 1, scaled to half the image extent.
    right: DVec3,
    up: DVec3,
    width: f64,
    height: f64,
}

impl PinholeCamera {
    pub fn new(view: &View) -> Result<Self, String> {
        view.validate()?;
        let c = &view.camera;
        let eye = DVec3::from_array(c.eye);
        let forward = (DVec3::from_array(c.target) - eye).normalize();
        let right = forward.cross(DVec3::from_array(c.up));
        if right.length() < 1e-12 {
            return Err("camera up vector is parallel to its viewing direction".into());
        }
        let right = right.normalize();
        let up = right.cross(forward);
        let half_height = (c.vertical_fov_deg.to_radians() * 0.5).tan();
        let half_width = half_height * view.width as f64 / view.height as f64;
        Ok(Self {
            eye,
            forward,
            right: right * half_width,
            up: up * half_height,
            width: view.width as f64,
            height: view.height as f64,
        })
    }

    pub fn ray(&self, x: u32, y: u32) -> Ray {
        let u = 2.0 * (x as f64 + 0.5) / self.width - 1.0;
        let v = 1.0 - 2.0 * (y as f64 + 0.5) / self.height;
        Ray {
            origin: self.eye,
            direction: (self.forward + u * self.right + v * self.up).normalize(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::Camera;

    fn view(eye: [f64; 3]) -> View {
        View {
            camera: Camera {
                eye,
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
            },
            width: 5,
            height: 3,
        }
    }

    #[test]
    fn centre_pixel_looks_at_the_target_and_top_left_is_up_left() {
        let camera = PinholeCamera::new(&view([0.5, 0.5, 3.0])).unwrap();
        let centre = camera.ray(2, 1);
        assert!((centre.direction - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-15);
        let corner = camera.ray(0, 0).direction;
        assert!(corner.x < 0.0 && corner.y > 0.0);
        assert!((camera.ray(4, 2).direction.length() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn clipping_handles_axis_aligned_grazing_missing_and_inside_rays() {
        let axis = Ray {
            origin: DVec3::new(0.5, 0.5, 3.0),
            direction: DVec3::new(0.0, 0.0, -1.0),
        };
        assert_eq!(axis.clip_to_unit_cube(), Some((2.0, 3.0)));
        let on_face = Ray {
            origin: DVec3::new(1.0, 0.5, 3.0),
            direction: DVec3::new(0.0, 0.0, -1.0),
        };
        assert_eq!(on_face.clip_to_unit_cube(), Some((2.0, 3.0)));
        let miss = Ray {
            origin: DVec3::new(1.5, 0.5, 3.0),
            direction: DVec3::new(0.0, 0.0, -1.0),
        };
        assert_eq!(miss.clip_to_unit_cube(), None);
        let behind = Ray {
            origin: DVec3::new(0.5, 0.5, 3.0),
            direction: DVec3::new(0.0, 0.0, 1.0),
        };
        assert_eq!(behind.clip_to_unit_cube(), None);
        let inside = Ray {
            origin: DVec3::splat(0.5),
            direction: DVec3::X,
        };
        assert_eq!(inside.clip_to_unit_cube(), Some((0.0, 0.5)));
        let corner = Ray {
            origin: DVec3::new(-1.0, -1.0, 0.5),
            direction: DVec3::new(1.0, 1.0, 0.0).normalize(),
        };
        let (a, b) = corner.clip_to_unit_cube().unwrap();
        assert!((a - 2f64.sqrt()).abs() < 1e-15 && (b - 2.0 * 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        assert!(PinholeCamera::new(&view([0.5; 3])).is_err());
        let mut up_parallel = view([0.5, 3.0, 0.5]);
        up_parallel.camera.up = [0.0, 1.0, 0.0];
        assert!(PinholeCamera::new(&up_parallel)
            .unwrap_err()
            .contains("parallel"));
    }
}
