//! Real sensing: IMUs, wheel encoders and an attitude estimator between the plant and the
//! controller (scene field `sensors`; without it the controller reads the state as before).
//!
//! Each step the true state's body rate, its change over the last step (the angular
//! acceleration) and the corner's acceleration give every IMU its gyro rate and specific force
//! (imu.rs); the encoders count the wheel angles (encoder.rs); the estimator turns the IMU
//! readings into an attitude and a bias-corrected rate (estimator.rs). The controller gets a
//! state with the estimated attitude and rate and the encoders' wheel speeds; position and
//! velocity stay the true ones (nothing measures them). The estimator starts from the true
//! attitude, as after a calibration at rest.
//!
//! The [`Sensor`] trait is what the simulation loop reads through: the noisy state of a scene's
//! `sensor` field (state.rs), real sensing, or the ideal state.

mod counting;
pub(crate) mod encoder;
pub(crate) mod estimator;
pub(crate) mod imu;
mod state;

use cubli_control::counts::{self, CountedImu, Counts, Fusion, ImuCounts};
use cubli_control::estimator::{ImuSample, fuse};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::Precision;

use crate::model::{CubeState, Model};
pub use counting::{CountingSensor, CountsSlot};
pub use encoder::SpeedFrom;
pub use encoder::{EncoderSpec, Encoders};
pub use estimator::intercept_weights;
pub use estimator::{Estimator, EstimatorSpec};
pub use imu::{AxisSpec, Part};
pub use imu::{Imu, ImuSpec};
pub use state::{Ideal, Raw, Sensor, SensorChain, SensorSpec};

/// The sensors and the estimator of a scene.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingSpec {
    /// The IMUs on the cube.
    pub imus: Vec<ImuSpec>,
    /// Wheel encoders; the true speeds when absent.
    pub encoders: Option<EncoderSpec>,
    /// The attitude estimator.
    pub estimator: EstimatorSpec,
}

/// Six IMUs of one part at the face centres, axes along B (the ETH Cubli carries one per face).
pub fn one_per_face(model: &Model, part: imu::Part) -> Vec<ImuSpec> {
    let mut out = Vec::new();
    for j in 0..3 {
        for sign in [-1.0, 1.0] {
            let p = model.r_c + sign * model.side / 2.0 * model.a.column(j);
            out.push(ImuSpec {
                position: p.into(),
                part: Some(part),
                ..ImuSpec::default()
            });
        }
    }
    out
}

/// The sensing chain at run time.
pub struct Sensing {
    gravity: Vector3<f64>,
    dt: f64,
    /// 1 / dt and 1 / the number of IMUs (the loop runs every step: no divisions there).
    inv_dt: f64,
    inv_count: f64,
    imus: Vec<Imu>,
    /// Intercept weights for the multi-accelerometer estimate.
    weights: Option<Vec<f64>>,
    encoders: Option<Encoders>,
    estimator: Estimator,
    spec: EstimatorSpec,
    last: Option<CubeState>,
    raw: Option<Raw>,
    /// This step's samples in B, one per IMU (kept to reuse its room).
    samples: Vec<ImuSample<f64>>,
    /// This step's readings in each IMU's own axes.
    in_sensor: Vec<imu::Reading>,
    /// With `precision: F32` and sensors that give counts: the front end a robot's firmware
    /// runs on them (the fused reading and the wheel speeds computed from the counts in f32).
    front: Option<Counts<f32>>,
}

/// What sensors that count give a firmware: how its front end turns the counts into readings.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontEnd {
    /// Each IMU's counts and axes.
    pub imus: Vec<CountedImu<f32>>,
    /// How the IMUs are fused.
    pub fusion: Fusion<f32>,
    /// One encoder count, rad.
    pub count_angle: f32,
    /// The encoders' window, steps.
    pub window: usize,
}

impl FrontEnd {
    /// The front end at run time, for a physics step of `dt` s.
    pub fn build(&self, dt: f64) -> Counts<f32> {
        Counts::new(
            &self.imus,
            self.fusion,
            self.count_angle,
            self.window,
            dt as f32,
        )
        .expect("a front end of sensors that count is within the bounds")
    }
}

/// One step's counts: every IMU's registers and the encoders'.
#[derive(Debug, Clone, PartialEq)]
pub struct CountedReading {
    /// One per IMU, in the scene's order.
    pub imus: Vec<ImuCounts>,
    /// The wheel encoders' counts.
    pub wheels: [i64; 3],
    /// The counted wheel angles, rad.
    pub wheel_angle: Vector3<f64>,
    /// The wheel speeds the host's encoder model makes of the counts (f64), rad/s.
    pub wheel_speed: Vector3<f64>,
}

impl Sensing {
    /// The chain of `spec` for `model` at step `dt` (s); noise streams from `seed`.
    /// `initial` is where the estimator starts; it computes in `precision`.
    pub fn new(
        spec: &SensingSpec,
        model: &Model,
        dt: f64,
        seed: u64,
        initial: &CubeState,
        precision: Precision,
    ) -> Self {
        let imus: Vec<Imu> = spec
            .imus
            .iter()
            .enumerate()
            .map(|(k, s)| Imu::new(s, dt, seed, k as u64))
            .collect();
        let weights = match spec.estimator {
            EstimatorSpec::MultiAccel { .. } => {
                estimator::intercept_weights(&imus.iter().map(|i| i.position).collect::<Vec<_>>())
            }
            _ => None,
        };
        let mut sensing = Self {
            gravity: model.gravity_world(),
            dt,
            inv_dt: 1.0 / dt,
            inv_count: 1.0 / imus.len().max(1) as f64,
            imus,
            weights,
            encoders: spec.encoders.map(|e| Encoders::new(e, dt)),
            estimator: Estimator::new(&spec.estimator, initial.q, precision),
            spec: spec.estimator,
            last: None,
            raw: None,
            samples: Vec::with_capacity(spec.imus.len()),
            in_sensor: Vec::with_capacity(spec.imus.len()),
            front: None,
        };
        if precision == Precision::F32 {
            sensing.front = sensing.front_end().map(|f| f.build(dt));
        }
        sensing
    }

    /// The front end a firmware runs on these sensors' counts, where they give counts: every
    /// IMU quantises both its gyro and its accelerometer (at most eight IMUs) and the
    /// encoders count over a window.
    pub fn front_end(&self) -> Option<FrontEnd> {
        if self.imus.is_empty() || self.imus.len() > counts::MAX_IMUS {
            return None;
        }
        let encoders = self.encoders.as_ref()?;
        let window = encoders.window()?;
        let imus = self
            .imus
            .iter()
            .map(|imu| {
                let (g, a) = imu.lsb()?;
                Some(CountedImu {
                    gyro_lsb: g as f32,
                    accel_lsb: a as f32,
                    to_body: imu.to_body_matrix().map(|m| m.cast::<f32>()),
                })
            })
            .collect::<Option<Vec<_>>>()?;
        let fusion = match (&self.spec, &self.weights) {
            (EstimatorSpec::MultiAccel { .. }, Some(w)) => {
                let mut all = [0.0f32; counts::MAX_IMUS];
                for (o, x) in all.iter_mut().zip(w) {
                    *o = *x as f32;
                }
                Fusion::Intercept(all)
            }
            (EstimatorSpec::MultiAccel { .. }, None) => Fusion::GyroOnly,
            _ => Fusion::First,
        };
        Some(FrontEnd {
            imus,
            fusion,
            count_angle: encoders.count_angle() as f32,
            window,
        })
    }

    /// This step's counts of `truth` (the IMUs and encoders move on a step).
    pub fn read_counts(&mut self, truth: &CubeState) -> CountedReading {
        self.readings(truth);
        self.last = Some(*truth);
        let imus = self
            .imus
            .iter()
            .zip(&self.in_sensor)
            .map(|(imu, r)| imu.counts(r))
            .collect();
        let (wheels, (wheel_angle, wheel_speed)) = match &mut self.encoders {
            Some(e) => (e.counts(&truth.wheel_angle), e.read(&truth.wheel_angle)),
            None => ([0; 3], (truth.wheel_angle, truth.wheel_speed)),
        };
        CountedReading {
            imus,
            wheels,
            wheel_angle,
            wheel_speed,
        }
    }

    /// The gyro rate and the specific force of a point at rest (B) the estimator uses this
    /// step, from the IMUs' readings of `truth`.
    fn readings(&mut self, truth: &CubeState) -> (Vector3<f64>, Option<Vector3<f64>>) {
        let (omega_dot, a_o) = match &self.last {
            Some(l) => (
                (truth.omega - l.omega) * self.inv_dt,
                (truth.velocity - l.velocity) * self.inv_dt,
            ),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let f_o = truth.q.inverse_transform_vector(&(a_o - self.gravity));
        self.samples.clear();
        self.in_sensor.clear();
        for imu in self.imus.iter_mut() {
            let (g, a) = imu.read(&truth.omega, &omega_dot, &f_o);
            self.in_sensor.push((g, a));
            let sample = ImuSample {
                gyro: imu.to_body(&g),
                accel: imu.to_body(&a),
            };
            self.samples.push(sample);
        }
        if let Some(first) = self.samples.first() {
            self.raw = Some(Raw {
                gyro: first.gyro,
                accel: first.accel,
            });
        }
        let multi = matches!(self.spec, EstimatorSpec::MultiAccel { .. });
        let (gyro, force) = match (&self.weights, multi) {
            (Some(w), true) => fuse(&self.samples, Some(w), self.inv_count),
            // Accelerometers that do not span space give no vertical (validation refuses them).
            (None, true) => (fuse(&self.samples, None, self.inv_count).0, None),
            _ => fuse(&self.samples, None, self.inv_count),
        };
        let gyro = if self.imus.is_empty() {
            truth.omega
        } else {
            gyro
        };
        (gyro, force)
    }
}

/// What the sensors give at one step, before the estimator: the fused IMU reading and the
/// encoders' wheel angles and speeds (the true ones without encoders).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The fused gyro rate, B, rad/s.
    pub gyro: Vector3<f64>,
    /// The fused specific force of a point at rest, B, m/s^2 (none: no vertical measured).
    pub force: Option<Vector3<f64>>,
    /// Wheel angles, rad.
    pub wheel_angle: Vector3<f64>,
    /// Wheel speeds, rad/s.
    pub wheel_speed: Vector3<f64>,
}

impl Sensing {
    /// The sensors' reading of `truth`, for an estimator elsewhere (a board in the loop).
    pub fn read(&mut self, truth: &CubeState) -> Reading {
        let (gyro, force) = self.readings(truth);
        self.last = Some(*truth);
        let (wheel_angle, wheel_speed) = match &mut self.encoders {
            Some(e) => e.read(&truth.wheel_angle),
            None => (truth.wheel_angle, truth.wheel_speed),
        };
        Reading {
            gyro,
            force,
            wheel_angle,
            wheel_speed,
        }
    }

    /// The estimator's settings.
    pub fn estimator(&self) -> &EstimatorSpec {
        &self.spec
    }
}

impl Sensor for Sensing {
    fn raw(&self) -> Option<Raw> {
        self.raw
    }

    fn measure(&mut self, truth: &CubeState) -> CubeState {
        if self.front.is_some() {
            let c = self.read_counts(truth);
            let front = self.front.as_mut().expect("checked");
            let (gyro, force, speed) = front.reading(&c.imus, c.wheels);
            let force = force.map(|f| f.cast::<f64>());
            let (q, rate) = self
                .estimator
                .update(&gyro.cast::<f64>(), force.as_ref(), self.dt);
            let mut m = *truth;
            m.q = q;
            m.omega = rate;
            m.wheel_angle = c.wheel_angle;
            m.wheel_speed = speed.cast::<f64>();
            return m;
        }
        let r = self.read(truth);
        let (q, rate) = self.estimator.update(&r.gyro, r.force.as_ref(), self.dt);
        let mut m = *truth;
        m.q = q;
        m.omega = rate;
        m.wheel_angle = r.wheel_angle;
        m.wheel_speed = r.wheel_speed;
        m
    }
}
