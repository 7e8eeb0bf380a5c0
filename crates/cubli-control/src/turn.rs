//! A turn about the vertical on the corner: the yaw reference moves from one heading to
//! another along a minimum-jerk profile, which a balance law follows.
//!
//! With s = (t - start) / duration clipped to [0, 1], the heading is
//! from + (to - from) (10 s^3 - 15 s^4 + 6 s^5): rate and acceleration zero at both ends, the
//! peak rate 15/8 (to - from) / duration at mid-turn. The vertical angular momentum
//! Iz w_z + Iw (A Omega)_z cannot change, so turning the body at w_z spins the wheels along the
//! vertical at -Iz w_z / Iw (each wheel a third of it through its 1/sqrt3 vertical share):
//! [`Heading::for_rate`] takes the duration from the peak rate a caller allows.

use crate::Real;

/// Peak rate of the minimum-jerk profile over its mean rate (to - from) / duration.
pub const PEAK_OVER_MEAN: f64 = 1.875;

/// A heading profile, rad and s (16 / 32 bytes in f32 / f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading<T> {
    from: T,
    to: T,
    start: T,
    duration: T,
}

impl<T: Real> Heading<T> {
    /// From heading `from` to `to` (rad), starting at `start` (s), taking `duration` (s;
    /// positive).
    pub fn new(from: T, to: T, start: T, duration: T) -> Self {
        Self {
            from,
            to,
            start,
            duration,
        }
    }

    /// From `from` to `to` (rad) starting at `start` (s), no faster than `peak_rate` (rad/s,
    /// positive) at any time.
    pub fn for_rate(from: T, to: T, start: T, peak_rate: T) -> Self {
        let span = (to - from).abs();
        let duration = T::of(PEAK_OVER_MEAN) * span / peak_rate;
        Self::new(from, to, start, duration.max(T::of(1e-9)))
    }

    /// When the turn ends, s.
    pub fn end(&self) -> T {
        self.start + self.duration
    }

    /// The heading at `t` (s), rad.
    #[inline]
    pub fn at(&self, t: T) -> T {
        let s = ((t - self.start) / self.duration).clamp(T::zero(), T::one());
        let shape = s * s * s * (T::of(10.0) + s * (T::of(-15.0) + s * T::of(6.0)));
        self.from + (self.to - self.from) * shape
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_starts_and_ends_at_rest_and_keeps_to_its_peak_rate() {
        let h = Heading::<f64>::for_rate(0.0, 1.5, 0.5, 0.4);
        assert_eq!(h.at(0.0), 0.0);
        assert_eq!(h.at(0.5), 0.0);
        assert!((h.at(h.end()) - 1.5).abs() < 1e-12);
        assert_eq!(h.at(100.0), 1.5);
        let dt = 1e-4;
        let mut peak = 0.0f64;
        let mut t = 0.0;
        while t < h.end() + 0.5 {
            peak = peak.max((h.at(t + dt) - h.at(t)) / dt);
            t += dt;
        }
        assert!((peak - 0.4).abs() < 1e-3, "peak rate {peak}");
        let mid = h.start + h.duration / 2.0;
        assert!((h.at(mid) - 0.75).abs() < 1e-12, "half way at mid-turn");
        let back = Heading::<f32>::for_rate(1.0, -1.0, 0.0, 1.0);
        assert_eq!(back.at(10.0), -1.0);
    }
}
