//! A discrete parallel PID per attitude axis with a filtered derivative and a clamped integral.
//!
//! For each axis, with e = reference - angle (rad; yaw wrapped to the short way round):
//! u = kp e + I + kd d, I += ki e dt clamped to +-i_limit, and d the derivative of e through a
//! first-order filter of time constant tf. u is the body torque about x_B, y_B or z_B (N m).

use cubli_control::pid::{self, PidGains};
use cubli_control::{Measured, Real};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::reference::Reference;
use super::{Command, Controller, Telemetry};
use crate::model::CubeState;

/// Gains per axis (alpha, beta, gamma).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidSettings {
    /// Proportional gains, N m/rad.
    pub kp: [f64; 3],
    /// Integral gains, N m/(rad s).
    pub ki: [f64; 3],
    /// Derivative gains, N m s/rad.
    pub kd: [f64; 3],
    /// Derivative filter time constant, s (0: the raw difference).
    pub tf: f64,
    /// Anti-windup: the integral term is clamped to this magnitude, N m.
    pub i_limit: f64,
}

impl Default for PidSettings {
    /// Hand-set gains: a critically damped PD about each axis (natural frequency about
    /// 20 rad/s) with a small integral. Moderate, so they suit any scene; the shipped scenes
    /// carry gains tuned from these with `cubli tune --from-defaults`.
    fn default() -> Self {
        Self {
            kp: [16.0, 16.0, 4.0],
            ki: [2.0, 2.0, 0.5],
            kd: [1.3, 1.3, 0.4],
            tf: 0.002,
            i_limit: 0.5,
        }
    }
}

impl PidSettings {
    /// The gains as the control crate takes them.
    pub fn gains(&self) -> PidGains<f64> {
        PidGains {
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
            tf: self.tf,
            i_limit: self.i_limit,
        }
    }
}

/// What the control crate's controllers read of `measured` with the control period `dt` (s),
/// in `T`: the attitude angles (computed in `T` from the attitude rounded to it, as a board
/// computes them from its estimate), body rates and wheel speeds.
pub(crate) fn reading<T: Real>(measured: &CubeState, dt: f64) -> Measured<T> {
    Measured::from_attitude(
        &measured.q.cast::<T>(),
        measured.omega.map(T::of),
        measured.wheel_speed.map(T::of),
        T::of(dt),
    )
}

/// The reference at time `t` (s), in `T`.
pub(crate) fn target<T: Real>(reference: &Reference, t: f64) -> Vector3<T> {
    reference.at(t).map(T::of)
}

/// The conventional PID, one loop per attitude axis, on the tilt error: the control crate's in
/// `T`, with the scene's reference.
pub struct Pid<T = f64> {
    pid: pid::Pid<T>,
    reference: Reference,
}

impl<T: Real> Pid<T> {
    /// A controller with these gains and attitude reference.
    pub fn new(settings: PidSettings, reference: Reference) -> Self {
        Self {
            pid: pid::Pid::new(settings.gains().cast()),
            reference,
        }
    }
}

impl<T: Real> Controller for Pid<T> {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let m = reading(measured, dt);
        let u = self.pid.update(&m, &target(&self.reference, measured.t));
        Command::BodyTorque(u.map(T::to_f64))
    }

    fn telemetry(&self) -> Option<Telemetry> {
        Some(self.pid.telemetry().to_f64())
    }
}
