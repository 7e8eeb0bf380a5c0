//! A MEMS IMU at a mounting point of the cube: a gyroscope and an accelerometer, each with the
//! imperfections of a datasheet.
//!
//! The gyro measures the body rate w; the accelerometer the specific force at its point r (in
//! B): f = R^T (a_O - g) + w' x r + w x (w x r), so it sees the tangential and centripetal
//! terms of a point away from the pivot, and on the floor the corner's own acceleration (its
//! impacts). Both are rotated into the sensor's frame, then per axis: scale-factor error and
//! misalignment, a constant bias plus a random walk of the bias (bias instability), white
//! noise of the given density at the output rate, saturation at the range, rounding to the
//! resolution; samples come at the output rate (held in between) and reach the estimator
//! after the latency.

use std::collections::VecDeque;

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::frames;
use crate::numerics::random::Stream;

/// The imperfections of one three-axis sensor (gyro: rad/s; accelerometer: m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisSpec {
    /// White-noise density, unit/sqrt(Hz).
    pub noise_density: f64,
    /// Constant bias per axis, unit.
    pub bias: [f64; 3],
    /// Bias random walk (instability), unit/sqrt(s).
    pub bias_walk: f64,
    /// Scale-factor error per axis (0.01: reads 1 % high).
    pub scale_factor: [f64; 3],
    /// Misalignment of the axes: a small rotation vector, rad.
    pub misalignment: [f64; 3],
    /// Full scale, unit: readings saturate there (infinite, the default without a part: never;
    /// written `None` in serialised scenes, which have no infinity).
    #[serde(with = "unbounded")]
    pub range: f64,
    /// One count, unit (0: continuous).
    pub resolution: f64,
}

/// An f64 where infinity is written as `None` (JSON, which sweeps set fields in, has no
/// infinity) and read back from `None`.
mod unbounded {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_infinite() && *v > 0.0 {
            s.serialize_none()
        } else {
            s.serialize_some(v)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

impl Default for AxisSpec {
    fn default() -> Self {
        Self {
            noise_density: 0.0,
            bias: [0.0; 3],
            bias_walk: 0.0,
            scale_factor: [0.0; 3],
            misalignment: [0.0; 3],
            range: f64::INFINITY,
            resolution: 0.0,
        }
    }
}

/// The parts a scene can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Part {
    /// An MPU-6050 class part (InvenSense datasheet PS-MPU-6000A-00 rev 3.4): gyro
    /// 0.005 deg/s/sqrt(Hz) at +-500 deg/s (65.5 counts per deg/s), accelerometer
    /// 400 ug/sqrt(Hz) at +-4 g (8192 counts per g), 1 kHz, 2 ms latency (its digital
    /// low-pass); residuals after a calibration at rest: 0.1 deg/s and 5 mg of bias, 1 % scale,
    /// 0.5 % cross-axis.
    Mpu6050,
    /// An ICM-42688-P class part (TDK datasheet DS-000347 rev 1.8): gyro 0.0028 deg/s/sqrt(Hz)
    /// at +-2000 deg/s (16.4 counts per deg/s), accelerometer 70 ug/sqrt(Hz) at +-16 g
    /// (2048 counts per g), 1 kHz, 0.5 ms latency; residuals after a calibration at rest:
    /// 0.02 deg/s and 1 mg of bias, 0.3 % scale, 0.2 % cross-axis.
    Icm42688,
}

const G0: f64 = 9.80665;

impl Part {
    /// (gyro, accelerometer, output rate in Hz, latency in s).
    pub fn specs(self) -> (AxisSpec, AxisSpec, f64, f64) {
        let deg = frames::to_rad(1.0);
        match self {
            Part::Mpu6050 => (
                AxisSpec {
                    noise_density: 0.005 * deg,
                    bias: [0.1 * deg, -0.1 * deg, 0.05 * deg],
                    bias_walk: 0.002 * deg,
                    scale_factor: [0.01, -0.008, 0.005],
                    misalignment: [0.005, -0.004, 0.003],
                    range: 500.0 * deg,
                    resolution: deg / 65.5,
                },
                AxisSpec {
                    noise_density: 400e-6 * G0,
                    bias: [0.005 * G0, -0.004 * G0, 0.003 * G0],
                    bias_walk: 1e-4,
                    scale_factor: [0.01, 0.005, -0.008],
                    misalignment: [0.005, -0.004, 0.003],
                    range: 4.0 * G0,
                    resolution: G0 / 8192.0,
                },
                1000.0,
                0.002,
            ),
            Part::Icm42688 => (
                AxisSpec {
                    noise_density: 0.0028 * deg,
                    bias: [0.02 * deg, -0.015 * deg, 0.01 * deg],
                    bias_walk: 0.0005 * deg,
                    scale_factor: [0.003, -0.002, 0.002],
                    misalignment: [0.002, -0.0015, 0.001],
                    range: 2000.0 * deg,
                    resolution: deg / 16.4,
                },
                AxisSpec {
                    noise_density: 70e-6 * G0,
                    bias: [0.001 * G0, -0.0008 * G0, 0.0006 * G0],
                    bias_walk: 2e-5,
                    scale_factor: [0.003, 0.002, -0.002],
                    misalignment: [0.002, -0.0015, 0.001],
                    range: 16.0 * G0,
                    resolution: G0 / 2048.0,
                },
                1000.0,
                0.0005,
            ),
        }
    }
}

/// An IMU as a scene mounts it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSpec {
    /// Where it sits, body frame B, m (inside the cube).
    pub position: [f64; 3],
    /// Its axes in B: (alpha, beta, gamma) in deg, as for attitudes.
    pub orientation_deg: [f64; 3],
    /// A named part; `gyro`, `accel`, `rate_hz` and `latency_s` override its figures.
    pub part: Option<Part>,
    /// Gyro figures.
    pub gyro: Option<AxisSpec>,
    /// Accelerometer figures.
    pub accel: Option<AxisSpec>,
    /// Output rate, Hz.
    pub rate_hz: Option<f64>,
    /// Latency, s (rounded to whole physics steps).
    pub latency_s: Option<f64>,
}

impl ImuSpec {
    /// (gyro, accelerometer, output rate in Hz, latency in s), the part's figures under the
    /// overrides; a perfect sensor at every step without a part.
    pub fn resolved(&self, dt: f64) -> (AxisSpec, AxisSpec, f64, f64) {
        let (g, a, r, l) = self.part.map(Part::specs).unwrap_or((
            AxisSpec::default(),
            AxisSpec::default(),
            1.0 / dt,
            0.0,
        ));
        (
            self.gyro.unwrap_or(g),
            self.accel.unwrap_or(a),
            self.rate_hz.unwrap_or(r),
            self.latency_s.unwrap_or(l),
        )
    }
}

/// Samples between two steps of the bias random walk: the walk is slow, and a step of it over
/// n samples has the variance of n single steps.
const WALK_EVERY: u32 = 16;

/// One three-axis sensor at run time.
struct Axes {
    spec: AxisSpec,
    /// Scale and misalignment: what a true vector becomes before bias and noise.
    gain: Matrix3<f64>,
    drift: Vector3<f64>,
    noise: Stream,
    walk: Stream,
    /// Samples since the walk last stepped.
    since_walk: u32,
    /// Counts per unit (1 / resolution; 0: continuous).
    per_count: f64,
    /// Where readings saturate, unit: the range, or an int16 register's bounds where they come
    /// first (a datasheet's rounded sensitivity can put the range a count or so past them).
    low: f64,
    high: f64,
}

/// The largest count magnitude of a part's int16 register (its negative bound).
pub const REGISTER_COUNTS: f64 = 32768.0;

impl Axes {
    fn new(spec: AxisSpec, seed: u64, id: u64) -> Self {
        let scale = Matrix3::from_diagonal(&(Vector3::from(spec.scale_factor).add_scalar(1.0)));
        let tilt = Rotation3::from_scaled_axis(Vector3::from(spec.misalignment));
        let mut axes = Self {
            spec,
            gain: tilt.matrix() * scale,
            drift: Vector3::zeros(),
            noise: Stream::new(seed, id),
            walk: Stream::new(seed, id + 1),
            since_walk: 0,
            per_count: if spec.resolution > 0.0 {
                1.0 / spec.resolution
            } else {
                0.0
            },
            low: -spec.range,
            high: spec.range,
        };
        if spec.resolution > 0.0 {
            axes.low = axes.low.max(-REGISTER_COUNTS * spec.resolution);
            axes.high = axes.high.min((REGISTER_COUNTS - 1.0) * spec.resolution);
        }
        axes
    }

    /// A sample of the true `value` (sensor frame); `period` is the sampling period, s.
    fn sample(&mut self, value: &Vector3<f64>, period: f64) -> Vector3<f64> {
        let s = self.spec;
        let mut v = self.gain * value + Vector3::from(s.bias);
        if s.bias_walk > 0.0 {
            self.since_walk += 1;
            if self.since_walk == WALK_EVERY {
                self.since_walk = 0;
                let sd = s.bias_walk * (period * f64::from(WALK_EVERY)).sqrt();
                self.drift += Vector3::from_fn(|_, _| sd * self.walk.fast_normal());
            }
            v += self.drift;
        }
        if s.noise_density > 0.0 {
            let sd = s.noise_density / period.sqrt();
            v += Vector3::from_fn(|_, _| sd * self.noise.fast_normal());
        }
        v = v.map(|x| x.clamp(self.low, self.high));
        if self.per_count > 0.0 {
            v = v.map(|x| nearest(x * self.per_count) * s.resolution);
        }
        v
    }
}

/// The nearest whole number to `y` (ties to even) for |y| below 2^51, by plain arithmetic:
/// `f64::round` is a library call on the baseline x86-64 target, and an IMU rounds six
/// readings a step.
pub(crate) fn nearest(y: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    if y.abs() < 2_251_799_813_685_248.0 {
        (y + SHIFT) - SHIFT
    } else {
        y.round()
    }
}

/// One IMU's reading in its own frame: (gyro rad/s, specific force m/s^2).
pub type Reading = (Vector3<f64>, Vector3<f64>);

/// An IMU at run time.
pub struct Imu {
    /// Mounting point in B, m.
    pub position: Vector3<f64>,
    /// Its axes: v_sensor = to_sensor * v_body.
    pub to_sensor: Rotation3<f64>,
    /// Mounted along B (to_sensor is the identity): the rotations are skipped.
    aligned: bool,
    gyro: Axes,
    accel: Axes,
    /// Physics steps per sample, and steps left until the next one.
    every: u64,
    until_sample: u64,
    queue: VecDeque<Reading>,
    latency_steps: usize,
    period: f64,
}

impl Imu {
    /// The IMU for a physics step of `dt` (s), its noise seeded by `seed` and its index.
    pub fn new(spec: &ImuSpec, dt: f64, seed: u64, index: u64) -> Self {
        let (g, a, rate, latency) = spec.resolved(dt);
        let every = ((1.0 / (rate * dt)).round() as u64).max(1);
        let to_body =
            frames::quat_from_angles(&Vector3::from(spec.orientation_deg).map(frames::to_rad));
        Self {
            position: Vector3::from(spec.position),
            to_sensor: to_body.inverse().to_rotation_matrix(),
            aligned: spec.orientation_deg == [0.0; 3],
            gyro: Axes::new(g, seed, 200 + 4 * index),
            accel: Axes::new(a, seed, 202 + 4 * index),
            every,
            until_sample: 0,
            queue: VecDeque::new(),
            latency_steps: (latency / dt).round() as usize,
            period: every as f64 * dt,
        }
    }

    /// The reading the estimator gets this step from the true body rate `omega`, angular
    /// acceleration `omega_dot` (B) and the specific force of O `f_o` (B, m/s^2).
    pub fn read(
        &mut self,
        omega: &Vector3<f64>,
        omega_dot: &Vector3<f64>,
        f_o: &Vector3<f64>,
    ) -> Reading {
        if self.until_sample == 0 || self.queue.is_empty() {
            self.until_sample = self.every;
            let r = &self.position;
            let f = f_o + omega_dot.cross(r) + omega.cross(&omega.cross(r));
            let (omega, f) = if self.aligned {
                (*omega, f)
            } else {
                (self.to_sensor * omega, self.to_sensor * f)
            };
            let g = self.gyro.sample(&omega, self.period);
            let a = self.accel.sample(&f, self.period);
            self.queue.push_back((g, a));
        } else if let Some(last) = self.queue.back().copied() {
            self.queue.push_back(last);
        }
        self.until_sample -= 1;
        while self.queue.len() > self.latency_steps.saturating_add(1) {
            self.queue.pop_front();
        }
        self.queue[0]
    }

    /// The sampling period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// A reading in the sensor's axes turned into B.
    pub fn to_body(&self, v: &Vector3<f64>) -> Vector3<f64> {
        if self.aligned {
            *v
        } else {
            self.to_sensor.inverse_transform_vector(v)
        }
    }
}

impl Imu {
    /// One count of the gyro (rad/s) and of the accelerometer (m/s^2), where both quantise.
    pub fn lsb(&self) -> Option<(f64, f64)> {
        let (g, a) = (self.gyro.spec.resolution, self.accel.spec.resolution);
        (g > 0.0 && a > 0.0).then_some((g, a))
    }

    /// The sensor's axes turned into B, `None` when it is mounted along B.
    pub fn to_body_matrix(&self) -> Option<nalgebra::Matrix3<f64>> {
        (!self.aligned).then(|| self.to_sensor.inverse().into_inner())
    }

    /// A reading (sensor frame) as the part's registers hold it: int16 counts, gyro then
    /// accelerometer (zero for a sensor that does not quantise). A reading is already whole
    /// counts; beyond int16 the register saturates.
    pub fn counts(&self, reading: &Reading) -> [i16; 6] {
        let count = |x: f64, axes: &Axes| {
            nearest(x * axes.per_count).clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        };
        let (g, a) = reading;
        [
            count(g.x, &self.gyro),
            count(g.y, &self.gyro),
            count(g.z, &self.gyro),
            count(a.x, &self.accel),
            count(a.y, &self.accel),
            count(a.z, &self.accel),
        ]
    }
}
