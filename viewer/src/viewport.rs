//! The rendered image follows the window: when the window has been resized
//! and then left alone for [`SETTLE`], the image size becomes the image
//! area's size in physical pixels, clamped to what the relay renders. Pure
//! logic on sizes and times, so tests drive it with made-up clocks; the
//! window (`app`) feeds it each UI frame and sends the view change.

/// How long the window must keep one size before the frame restarts at
/// it: a drag of the window's edge makes many sizes, and each restart
/// throws away the frame's rays so far.
pub const SETTLE: f64 = 0.3;

/// The most pixels a frame may have, 4096²: the relay's default `--max-pixels`
/// (`relay::budget`; the relay does not tell its viewers the value, so a
/// relay started with less refuses a larger frame by name, which the
/// status line shows).
pub const MAX_PIXELS: u64 = 4096 * 4096;

/// The smallest side asked for: a window squeezed to nothing still asks
/// for an image a person can see refine.
pub const MIN_SIDE: u32 = 16;

/// Waits for a value to stop changing: the window size, here.
#[derive(Clone, Debug, Default)]
pub struct Debounce<T> {
    /// The last value that settled (the first one seen starts here).
    settled: Option<T>,
    /// A different value and when it was first seen, in seconds.
    pending: Option<(T, f64)>,
}

impl<T: PartialEq + Clone> Debounce<T> {
    /// Sees `value` at time `now` (seconds, never decreasing). Returns
    /// it once it differs from the last settled value and has not changed
    /// for [`SETTLE`]; the first value seen settles silently (the window
    /// opening is no resize).
    pub fn observe(&mut self, value: T, now: f64) -> Option<T> {
        let Some(settled) = &self.settled else {
            self.settled = Some(value);
            return None;
        };
        if *settled == value {
            // Back where it was before it settled: nothing to do.
            self.pending = None;
            return None;
        }
        match &self.pending {
            Some((pending, since)) if *pending == value => {
                if now - since >= SETTLE {
                    self.settled = Some(value.clone());
                    self.pending = None;
                    return Some(value);
                }
            }
            _ => self.pending = Some((value, now)),
        }
        None
    }

    /// Seconds until the pending value settles if it stays, if one is
    /// pending: the window must wake then even if nothing else happens.
    pub fn remaining(&self, now: f64) -> Option<f64> {
        self.pending
            .as_ref()
            .map(|(_, since)| (since + SETTLE - now).max(0.0))
    }
}

/// What the window asks for when it follows: the image area in physical
/// pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fitted {
    pub width: u32,
    pub height: u32,
    /// True if the area was larger than [`MAX_PIXELS`] or
    /// `protocol::View::MAX_SIDE` allow (the size keeps its aspect).
    pub clamped: bool,
}

/// The image size for an area of `points` at `pixels_per_point`: rounded
/// to whole pixels, at least [`MIN_SIDE`], scaled down (same aspect) to
/// fit `max_pixels` (the viewer's `--max-pixels`; never more than
/// [`MAX_PIXELS`]) and the protocol's largest side.
pub fn image_size(points: [f32; 2], pixels_per_point: f32, max_pixels: u64) -> Fitted {
    let pixels = points.map(|p| (p as f64 * pixels_per_point as f64).max(1.0));
    let max_side = protocol::View::MAX_SIDE as f64;
    let max_pixels = max_pixels.clamp(MIN_SIDE as u64 * MIN_SIDE as u64, MAX_PIXELS);
    let scale = (max_pixels as f64 / (pixels[0] * pixels[1]))
        .sqrt()
        .min(max_side / pixels[0])
        .min(max_side / pixels[1])
        .min(1.0);
    let side = |p: f64| {
        // floor when scaled down: rounding up could cross the limit.
        let scaled = if scale < 1.0 {
            (p * scale).floor()
        } else {
            p.round()
        };
        (scaled as u32).clamp(MIN_SIDE, protocol::View::MAX_SIDE)
    };
    Fitted {
        width: side(pixels[0]),
        height: side(pixels[1]),
        clamped: scale < 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resize_settles_only_after_the_size_stays_for_the_settle_time() {
        let mut window = Debounce::default();
        assert_eq!(
            window.observe([800, 600], 0.0),
            None,
            "opening is no resize"
        );
        assert_eq!(window.observe([800, 600], 5.0), None);
        // A drag of the edge: a new size every 50 ms, then rest.
        for (k, width) in (900..=1280).step_by(20).enumerate() {
            let now = 10.0 + 0.05 * k as f64;
            assert_eq!(window.observe([width, 700], now), None, "{width} at {now}");
        }
        let rest = 10.0 + 0.05 * 19.0; // when 1280 x 700 was first seen
        assert_eq!(window.observe([1280, 700], rest + SETTLE - 1e-3), None);
        assert!((window.remaining(rest + 0.1).unwrap() - (SETTLE - 0.1)).abs() < 1e-12);
        assert_eq!(
            window.observe([1280, 700], rest + SETTLE),
            Some([1280, 700])
        );
        assert_eq!(window.remaining(rest + SETTLE), None);
        // Settled: the same size again is nothing new.
        assert_eq!(window.observe([1280, 700], rest + 10.0), None);
    }

    #[test]
    fn a_resize_undone_before_it_settles_sends_nothing() {
        let mut window = Debounce::default();
        window.observe([800, 600], 0.0);
        assert_eq!(window.observe([900, 600], 1.0), None);
        assert_eq!(window.observe([800, 600], 1.1), None);
        assert_eq!(window.observe([800, 600], 2.0), None);
        assert_eq!(window.remaining(2.0), None);
    }

    #[test]
    fn the_image_size_is_the_area_in_physical_pixels() {
        let plain = image_size([800.0, 500.5], 1.0, MAX_PIXELS);
        assert_eq!(
            (plain.width, plain.height, plain.clamped),
            (800, 501, false)
        );
        let hidpi = image_size([640.0, 400.0], 2.0, MAX_PIXELS);
        assert_eq!(
            (hidpi.width, hidpi.height, hidpi.clamped),
            (1280, 800, false)
        );
        let squeezed = image_size([3.0, 0.0], 1.0, MAX_PIXELS);
        assert_eq!((squeezed.width, squeezed.height), (MIN_SIDE, MIN_SIDE));
    }

    /// The viewer's own `--max-pixels` clamps the size it asks for as the
    /// relay's limit does (it used to ask for sizes it then refused).
    #[test]
    fn the_viewers_max_pixels_clamps_the_size_it_asks_for() {
        let fitted = image_size([1600.0, 900.0], 1.0, 640 * 360);
        assert!(fitted.clamped);
        assert!(fitted.width as u64 * fitted.height as u64 <= 640 * 360);
        assert_eq!((fitted.width, fitted.height), (640, 360));
        let within = image_size([600.0, 300.0], 1.0, 640 * 360);
        assert_eq!(
            (within.width, within.height, within.clamped),
            (600, 300, false)
        );
    }

    /// A huge area keeps its aspect within one pixel per side and stays
    /// within the limits.
    #[test]
    fn a_huge_area_is_clamped_to_the_relays_limit_keeping_its_aspect() {
        for (points, ppp) in [
            ([5000.0, 4000.0], 1.0),
            ([3000.0, 2000.0], 3.0),
            ([40000.0, 10.0], 1.0),
        ] {
            let fitted = image_size(points, ppp, MAX_PIXELS);
            assert!(fitted.clamped, "{points:?}");
            let (w, h) = (fitted.width as u64, fitted.height as u64);
            assert!(w * h <= MAX_PIXELS, "{w} x {h}");
            assert!(w <= protocol::View::MAX_SIDE as u64, "{w}");
            let aspect = points[0] as f64 / points[1] as f64;
            let got = w as f64 / h as f64;
            // Each side is floored: the aspect is off by at most one
            // pixel in either side.
            let tolerance = aspect * (1.0 / h as f64 + 1.0 / w as f64) + 1e-12;
            if h > MIN_SIDE as u64 {
                assert!(
                    (got - aspect).abs() <= tolerance,
                    "{w} x {h} for {points:?}"
                );
            }
        }
    }
}
