//! Where the interpolant along a ray crosses a level `c` (an iso-value):
//! the roots of the segment cubics, exactly.
//!
//! "Above" means `f >= c`, so a region where `f == c` (a flat field at the
//! iso-value, a constant field equal to it) is above and crosses nothing.
//! Each segment is cut at its critical points into pieces on which the cubic
//! is monotone; a piece whose ends lie on different sides holds exactly one
//! crossing, found by bisection to the last bit.
//!
//! A tangential touch (the field rises to `c` and falls back, e.g. a double
//! root where `c` equals a grid value at a local maximum) would otherwise
//! come out as two crossings at one point, or, once rounding moves the
//! extremum by `delta`, two crossings `sqrt(delta)` apart. So a crossing is
//! held back until the field has moved more than `touch` past the level;
//! if it comes back first, the pair is dropped: excursions smaller than
//! `touch` are touches, not surfaces.

use super::Segment;

/// The ray passes the level at parameter `s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    pub s: f64,
    /// From below (`f < c`) to above (`f >= c`).
    pub rising: bool,
}

/// Finds the crossings of one level, fed the segments of a ray in order.
#[derive(Clone, Debug)]
pub struct LevelCrossings {
    level: f64,
    touch: f64,
    /// Whether the field is above the level where the last segment ended;
    /// None before the first segment.
    above: Option<bool>,
    /// A crossing not yet confirmed, and how far the field has moved past
    /// the level since it.
    pending: Option<(Crossing, f64)>,
}

impl LevelCrossings {
    /// Crossings of `level`; excursions past it of at most `touch` (data
    /// units, >= 0) are treated as touches.
    pub fn new(level: f64, touch: f64) -> Self {
        Self {
            level,
            touch: touch.max(0.0),
            above: None,
            pending: None,
        }
    }

    /// Adds the crossings of `segment` that are certain to `out`.
    pub fn push(&mut self, segment: &Segment, out: &mut Vec<Crossing>) {
        let level = self.level;
        let g = |u: f64| segment.value_at(u) - level;
        let mut a = 0.0;
        let mut above = *self.above.get_or_insert(g(0.0) >= 0.0);
        let ends = segment
            .critical_points()
            .chain(std::iter::once(segment.length));
        for b in ends {
            let gb = g(b);
            if (gb >= 0.0) != above {
                let u = bisect(&g, a, b, !above);
                self.cross(Crossing {
                    s: segment.start + u,
                    rising: !above,
                });
                above = !above;
            }
            self.moved(if above { gb } else { -gb }, out);
            a = b;
        }
        self.above = Some(above);
    }

    /// The ray has ended: a crossing still held back is confirmed.
    pub fn finish(&mut self, out: &mut Vec<Crossing>) {
        if let Some((crossing, _)) = self.pending.take() {
            out.push(crossing);
        }
    }

    fn cross(&mut self, crossing: Crossing) {
        // Back before moving more than `touch` away: the pair was a touch.
        if self.pending.take().is_none() {
            self.pending = Some((crossing, 0.0));
        }
    }

    /// The field is `distance` past the level on its current side.
    fn moved(&mut self, distance: f64, out: &mut Vec<Crossing>) {
        if let Some((crossing, far)) = &mut self.pending {
            *far = far.max(distance);
            if *far > self.touch {
                out.push(*crossing);
                self.pending = None;
            }
        }
    }
}

/// The first `u` in `(a, b]` where `g(u) >= 0` is `rising`, for `g`
/// monotone on `[a, b]` with `g(a)` on the other side: bisection until
/// the interval cannot shrink.
fn bisect(g: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, rising: bool) -> f64 {
    loop {
        let mid = 0.5 * (a + b);
        if mid <= a || mid >= b {
            return b;
        }
        if (g(mid) >= 0.0) == rising {
            b = mid;
        } else {
            a = mid;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segment(start: f64, length: f64, cubic: [f64; 4]) -> Segment {
        Segment {
            start,
            length,
            cubic,
        }
    }

    fn crossings(level: f64, touch: f64, segments: &[Segment]) -> Vec<Crossing> {
        let mut finder = LevelCrossings::new(level, touch);
        let mut out = Vec::new();
        for s in segments {
            finder.push(s, &mut out);
        }
        finder.finish(&mut out);
        out
    }

    #[test]
    fn a_simple_root_is_found_to_the_last_bit() {
        // f(s) = s - 0.3 on [0, 1]: the root at 0.3.
        let found = crossings(0.0, 0.0, &[segment(0.0, 1.0, [-0.3, 1.0, 0.0, 0.0])]);
        assert_eq!(found.len(), 1);
        assert!(found[0].rising);
        assert!((found[0].s - 0.3).abs() <= 2.0 * f64::EPSILON);
    }

    #[test]
    fn three_roots_of_one_cubic_come_in_order() {
        // (u - 0.2)(u - 0.5)(u - 0.9), expanded.
        let (a, b, c) = (0.2, 0.5, 0.9);
        let cubic = [-a * b * c, a * b + b * c + a * c, -(a + b + c), 1.0];
        let found = crossings(0.0, 0.0, &[segment(10.0, 1.0, cubic)]);
        let s: Vec<f64> = found.iter().map(|c| c.s - 10.0).collect();
        assert_eq!(
            found.iter().map(|c| c.rising).collect::<Vec<_>>(),
            [true, false, true]
        );
        for (got, want) in s.iter().zip([a, b, c]) {
            assert!((got - want).abs() < 1e-14, "{s:?}");
        }
    }

    #[test]
    fn a_tangential_touch_is_no_crossing_even_after_rounding() {
        // -(u - 0.5)^2 touches 0 at u = 0.5 from below, exactly and nudged
        // above by rounding-sized amounts.
        for lift in [0.0, 1e-17, 1e-15] {
            let cubic = [-0.25 + lift, 1.0, -1.0, 0.0];
            let found = crossings(0.0, 1e-12, &[segment(0.0, 1.0, cubic)]);
            assert!(found.is_empty(), "lift {lift}: {found:?}");
        }
        // A real excursion above the touch threshold is two crossings.
        let found = crossings(0.0, 1e-12, &[segment(0.0, 1.0, [-0.24, 1.0, -1.0, 0.0])]);
        assert_eq!(found.len(), 2);
    }

    #[test]
    fn a_touch_at_a_segment_boundary_is_no_crossing() {
        // Up to the level exactly at the end of one segment, down again in
        // the next: the double root at a grid value.
        let up = segment(0.0, 1.0, [-1.0, 1.0, 0.0, 0.0]);
        let down = segment(1.0, 1.0, [0.0, -1.0, 0.0, 0.0]);
        assert!(crossings(0.0, 1e-12, &[up, down]).is_empty());
        // Reaching the level exactly moves 0 past it: a touch even for
        // touch = 0; any real excursion beyond the threshold is two crossings.
        assert!(crossings(0.0, 0.0, &[up, down]).is_empty());
        let over = segment(1.0, 1.0, [0.0, 1e-9, -1.0, 0.0]);
        assert_eq!(crossings(0.0, 0.0, &[up, over]).len(), 2);
        assert!(crossings(0.0, 1e-9, &[up, over]).is_empty());
    }

    #[test]
    fn a_flat_field_at_the_level_crosses_nothing() {
        let flat = segment(0.0, 1.0, [2.0, 0.0, 0.0, 0.0]);
        assert!(crossings(2.0, 0.0, &[flat, flat]).is_empty());
        // Leaving the flat region downwards is one crossing.
        let down = segment(1.0, 1.0, [2.0, -1.0, 0.0, 0.0]);
        let found = crossings(2.0, 1e-12, &[flat, down]);
        assert_eq!(found.len(), 1);
        assert!(!found[0].rising && found[0].s > 1.0 && found[0].s < 1.0 + 1e-12);
    }

    #[test]
    fn a_crossing_near_the_exit_is_kept() {
        let found = crossings(
            0.0,
            1e-3,
            &[segment(0.0, 1.0, [-1.0, 1.0 + 1e-6, 0.0, 0.0])],
        );
        assert_eq!(found.len(), 1);
    }
}
