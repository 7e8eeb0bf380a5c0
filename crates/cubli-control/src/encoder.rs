//! Wheel speeds from encoder counts, as an encoder interface makes them: counts over a window of
//! control periods (a frequency counter), or one count's angle over the time between the last
//! two edges (a period counter with a capture timer).

use nalgebra::Vector3;

use crate::Real;

/// Most control periods a window may span (its counts are kept: 24 bytes each).
pub const MAX_WINDOW: usize = 64;

/// A window longer than [`MAX_WINDOW`], or empty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowError(pub usize);

impl core::fmt::Display for WindowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "a window spans 1 to {MAX_WINDOW} steps, got {}", self.0)
    }
}

/// Speed from the counts of the last `n` periods (rad/s): the count difference times one
/// count's angle over the time it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSpeed<T> {
    counts: [[i64; 3]; MAX_WINDOW + 1],
    /// Where the oldest count is, and how many are kept (at most n + 1).
    oldest: usize,
    len: usize,
    n: usize,
    count_angle: T,
    dt: T,
}

impl<T: Real> WindowSpeed<T> {
    /// A window of `n` periods of `dt` s, one count being `count_angle` rad.
    pub fn new(n: usize, count_angle: T, dt: T) -> Result<Self, WindowError> {
        if n == 0 || n > MAX_WINDOW {
            return Err(WindowError(n));
        }
        Ok(Self {
            counts: [[0; 3]; MAX_WINDOW + 1],
            oldest: 0,
            len: 0,
            n,
            count_angle,
            dt,
        })
    }

    /// The speeds (rad/s) after this period's `counts`.
    #[inline]
    pub fn update(&mut self, counts: [i64; 3]) -> Vector3<T> {
        let cap = self.n + 1;
        if self.len < cap {
            self.counts[(self.oldest + self.len) % cap] = counts;
            self.len += 1;
        } else {
            self.counts[self.oldest] = counts;
            self.oldest = (self.oldest + 1) % cap;
        }
        let first = self.counts[self.oldest];
        let span = T::of_count((self.len - 1).max(1) as i32) * self.dt;
        // A window's count difference is far within i32 (2^31 counts: a million turns).
        let diff = |j: usize| {
            let d = counts[j].saturating_sub(first[j]);
            T::of_count(d.clamp(i32::MIN.into(), i32::MAX.into()) as i32)
        };
        Vector3::from_fn(|j, _| diff(j) * self.count_angle / span)
    }
}

/// Speed from the time between edges, per wheel: one count's angle over the last period,
/// zero before two edges or when none came for `timeout` s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodSpeed<T> {
    /// Per wheel: the last count, when it changed (s), the period of the last edges (s).
    last: [(i64, T, T); 3],
    count_angle: T,
    timeout: T,
}

impl<T: Real> PeriodSpeed<T> {
    /// Counters starting at `counts`, one count being `count_angle` rad.
    pub fn new(counts: [i64; 3], count_angle: T, timeout: T) -> Self {
        Self {
            last: counts.map(|c| (c, -T::INFINITY, T::zero())),
            count_angle,
            timeout,
        }
    }

    /// The last count of wheel `j` (0 to 2).
    pub fn count(&self, j: usize) -> i64 {
        self.last[j.min(2)].0
    }

    /// The speed of wheel `j` (rad/s) at time `now` (s), its count now `count`; `edge` is
    /// when the newest edge crossed (s; read only when the count changed).
    #[inline]
    pub fn update(&mut self, j: usize, count: i64, edge: T, now: T) -> T {
        let (c, at, period) = &mut self.last[j.min(2)];
        if count != *c {
            let steps = count - *c;
            *period = if at.is_finite() {
                (edge - *at) / T::of(steps as f64)
            } else {
                T::zero()
            };
            *c = count;
            *at = edge;
        }
        if *period == T::zero() || now - *at > self.timeout {
            T::zero()
        } else {
            self.count_angle / *period
        }
    }
}
