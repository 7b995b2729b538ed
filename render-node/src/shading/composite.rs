//! Front-to-back compositing, shared by volume rendering and iso-surfaces:
//! `C += T a c`, `T *= 1 - a`, with early ray termination once the opacity
//! `1 - T` reaches the saturation.

pub struct Compositor {
    color: [f64; 3],
    /// What still shows through: `T`, the product of `1 - a`.
    transmittance: f64,
    saturation: f64,
}

impl Compositor {
    pub fn new(saturation: f64) -> Self {
        Self {
            color: [0.0; 3],
            transmittance: 1.0,
            saturation,
        }
    }

    /// Adds a layer of colour `c` and opacity `a` behind what is there.
    pub fn add(&mut self, c: [f64; 3], a: f64) {
        let weight = self.transmittance * a;
        for (total, c) in self.color.iter_mut().zip(c) {
            *total += weight * c;
        }
        self.transmittance *= 1.0 - a;
    }

    /// Opaque enough that nothing behind can change the pixel by more
    /// than `1 - saturation`.
    pub fn saturated(&self) -> bool {
        1.0 - self.transmittance >= self.saturation
    }

    pub fn opacity(&self) -> f64 {
        1.0 - self.transmittance
    }

    /// The pixel: the layers over `background`.
    pub fn over(&self, background: [f64; 3]) -> [f64; 4] {
        let [r, g, b] = std::array::from_fn(|i| self.color[i] + self.transmittance * background[i]);
        [r, g, b, 1.0]
    }
}
