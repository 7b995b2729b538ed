//! The camera and the world. Pixel (0, 0) is the top-left corner of the
//! image; the ray of pixel (x, y) passes through its centre
//! (x + 1/2, y + 1/2); the ray direction has unit length in world units, so
//! the ray parameter is world distance. A pinhole camera's rays start at the
//! eye; an orthographic camera's are parallel to the viewing direction and
//! start on the plane through the eye (what is behind that plane is not
//! seen). The dataset's unit cube occupies the scene's [`WorldBox`].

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

/// The axis-aligned box in world coordinates that the dataset's unit cube
/// maps to (default: the unit cube itself). World lengths are what X-ray
/// integrals, sample steps and densities are measured in.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for WorldBox {
    fn default() -> Self {
        Self {
            min: [0.0; 3],
            max: [1.0; 3],
        }
    }
}

impl WorldBox {
    fn size(&self) -> DVec3 {
        DVec3::from_array(self.max) - DVec3::from_array(self.min)
    }

    /// A world ray in the grid's unit-cube coordinates, with the same
    /// parameter (world distance): `x_grid(s) = (x_world(s) - min) / size`.
    pub fn to_grid(&self, ray: &Ray) -> Ray {
        let size = self.size();
        Ray {
            origin: (ray.origin - DVec3::from_array(self.min)) / size,
            direction: ray.direction / size,
        }
    }

    /// A gradient in grid coordinates as a world gradient (chain rule).
    pub fn gradient_to_world(&self, gradient: [f64; 3]) -> DVec3 {
        DVec3::from_array(gradient) / self.size()
    }

    /// A grid-coordinate direction back in world coordinates.
    pub fn direction_to_world(&self, direction: DVec3) -> DVec3 {
        direction * self.size()
    }

    pub fn validate(&self) -> Result<(), String> {
        let ordered = (0..3).all(|j| self.min[j] < self.max[j]);
        let finite = self.min.iter().chain(&self.max).all(|c| c.is_finite());
        if !(ordered && finite) {
            return Err(format!(
                "world_box must have finite min < max in every axis, got min {:?}, max {:?}",
                self.min, self.max
            ));
        }
        Ok(())
    }
}

/// Makes the rays of one view.
#[derive(Clone, Copy, Debug)]
pub struct CameraRays {
    eye: DVec3,
    forward: DVec3,
    /// Image-plane axes scaled to half the image extent: at distance 1 for
    /// a pinhole camera, in world units for an orthographic one.
    right: DVec3,
    up: DVec3,
    orthographic: bool,
    width: f64,
    height: f64,
}

impl CameraRays {
    /// The rays of `view`, from the camera frame the relay checked
    /// ([`View::camera_frame`]), so that a view it accepts renders here.
    pub fn new(view: &View) -> Result<Self, String> {
        let frame = view.camera_frame()?;
        Ok(Self {
            eye: frame.eye,
            forward: frame.forward,
            right: frame.right * frame.half_width,
            up: frame.up * frame.half_height,
            orthographic: view.camera.orthographic_height.is_some(),
            width: view.width as f64,
            height: view.height as f64,
        })
    }

    pub fn ray(&self, x: u32, y: u32) -> Ray {
        let u = 2.0 * (x as f64 + 0.5) / self.width - 1.0;
        let v = 1.0 - 2.0 * (y as f64 + 0.5) / self.height;
        let across = u * self.right + v * self.up;
        if self.orthographic {
            Ray {
                origin: self.eye + across,
                direction: self.forward,
            }
        } else {
            Ray {
                origin: self.eye,
                direction: (self.forward + across).normalize(),
            }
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
                orthographic_height: None,
            },
            width: 5,
            height: 3,
            pixel_format: Default::default(),
        }
    }

    #[test]
    fn centre_pixel_looks_at_the_target_and_top_left_is_up_left() {
        let camera = CameraRays::new(&view([0.5, 0.5, 3.0])).unwrap();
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
    fn orthographic_rays_are_parallel_and_span_the_height() {
        let mut view = view([0.5, 0.5, 3.0]);
        view.camera.orthographic_height = Some(2.0);
        (view.width, view.height) = (4, 2);
        let camera = CameraRays::new(&view).unwrap();
        let (top_left, bottom_right) = (camera.ray(0, 0), camera.ray(3, 1));
        assert_eq!(top_left.direction, DVec3::new(0.0, 0.0, -1.0));
        assert_eq!(bottom_right.direction, top_left.direction);
        // Pixel centres: half a pixel (of 1 world unit) in from the corner.
        assert!((top_left.origin - DVec3::new(-1.0, 1.0, 3.0)).length() < 1e-15);
        assert!((bottom_right.origin - DVec3::new(2.0, 0.0, 3.0)).length() < 1e-15);
        view.camera.orthographic_height = Some(0.0);
        assert!(CameraRays::new(&view).unwrap_err().contains("orthographic"));
    }

    #[test]
    fn a_world_box_keeps_world_distance_as_the_parameter() {
        let world = WorldBox {
            min: [-1.0, 0.0, 10.0],
            max: [3.0, 2.0, 11.0],
        };
        let ray = Ray {
            origin: DVec3::new(1.0, 1.0, 0.0),
            direction: DVec3::Z,
        };
        let grid = world.to_grid(&ray);
        // The world box spans z in [10, 11]: world distances 10 to 11.
        assert_eq!(grid.clip_to_unit_cube(), Some((10.0, 11.0)));
        assert_eq!(grid.at(10.5), DVec3::new(0.5, 0.5, 0.5));
        assert_eq!(world.direction_to_world(grid.direction), ray.direction);
        assert_eq!(
            world.gradient_to_world([4.0, 2.0, 1.0]),
            DVec3::new(1.0, 1.0, 1.0)
        );
        let flat = WorldBox {
            min: [0.0; 3],
            max: [1.0, 0.0, 1.0],
        };
        assert!(flat.validate().unwrap_err().contains("world_box"));
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        assert!(CameraRays::new(&view([0.5; 3])).is_err());
        let mut up_parallel = view([0.5, 3.0, 0.5]);
        up_parallel.camera.up = [0.0, 1.0, 0.0];
        assert!(CameraRays::new(&up_parallel)
            .unwrap_err()
            .contains("parallel"));
    }
}
