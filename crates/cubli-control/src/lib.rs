//! The cube's controllers as they run on the robot and in the simulator: one source, generic
//! over the scalar ([`Real`]: `f32` on a Cortex-M4F, `f64` in the simulator), `#![no_std]`,
//! no allocation, no `unsafe` (but for the square root intrinsic with the `intrinsics` feature).
//!
//! | item | what it is | reads | returns | bytes (f32 / f64) |
//! |---|---|---|---|---|
//! | [`pid::Pid`] | the conventional PID per axis | [`Measured`], reference (rad) | body torque, N m | 164 / 328 |
//! | [`fuzzy_pid::FuzzyPid`] | the paper's fuzzy self-tuning PID | the same | body torque, N m | 2584 / 4848 with its engine |
//! | [`lqr::Lqr`] | u = -K x on the linearised corner balance | the same | body torque, N m | 192 / 384 |
//! | [`nonlinear::Nonlinear`] | backstepping on the total angular momentum, stable almost everywhere | the same | body torque, N m | 200 / 400 |
//! | [`allocation`] | body torque to wheel volts within the supply and driver limits | torque, wheel speeds | volts | none |
//! | [`edge::EdgeBalance`] | the PID, fuzzy PID or LQR on the angle about an edge | [`edge::EdgeMeasured`] | torque about the edge, N m | as the corner's law |
//! | [`estimator::Estimator`] | Mahony's complementary filter (ki = 0: the plain complementary filter) | fused gyro rate, specific force | attitude, bias-corrected rate | 36 / 72 |
//! | [`encoder`] | wheel speeds from counts: a window of periods, or the time between edges | counts, edge times | rad/s | window 1.6 kB |
//! | [`jump::Supervisor`] | the jump-up's stages, spin-ups and brakes | [`jump::JumpMeasured`] | volts, brakes, or the law to run | 144 / 272 |
//! | [`counts::Counts`] | the sensors' front end: IMU register counts into B, fused; encoder counts into speeds | int16 counts per IMU, encoder counts | gyro, specific force, wheel speeds | 2024 / 2456 |
//! | [`estimator::fuse`] | several IMUs: gyros averaged, the corner's specific force as the accelerometers' intercept | IMU samples, weights | gyro, specific force | none |
//! | [`turn::Heading`] | the minimum-jerk yaw reference of a turn on the corner | time, s | heading, rad | 16 / 32 |
//! | [`recovery::Recovery`] | full voltage against the unstable mode, yaw free, above a divergence | [`Measured`] | volts, or the balance law's turn | 88 / 176 |
//! | [`fuzzy::Engine`] | the Mamdani rule base (exact centroid, sampled, weighted average) | scaled e, ec | dkp, dki, dkd | 2344 / 4384 |
//!
//! The four corner laws are each a [`Law`], so a caller holds any of them the same way.
//! With the `serde` feature, [`pid::PidGains`] is (de)serializable, every field defaulted.
//!
//! (Sizes as `tests/sizes.rs` measures them. The exact centroid of a rule base whose sets form
//! a chain, as the paper's do, is in closed form and needs no scratch; of any other, up to
//! 3 kB of stack in f64 when more than four output sets fire, 0.6 kB otherwise.)
//!
//! No update panics: float arithmetic does not, every index is a constant or bounded by a
//! check made when the object was built (a rule naming a missing term, more than
//! [`fuzzy::MAX_TERMS`] terms, a universe that is not a range are refused then, with a
//! [`fuzzy::FuzzyError`]), and inputs outside the fuzzy universes are clamped onto them. The
//! caller keeps `dt` positive and the gains finite; the simulator's scene validation does.
//!
//! A firmware main loop, at 1 kHz:
//!
//! ```
//! use cubli_control::allocation::{Drive, volts_for_body_torque};
//! use cubli_control::fuzzy::{Defuzz, Inference, paper};
//! use cubli_control::fuzzy_pid::{FuzzyPid, FuzzyPidGains};
//! use cubli_control::pid::PidGains;
//! use cubli_control::{Law, Measured};
//! use nalgebra::{Matrix3, Vector3};
//!
//! let base = PidGains { kp: [16.0f32; 3], ki: [2.0; 3], kd: [1.3; 3], tf: 0.002, i_limit: 0.5 };
//! let gains = FuzzyPidGains { base, ke: [69.0; 3], kec: [6.0; 3], ku_p: [1.0; 3],
//!     ku_i: [5.0; 3], ku_d: [0.1; 3] };
//! let mut ctrl = FuzzyPid::new(gains, Inference { engine: paper::<f32>(), defuzz: Defuzz::Centroid });
//! let drive = Drive { a: Matrix3::identity(), rm: 1.9, kt: 0.0335, kb: 0.0335, v_max: 12.0, i_max: None };
//! for _tick in 0..3 {
//!     // On the robot: the estimator's attitude and rates, the encoders' wheel speeds.
//!     let m = Measured { angles: Vector3::new(0.01, -0.02, 0.0), omega: Vector3::zeros(),
//!         wheel_speed: Vector3::zeros(), dt: 1e-3 };
//!     let torque = ctrl.update(&m, &Vector3::zeros());
//!     let volts = volts_for_body_torque(&drive, &torque, &m.wheel_speed, None);
//!     // Write `volts` to the three motor drivers' PWM.
//!     assert!(volts.iter().all(|v| v.abs() <= 12.0));
//! }
//! ```

#![no_std]
#![deny(unsafe_code)]
#![cfg_attr(
    feature = "intrinsics",
    feature(core_intrinsics),
    allow(internal_features)
)]
#![warn(missing_docs)]

#[cfg(not(any(feature = "std", feature = "libm")))]
compile_error!(
    "cubli-control needs its float functions from somewhere: the `libm` feature (a target \
     without std, such as thumbv7em-none-eabihf) or `std`"
);

#[cfg(test)]
extern crate std;

pub mod allocation;
pub mod counts;
pub mod edge;
pub mod encoder;
pub mod estimator;
pub mod fuzzy;
pub mod fuzzy_pid;
pub mod jump;
pub mod lqr;
pub mod nonlinear;
pub mod pid;
mod real;
pub mod recovery;
pub mod turn;

use nalgebra::{UnitQuaternion, Vector3};

pub use real::Real;

/// The attitude angles (alpha, beta, gamma), rad, of a body-to-world rotation `q`:
/// R = Rz(gamma) Ry(beta) Rx(alpha), beta in [-pi/2, pi/2]; what a law reads of an estimator's
/// quaternion (the simulator's angles are this function in f64).
pub fn attitude_angles<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    let one = T::one();
    let beta = (-m[(2, 0)]).clamp(-one, one).asin_portable();
    let alpha = m[(2, 1)].atan2_portable(m[(2, 2)]);
    let gamma = m[(1, 0)].atan2_portable(m[(0, 0)]);
    Vector3::new(alpha, beta, gamma)
}

/// What a controller reads each step: what the estimator and the encoders give on the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured<T> {
    /// Attitude angles (alpha, beta, gamma) of the paper, rad.
    pub angles: Vector3<T>,
    /// Body rates about x_B, y_B, z_B, rad/s.
    pub omega: Vector3<T>,
    /// Wheel speeds relative to the cube, rad/s.
    pub wheel_speed: Vector3<T>,
    /// The control period, s (positive).
    pub dt: T,
}

impl<T: Real> Measured<T> {
    /// What a law reads of the attitude `q`, body rate `omega` (rad/s) and wheel speeds
    /// (rad/s) with the control period `dt` (s): the angles computed in `T` from `q`.
    pub fn from_attitude(
        q: &UnitQuaternion<T>,
        omega: Vector3<T>,
        wheel_speed: Vector3<T>,
        dt: T,
    ) -> Self {
        Self {
            angles: attitude_angles(q),
            omega,
            wheel_speed,
            dt,
        }
    }
}

/// A balance law on the corner: each step, the body torque towards a reference attitude from
/// what is measured. The PID, the fuzzy PID and the LQR are three, so a caller (the
/// simulator's loop, a firmware's) holds any of them the same way.
pub trait Law<T: Real> {
    /// The law's name: "pid", "fuzzy-pid", "lqr".
    const NAME: &'static str;

    /// The body torque (N m) for the step that starts at `m`, towards the attitude
    /// `reference` (rad).
    fn update(&mut self, m: &Measured<T>, reference: &Vector3<T>) -> Vector3<T>;

    /// The internals of the last update.
    fn telemetry(&self) -> &Telemetry<T>;
}

/// What a feedback controller reports about its last update, for logs and plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry<T> {
    /// Attitude errors e (reference - angle) per axis, rad.
    pub error: Vector3<T>,
    /// Error rates ec per axis, rad/s.
    pub error_rate: Vector3<T>,
    /// (kp, ki, kd) per axis in force at this step.
    pub gains: [[T; 3]; 3],
}

impl<T: Real> Default for Telemetry<T> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<T: Real> Telemetry<T> {
    /// The same figures in f64 (exact).
    pub fn to_f64(&self) -> Telemetry<f64> {
        let w = |v: &Vector3<T>| v.map(T::to_f64);
        Telemetry {
            error: w(&self.error),
            error_rate: w(&self.error_rate),
            gains: self.gains.map(|g| g.map(T::to_f64)),
        }
    }

    /// All zero.
    pub fn zero() -> Self {
        Self {
            error: Vector3::zeros(),
            error_rate: Vector3::zeros(),
            gains: [[T::zero(); 3]; 3],
        }
    }
}
