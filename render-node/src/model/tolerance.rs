//! From a display tolerance (8-bit steps of the shown pixel) to the
//! pointwise tolerance in data units that the walk's local tables take.
//!
//! If the walk's field is within `t` of the full interpolant everywhere,
//! then per mode the displayed channel (in [0, 1]) is off by at most:
//! - X-ray, grey `1 - exp(-k v)` of the integral `v`: `k t chord`, since
//!   the grey's slope is at most `k` and the integral moves by at most `t`
//!   per unit of world length. The chord is at most the world box's diagonal.
//! - MIP, the same grey of the maximum: `k t`. Signed (both signs shown,
//!   the grey's slope at most `k / 2`, so the bounds above hold), MIP shows
//!   the extreme of larger magnitude: where the largest and the most
//!   negative value are within `2t` in size the sign shown may flip, a
//!   jump no pointwise `t` bounds, so signed MIP takes no display
//!   tolerance (only the data-units one).
//! - Both then show the colour map's colour of the grey, whose channels
//!   move by at most the map's steepest slope `S` times the grey's change
//!   (1 for grey): `S k t chord` and `S k t`.
//! - Volume, colour `sum c_i a_i T_i + T_n background`: per sample, the
//!   colour moves by at most `L_c t` and the opacity `a = 1 - exp(-rho h)`
//!   by at most `h L_rho t` (`L` the transfer function's steepest slopes);
//!   a sample's colour weighs `a_i T_i` (summing to at most 1), and an
//!   opacity change moves the rest by at most its size, once for what is in
//!   front and once for the background: `t (L_c + 2 L_rho chord)`. Early
//!   termination stops where the walked opacity passes the saturation,
//!   which the exact walk may reach a sample later: that difference is the
//!   termination's own, at most `1 - saturation`, and not covered.
//! - Iso-surfaces: a hit moves by `t / |f'|`, unbounded at a grazing hit,
//!   so the display tolerance does not apply (only the data-units one).
//!
//! X-ray asks less than a pointwise `t`: only the integral must stay within
//! `E = D / 255 / (S k)`. With local tables the walk takes that as a
//! line-integral tolerance ([`sparse_grid::LineTolerance`]: a dropped fine
//! subspace's hats average at most about a half, a third or a quarter along
//! a ray that crosses their planes, at the directions' speeds), so each
//! frame's selection depends on its rays' directions; they are rounded
//! down to quarter octaves, so that a camera moving a little keeps its
//! selection.
//!
//! So a display tolerance of `D` steps gives `t = D / 255 / that factor`.
//! Half a step keeps every 8-bit pixel within 1 of the exact render. The
//! float (EXR) output is not what the display tolerance is about: its
//! values are within `t` (MIP) or `E` (X-ray; `t chord` on the global
//! walk) of the exact ones.

use crate::camera::{CameraRays, WorldBox};
use protocol::rendering::{ControlPoint, Method, Mode, Rendering};
use sparse_grid::{LineTolerance, Tolerance};

/// What the walk may leave out for `rendering` through `camera`: for an
/// exact X-ray under a display tolerance, the line-integral tolerance it
/// allows (and the data-units tolerance pointwise, if set); otherwise
/// [`pointwise_tolerance`].
pub fn selection(rendering: &Rendering, world: &WorldBox, camera: &CameraRays) -> Tolerance {
    let shading = &rendering.shading;
    let integral = rendering.display_tolerance
        / 255.0
        / (shading.colormap.steepest_slope() * shading.exposure);
    let line_integral = shading.mode == Mode::Xray
        && shading.method == Method::Exact
        && integral > 0.0
        && integral.is_finite();
    if !line_integral {
        return Tolerance::pointwise(pointwise_tolerance(rendering, world));
    }
    let size = world.size();
    let speed = camera.direction_bounds();
    Tolerance {
        pointwise: match rendering.tolerance > 0.0 {
            true => rendering.tolerance,
            false => f64::INFINITY,
        },
        line: Some(LineTolerance {
            integral,
            chord: world_diagonal(world),
            speed: std::array::from_fn(|j| quarter_octave_below(speed[j] / size[j])),
        }),
    }
}

/// The largest `2^(k/4)` at most `x` (0 for 0).
fn quarter_octave_below(x: f64) -> f64 {
    if x > 0.0 && x.is_finite() {
        let k = (4.0 * x.log2()).floor();
        let mut q = (k / 4.0).exp2();
        // log2 may round up.
        while q > x {
            q /= 2f64.powf(0.25);
        }
        q
    } else {
        0.0
    }
}

/// The pointwise tolerance (data units) the walk may use for `rendering`:
/// the stricter of its `tolerance` and what its `display_tolerance`
/// allows, a zero counting as "not set"; 0 (exact) if neither is set.
pub fn pointwise_tolerance(rendering: &Rendering, world: &WorldBox) -> f64 {
    let display = display_to_pointwise(rendering, world);
    match (rendering.tolerance > 0.0, display > 0.0) {
        (true, true) => rendering.tolerance.min(display),
        (true, false) => rendering.tolerance,
        (false, _) => display,
    }
}

/// What the display tolerance alone allows (0 where it does not apply).
fn display_to_pointwise(rendering: &Rendering, world: &WorldBox) -> f64 {
    let allowed = rendering.display_tolerance / 255.0;
    let shading = &rendering.shading;
    let chord = world_diagonal(world);
    let factor = match shading.mode {
        Mode::Xray => shading.colormap.steepest_slope() * shading.exposure * chord,
        Mode::Mip if shading.signed => return 0.0,
        Mode::Mip => shading.colormap.steepest_slope() * shading.exposure,
        Mode::Volume => {
            let (color, density) = steepest_slopes(&shading.transfer);
            color + 2.0 * density * chord
        }
        Mode::Iso => return 0.0,
    };
    if allowed > 0.0 && factor > 0.0 && factor.is_finite() {
        allowed / factor
    } else if allowed > 0.0 && factor == 0.0 {
        // Nothing the field does changes the picture (exposure 0, a
        // constant transfer function): any tolerance would do; keep a
        // finite one.
        f64::MAX
    } else {
        0.0
    }
}

fn world_diagonal(world: &WorldBox) -> f64 {
    (0..3)
        .map(|j| (world.max[j] - world.min[j]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The transfer function's steepest colour slope (any channel) and
/// density slope, per data unit.
fn steepest_slopes(points: &[ControlPoint]) -> (f64, f64) {
    points.windows(2).fold((0.0f64, 0.0f64), |(c, d), pair| {
        let width = pair[1].value - pair[0].value;
        let color = (0..3)
            .map(|i| (pair[1].color[i] - pair[0].color[i]).abs())
            .fold(0.0, f64::max);
        let density = (pair[1].density - pair[0].density).abs();
        (c.max(color / width), d.max(density / width))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::rendering::Shading;

    fn rendering(mode: Mode, tolerance: f64, display: f64) -> Rendering {
        Rendering {
            shading: Shading {
                mode,
                ..Shading::default()
            },
            tolerance,
            display_tolerance: display,
            reduction: None,
        }
    }

    #[test]
    fn zero_means_unset_and_the_stricter_tolerance_wins() {
        let world = WorldBox::default();
        let exact = rendering(Mode::Xray, 0.0, 0.0);
        assert_eq!(pointwise_tolerance(&exact, &world), 0.0);
        let data_only = rendering(Mode::Xray, 1e-3, 0.0);
        assert_eq!(pointwise_tolerance(&data_only, &world), 1e-3);
        // Exposure 6 on the unit cube (diagonal sqrt 3): 0.5 / 255 / (6 sqrt 3).
        let display = rendering(Mode::Xray, 0.0, 0.5);
        let expected = 0.5 / 255.0 / (6.0 * 3f64.sqrt());
        assert!((pointwise_tolerance(&display, &world) - expected).abs() < 1e-18);
        assert_eq!(
            pointwise_tolerance(&rendering(Mode::Xray, 1.0, 0.5), &world),
            expected
        );
        assert_eq!(
            pointwise_tolerance(&rendering(Mode::Xray, 1e-9, 0.5), &world),
            1e-9
        );
        // MIP: no chord.
        let mip = rendering(Mode::Mip, 0.0, 0.5);
        assert!((pointwise_tolerance(&mip, &world) - 0.5 / 255.0 / 6.0).abs() < 1e-18);
        // Iso-surfaces get no display tolerance.
        assert_eq!(
            pointwise_tolerance(&rendering(Mode::Iso, 0.0, 0.5), &world),
            0.0
        );
        // Negative exposure: no bound on the grey's slope, no tolerance.
        let mut negative = rendering(Mode::Xray, 0.0, 0.5);
        negative.shading.exposure = -1.0;
        assert_eq!(pointwise_tolerance(&negative, &world), 0.0);
    }

    #[test]
    fn volume_tolerance_follows_the_transfer_functions_slopes() {
        let world = WorldBox::default();
        let mut volume = rendering(Mode::Volume, 0.0, 0.5);
        volume.shading.transfer = vec![
            ControlPoint {
                value: 0.0,
                color: [0.0; 3],
                density: 0.0,
            },
            ControlPoint {
                value: 0.5,
                color: [1.0, 0.5, 0.0],
                density: 10.0,
            },
        ];
        // Colour slope 2, density slope 20 per data unit.
        let expected = 0.5 / 255.0 / (2.0 + 2.0 * 20.0 * 3f64.sqrt());
        assert!((pointwise_tolerance(&volume, &world) - expected).abs() < 1e-18);
    }
}
