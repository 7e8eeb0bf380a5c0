//! Wheel encoders: a count of 2 pi / N steps of the rotor's angle relative to the cube, and a
//! speed made from the counts as a real encoder interface makes it (the control crate's
//! `cubli_control::encoder`).

use cubli_control::encoder::{self, PeriodSpeed, WindowSpeed};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How the speed comes from the counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SpeedFrom {
    /// Counts over a window of this many physics steps (a frequency counter): the speed
    /// steps by 2 pi / (N window dt).
    Window(u32),
    /// One count's angle over the time between the last two edges (a period counter with a
    /// fast capture clock: the edge's time is interpolated within the step); zero when no
    /// edge came for this long, s.
    EdgeTiming(f64),
}

/// The encoders of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EncoderSpec {
    /// Counts per revolution.
    pub counts_per_rev: u32,
    /// How speed is computed from the counts.
    pub speed: SpeedFrom,
}

impl Default for EncoderSpec {
    fn default() -> Self {
        Self {
            counts_per_rev: 2048,
            speed: SpeedFrom::Window(1),
        }
    }
}

/// floor(y) by plain arithmetic (see [`super::imu`]'s `nearest`).
fn floor(y: f64) -> f64 {
    let r = super::imu::nearest(y);
    if r > y { r - 1.0 } else { r }
}

/// The three encoders at run time: counts made from the true angles (and, for edge timing,
/// the edge times a capture timer would give), speeds by the control crate's counters.
pub struct Encoders {
    spec: EncoderSpec,
    /// One count, rad, and counts per radian.
    count: f64,
    per_count: f64,
    dt: f64,
    window: Option<WindowSpeed<f64>>,
    /// Made at the first read, from the counts there.
    period: Option<PeriodSpeed<f64>>,
    /// The angles at the previous read, rad.
    previous: Vector3<f64>,
    t: f64,
    started: bool,
}

impl Encoders {
    /// Encoders for a physics step of `dt`, s.
    pub fn new(spec: EncoderSpec, dt: f64) -> Self {
        let count = std::f64::consts::TAU / f64::from(spec.counts_per_rev.max(1));
        let window = match spec.speed {
            SpeedFrom::Window(n) => {
                let n = (n as usize).clamp(1, encoder::MAX_WINDOW);
                Some(WindowSpeed::new(n, count, dt).expect("a window within its bounds"))
            }
            SpeedFrom::EdgeTiming(_) => None,
        };
        Self {
            spec,
            count,
            per_count: f64::from(spec.counts_per_rev.max(1)) / std::f64::consts::TAU,
            dt,
            window,
            period: None,
            previous: Vector3::zeros(),
            t: 0.0,
            started: false,
        }
    }

    /// The counts of the wheels at angles `angle` (rad).
    pub fn counts(&self, angle: &Vector3<f64>) -> [i64; 3] {
        std::array::from_fn(|j| floor(angle[j] * self.per_count) as i64)
    }

    /// One count, rad.
    pub fn count_angle(&self) -> f64 {
        self.count
    }

    /// The window of a frequency counter, steps (`None`: edge timing).
    pub fn window(&self) -> Option<usize> {
        match self.spec.speed {
            SpeedFrom::Window(n) => Some((n as usize).clamp(1, encoder::MAX_WINDOW)),
            SpeedFrom::EdgeTiming(_) => None,
        }
    }

    /// (counted angle, speed) of the wheels at angles `angle` (rad), rad and rad/s.
    pub fn read(&mut self, angle: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let counts = self.counts(angle);
        let counted = Vector3::from_fn(|j, _| counts[j] as f64 * self.count);
        if !self.started {
            self.started = true;
            if let SpeedFrom::EdgeTiming(timeout) = self.spec.speed {
                self.period = Some(PeriodSpeed::new(counts, self.count, timeout));
            }
            self.previous = *angle;
        }
        let speed = match (&mut self.window, &mut self.period) {
            (Some(w), _) => w.update(counts),
            (None, Some(p)) => Vector3::from_fn(|j, _| {
                let edge = if counts[j] != p.count(j) {
                    // The newest boundary crossed, and when: linear in the step.
                    let steps = counts[j] - p.count(j);
                    let boundary = if steps > 0 { counts[j] } else { counts[j] + 1 } as f64;
                    let (a0, a1) = (self.previous[j], angle[j]);
                    let frac = ((boundary * self.count - a0) / (a1 - a0)).clamp(0.0, 1.0);
                    self.t - self.dt + frac * self.dt
                } else {
                    0.0
                };
                p.update(j, counts[j], edge, self.t)
            }),
            (None, None) => Vector3::zeros(),
        };
        self.previous = *angle;
        self.t += self.dt;
        (counted, speed)
    }
}
