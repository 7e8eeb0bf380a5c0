//! A discrete parallel PID per attitude axis with a filtered derivative and a clamped integral.
//!
//! For each axis, with e = reference - angle (rad; yaw wrapped to the short way round):
//! u = kp e + I + kd d, I += ki e dt clamped to +-i_limit, and d the derivative of e through a
//! first-order filter of time constant tf. u is the body torque about x_B, y_B or z_B (N m).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::reference::{Reference, wrap_angle};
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

/// Error, filtered error rate and integral state of one axis.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct AxisState {
    last_error: Option<f64>,
    pub(crate) rate: f64,
    pub(crate) integral: f64,
}

impl AxisState {
    /// Updates the filtered derivative with the new error; returns it (rad/s).
    pub(crate) fn update_rate(&mut self, error: f64, dt: f64, tf: f64) -> f64 {
        let raw = match self.last_error {
            Some(last) => (error - last) / dt,
            None => 0.0,
        };
        self.last_error = Some(error);
        self.rate = (tf * self.rate + dt * raw) / (tf + dt);
        self.rate
    }

    /// Adds ki e dt to the integral term and clamps it; returns it (N m).
    pub(crate) fn integrate(&mut self, ki: f64, error: f64, dt: f64, limit: f64) -> f64 {
        self.integral = (self.integral + ki * error * dt).clamp(-limit, limit);
        self.integral
    }
}

/// Errors of the three axes, rad: reference minus measured angle, yaw wrapped.
pub(crate) fn attitude_error(reference: &Reference, measured: &CubeState) -> Vector3<f64> {
    (reference.at(measured.t) - measured.angles()).map(wrap_angle)
}

/// The conventional PID, one loop per attitude axis, on the tilt error.
pub struct Pid {
    settings: PidSettings,
    reference: Reference,
    axes: [AxisState; 3],
    telemetry: Telemetry,
}

impl Pid {
    /// A controller with these gains and attitude reference.
    pub fn new(settings: PidSettings, reference: Reference) -> Self {
        Self {
            settings,
            reference,
            axes: [AxisState::default(); 3],
            telemetry: Telemetry::default(),
        }
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let s = &self.settings;
        let e = attitude_error(&self.reference, measured);
        let mut u = Vector3::zeros();
        for k in 0..3 {
            let axis = &mut self.axes[k];
            let d = axis.update_rate(e[k], dt, s.tf);
            let i = axis.integrate(s.ki[k], e[k], dt, s.i_limit);
            u[k] = s.kp[k] * e[k] + i + s.kd[k] * d;
            self.telemetry.error[k] = e[k];
            self.telemetry.error_rate[k] = d;
            self.telemetry.gains[k] = [s.kp[k], s.ki[k], s.kd[k]];
        }
        Command::BodyTorque(u)
    }

    fn telemetry(&self) -> Option<&Telemetry> {
        Some(&self.telemetry)
    }
}
