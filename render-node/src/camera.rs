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
/// maps to: protocol's, since scene files and the viewer name it too.
pub use protocol::scene_file::WorldBox;

/// How rays and gradients move between the world and the grid's unit cube
/// that a [`WorldBox`] places in it.
pub trait GridCoordinates {
    /// A world ray in the grid's unit-cube coordinates, with the same
    /// parameter (world distance): `x_grid(s) = (x_world(s) - min) / size`.
    fn to_grid(&self, ray: &Ray) -> Ray;
    /// A gradient in grid coordinates as a world gradient (chain rule).
    fn gradient_to_world(&self, gradient: [f64; 3]) -> DVec3;
    /// A grid-coordinate direction back in world coordinates.
    fn direction_to_world(&self, direction: DVec3) -> DVec3;
}

impl GridCoordinates for WorldBox {
    fn to_grid(&self, ray: &Ray) -> Ray {
        let size = self.size();
        Ray {
            origin: (ray.origin - DVec3::from_array(self.min)) / size,
            direction: ray.direction / size,
        }
    }

    fn gradient_to_world(&self, gradient: [f64; 3]) -> DVec3 {
        DVec3::from_array(gradient) / self.size()
    }

    fn direction_to_world(&self, direction: DVec3) -> DVec3 {
        direction * self.size()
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

    /// Per world axis, a lower bound on `|direction_j|` over every ray of
    /// the image (unit directions): for a pinhole camera, the smallest
    /// `|d_j|` of the unnormalised corner directions (0 if they differ in
    /// sign: `d_j` is affine across the image) over their largest length
    /// (the length is convex, so largest at a corner).
    pub fn direction_bounds(&self) -> [f64; 3] {
        if self.orthographic {
            return self.forward.abs().to_array();
        }
        let corners = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
            .map(|(u, v)| self.forward + u * self.right + v * self.up);
        let longest = corners.iter().map(|c| c.length()).fold(0.0, f64::max);
        std::array::from_fn(|j| {
            let (low, high) = corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
                    (a.min(c[j]), b.max(c[j]))
                });
            if low > 0.0 {
                low / longest
            } else if high < 0.0 {
                -high / longest
            } else {
                0.0
            }
        })
    }

    /// The ray through the centre of pixel `(x, y)`.
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        self.ray_at(x as f64 + 0.5, y as f64 + 0.5)
    }

    /// The ray through image position `(px, py)`, in pixels from the
    /// top-left corner (`protocol::camera::projection` inverts this).
    pub fn ray_at(&self, px: f64, py: f64) -> Ray {
        let u = 2.0 * px / self.width - 1.0;
        let v = 1.0 - 2.0 * py / self.height;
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

    /// The viewer draws the box outline with protocol's projection: a
    /// corner projected to an image position lies on this renderer's ray
    /// through that position, to 1e-9 of the box's diagonal, for pinhole
    /// and orthographic cameras all around (and inside) a stretched box.
    #[test]
    fn a_projected_world_point_lies_on_the_ray_through_its_image_position() {
        use protocol::camera::projection::Projection;
        let world = WorldBox {
            min: [-2.0, 0.5, 10.0],
            max: [3.0, 1.5, 12.5],
        };
        let diagonal = world.size().length();
        let centre = (DVec3::from_array(world.min) + DVec3::from_array(world.max)) / 2.0;
        let mut worst = 0.0f64;
        let mut checked = 0;
        for k in 0..200 {
            // Directions spread over the sphere (a golden-angle spiral),
            // distances from inside the box to far outside it.
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / 200.0;
            let angle = k as f64 * 2.399963229728653;
            let r = (1.0 - z * z).sqrt();
            let direction = DVec3::new(r * angle.cos(), z, r * angle.sin());
            let distance = [0.3, 2.0, 9.0, 40.0][k % 4] * diagonal;
            let mut view = view((centre + distance * direction).to_array());
            view.camera.target = (centre + DVec3::new(0.1, -0.05, 0.2)).to_array();
            (view.width, view.height) = (317, 129);
            if k % 3 == 0 {
                view.camera.orthographic_height = Some(1.7 * diagonal);
            }
            if view.validate().is_err() {
                continue; // up parallel to the view: refused anyway
            }
            let rays = CameraRays::new(&view).unwrap();
            let projection = Projection::new(&view).unwrap();
            for corner in world.corners() {
                let Some(image) = projection.project(corner) else {
                    continue; // behind the eye: no ray reaches it
                };
                let ray = rays.ray_at(image.x, image.y);
                let offset = corner - ray.origin;
                let off_ray = (offset - offset.dot(ray.direction) * ray.direction).length();
                assert!(
                    offset.dot(ray.direction) >= 0.0,
                    "the corner is behind the ray"
                );
                worst = worst.max(off_ray / diagonal);
                checked += 1;
            }
        }
        println!("worst {worst:e} box diagonals over {checked} corners");
        assert!(checked > 1000, "{checked}");
        assert!(
            worst < 1e-9,
            "a corner is {worst} box diagonals off its ray"
        );
    }
}
