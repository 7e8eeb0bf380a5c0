//! What the controller sees of the plant's state: the sensors, as a scene describes them.
//!
//! Three channels (attitude, body rates, wheel speeds), each with, in this order: a constant
//! bias and a bias random walk, Gaussian noise, quantisation (for the wheels, an encoder's
//! counts per revolution: the angle is counted and the speed is its difference over a step),
//! dropouts (the last value is held) and a delay of whole steps. Attitude figures are in
//! degrees, as a scene writes angles; rates and wheel speeds in rad/s.

use std::collections::VecDeque;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::{CubeState, frames};
use crate::numerics::random::Stream;

/// Turns the true state into the measurement the controller receives. `Send`, like the plant
/// and the controller, so that many rigs step in parallel.
pub trait Sensor: Send {
    /// What the controller reads this step, given the true state.
    fn measure(&mut self, truth: &CubeState) -> CubeState;
    /// The raw readings behind the last measurement, where there are any.
    fn raw(&self) -> Option<Raw> {
        None
    }
}

/// Raw readings of the first IMU, in body axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Raw {
    /// Gyro, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force, m/s^2.
    pub accel: Vector3<f64>,
}

/// A perfect sensor: the controller sees the true state.
#[derive(Debug, Default, Clone, Copy)]
pub struct Ideal;

impl Sensor for Ideal {
    fn measure(&mut self, truth: &CubeState) -> CubeState {
        *truth
    }
}

/// One sensor channel's imperfections (units of the channel: deg for the attitude, rad/s for
/// body rates and wheel speeds).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChannelSpec {
    /// Standard deviation of white Gaussian noise, per sample.
    pub noise: f64,
    /// Constant bias per axis.
    pub bias: [f64; 3],
    /// Bias random walk, per square root of a second.
    pub bias_walk: f64,
    /// Quantisation step (0: none).
    pub quantum: f64,
    /// Encoder counts per revolution (wheel speeds only).
    pub counts_per_rev: Option<u32>,
    /// Delay, whole physics steps.
    pub delay_steps: u32,
    /// Probability that a sample is lost (the last value is held), in [0, 1].
    pub dropout: f64,
}

impl ChannelSpec {
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }
}

/// The sensors of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSpec {
    /// Attitude estimate (alpha, beta, gamma), deg.
    pub attitude: ChannelSpec,
    /// Body rates (gyroscopes), rad/s.
    pub body_rates: ChannelSpec,
    /// Wheel speeds (encoders), rad/s.
    pub wheel_speeds: ChannelSpec,
}

impl SensorSpec {
    /// Whether this adds nothing to the true state.
    pub fn is_ideal(&self) -> bool {
        self.attitude.is_ideal() && self.body_rates.is_ideal() && self.wheel_speeds.is_ideal()
    }

    /// The channels with their names, as a scene writes them.
    pub fn channels(&self) -> [(&'static str, &ChannelSpec); 3] {
        [
            ("attitude", &self.attitude),
            ("body_rates", &self.body_rates),
            ("wheel_speeds", &self.wheel_speeds),
        ]
    }
}

/// One channel at run time.
struct Channel {
    spec: ChannelSpec,
    noise: Stream,
    walk: Stream,
    dropout: Stream,
    /// Accumulated random-walk bias.
    drift: Vector3<f64>,
    last: Option<Vector3<f64>>,
    delayed: VecDeque<Vector3<f64>>,
    /// Counted encoder angle of the previous step (wheels).
    previous_count: Option<Vector3<f64>>,
}

impl Channel {
    fn new(spec: ChannelSpec, seed: u64, channel: u64) -> Self {
        Self {
            spec,
            noise: Stream::new(seed, 100 + 3 * channel),
            walk: Stream::new(seed, 101 + 3 * channel),
            dropout: Stream::new(seed, 102 + 3 * channel),
            drift: Vector3::zeros(),
            last: None,
            delayed: VecDeque::with_capacity(spec.delay_steps as usize + 1),
            previous_count: None,
        }
    }

    /// The measurement of `value` this step; `dt` is the step, s.
    fn measure(&mut self, value: Vector3<f64>, dt: f64) -> Vector3<f64> {
        let s = self.spec;
        if s.is_ideal() {
            return value;
        }
        let mut v = value + Vector3::from(s.bias);
        if s.bias_walk > 0.0 {
            let sd = s.bias_walk * dt.sqrt();
            self.drift += Vector3::from_fn(|_, _| sd * self.walk.normal());
            v += self.drift;
        }
        if s.noise > 0.0 {
            v += Vector3::from_fn(|_, _| s.noise * self.noise.normal());
        }
        if s.quantum > 0.0 {
            v = v.map(|x| (x / s.quantum).round() * s.quantum);
        }
        if s.dropout > 0.0 && self.dropout.uniform() < s.dropout {
            v = self.last.unwrap_or(v);
        }
        self.last = Some(v);
        self.delayed.push_back(v);
        if self.delayed.len() > s.delay_steps as usize + 1 {
            self.delayed.pop_front();
        }
        // Before the first measurement has passed through, the first one is held.
        self.delayed[0]
    }

    /// Encoder speeds: the counted angle's difference over the step, then the rest.
    fn measure_encoder(
        &mut self,
        speed: Vector3<f64>,
        angle: Vector3<f64>,
        dt: f64,
        counts: u32,
    ) -> Vector3<f64> {
        let count = std::f64::consts::TAU / f64::from(counts);
        let counted = angle.map(|a| (a / count).floor() * count);
        let previous = self
            .previous_count
            .unwrap_or_else(|| (angle - speed * dt).map(|a| (a / count).floor() * count));
        self.previous_count = Some(counted);
        self.measure((counted - previous) / dt, dt)
    }
}

/// The scene's sensors at run time.
pub struct SensorChain {
    dt: f64,
    attitude: Channel,
    body_rates: Channel,
    wheel_speeds: Channel,
}

impl SensorChain {
    /// Sensors from a scene's spec; `seed` derives every noise stream.
    pub fn new(spec: &SensorSpec, seed: u64, dt: f64) -> Self {
        Self {
            dt,
            attitude: Channel::new(spec.attitude, seed, 0),
            body_rates: Channel::new(spec.body_rates, seed, 1),
            wheel_speeds: Channel::new(spec.wheel_speeds, seed, 2),
        }
    }
}

impl Sensor for SensorChain {
    fn measure(&mut self, truth: &CubeState) -> CubeState {
        let mut m = *truth;
        if !self.attitude.spec.is_ideal() {
            let angles = truth.angles().map(frames::to_deg);
            let seen = self.attitude.measure(angles, self.dt);
            m.q = frames::quat_from_angles(&seen.map(frames::to_rad));
        }
        m.omega = self.body_rates.measure(truth.omega, self.dt);
        m.wheel_speed = match self.wheel_speeds.spec.counts_per_rev {
            Some(n) => {
                self.wheel_speeds
                    .measure_encoder(truth.wheel_speed, truth.wheel_angle, self.dt, n)
            }
            None => self.wheel_speeds.measure(truth.wheel_speed, self.dt),
        };
        m
    }
}
