//! The paper's Lagrangian model (eq. 11) in the form derived from its own T, V and eqs. (5),
//! (6), (8) (the printed equation has misprints), in coordinates (alpha, beta, gamma,
//! theta_A, theta_B, theta_C), RK4:
//!
//! ```text
//!     (diag(Iy, Ix, Iz) - Iw 1) q'' = -Tbf tau + (m g l sin a cos b, m g l cos a sin b, 0)
//!     theta'' = tau / Iw - Tbf^T q''
//! ```
//!
//! The model reads (alpha', beta', gamma') as the body rates and drops w x H, so this plant
//! reports `omega = q'`. Its linearisation about upright equals the exact model's.
//!
//! The model has no place for external forces or a turned gravity; they enter through its own
//! reading of q' as the body rates: an external torque about O in B (and the change of the
//! gravity torque r_c x m R^T (g - g_0) when the floor tilts) is added to the right-hand side
//! of the q'' equation, and an impulse changes q' by the inverse of its inertia times
//! p x R^T J. That is exact to first order about upright, like the model itself.

use nalgebra::{Matrix3, Vector3};

use super::{BuildError, Plant, PlantConfig, PlantInput, PlantKind, lock};
use crate::model::{CubeState, Model, MotorOutput, Support, frames};
use crate::numerics::rk4;

/// State layout: angles (3), angle rates (3), wheel angles (3), wheel speeds (3), motor work,
/// external work.
const N: usize = 14;

/// The paper's Lagrangian model (eq. 11 as corrected), integrated with RK4.
pub struct PaperPlant {
    model: Model,
    dt: f64,
    t: f64,
    x: [f64; N],
    /// Inverse of diag(Iy - Iw, Ix - Iw, Iz - Iw).
    inertia_inv: Matrix3<f64>,
    /// Rotors seized at the last step.
    seized: [bool; 3],
}

impl PaperPlant {
    /// The plant for this configuration (corner pivot only).
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        if config.support != Support::Pivot {
            return Err(BuildError::Unsupported {
                plant: "paper",
                support: config.support.name(),
                why: "the paper's Lagrangian model describes the corner balance only",
            });
        }
        let s = &config.initial;
        let angles = s.angles();
        let p = &config.model.params;
        let inertia_inv = Matrix3::from_diagonal(&Vector3::new(
            1.0 / (p.iy - p.iw),
            1.0 / (p.ix - p.iw),
            1.0 / (p.iz - p.iw),
        ));
        let mut x = [0.0; N];
        x[0..3].copy_from_slice(angles.as_slice());
        x[3..6].copy_from_slice(s.omega.as_slice());
        x[6..9].copy_from_slice(s.wheel_angle.as_slice());
        x[9..12].copy_from_slice(s.wheel_speed.as_slice());
        Ok(Self {
            model: config.model.clone(),
            dt: config.dt,
            t: s.t,
            x,
            inertia_inv,
            seized: [false; 3],
        })
    }

    /// Angle and wheel accelerations (q'', theta'') of eq. (11) for rotor torques `tau`, N m.
    pub fn accelerations(
        &self,
        angles: &Vector3<f64>,
        tau: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let p = &self.model.params;
        let (a, b) = (angles.x, angles.y);
        let mgl = p.m * p.g * p.l;
        let gravity = Vector3::new(mgl * a.sin() * b.cos(), mgl * a.cos() * b.sin(), 0.0);
        let q_dd = self.inertia_inv * (gravity - self.model.a * tau);
        let theta_dd = tau / p.iw - self.model.a.transpose() * q_dd;
        (q_dd, theta_dd)
    }

    /// The external torque about O in B that the model takes from `input` at `angles`:
    /// the wrench and the change of the gravity torque; `None` when nothing acts.
    fn external(&self, input: &PlantInput, angles: &Vector3<f64>) -> Option<Vector3<f64>> {
        let nominal = self.model.gravity_world();
        if input.wrench.is_zero() && input.gravity == nominal {
            return None;
        }
        let q = frames::quat_from_angles(angles);
        let extra_gravity =
            q.inverse_transform_vector(&(input.gravity - nominal)) * self.model.params.m;
        Some(input.wrench.torque_about_pivot_body(&q) + self.model.r_c.cross(&extra_gravity))
    }

    fn derivative(&self, input: &PlantInput, x: &[f64; N]) -> [f64; N] {
        let angles = Vector3::new(x[0], x[1], x[2]);
        let rates = Vector3::new(x[3], x[4], x[5]);
        let wheel_speed = Vector3::new(x[9], x[10], x[11]);
        let mut tau = input.motors.drive(&input.volts, &wheel_speed).torque;
        let (mut q_dd, mut theta_dd) = self.accelerations(&angles, &tau);
        let external = self.external(input, &angles);
        if let Some(t) = &external {
            let extra = self.inertia_inv * t;
            q_dd += extra;
            theta_dd -= self.model.a.transpose() * extra;
        }
        if input.motors.seized.contains(&true) {
            let a = &self.model.a;
            let iw = self.model.params.iw;
            let held = lock::torques(&self.inertia_inv, a, iw, &input.motors.seized, &theta_dd);
            let dq = -(self.inertia_inv * (a * held));
            q_dd += dq;
            theta_dd += held / iw - a.transpose() * dq;
            tau += held;
        }
        let mut d = [0.0; N];
        d[0..3].copy_from_slice(&x[3..6]);
        d[3..6].copy_from_slice(q_dd.as_slice());
        d[6..9].copy_from_slice(&x[9..12]);
        d[9..12].copy_from_slice(theta_dd.as_slice());
        d[12] = tau.dot(&wheel_speed);
        d[13] = external.map(|t| t.dot(&rates)).unwrap_or(0.0);
        d
    }
}

impl Plant for PaperPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Paper
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn state(&self) -> CubeState {
        let x = &self.x;
        CubeState {
            t: self.t,
            q: frames::quat_from_angles(&Vector3::new(x[0], x[1], x[2])),
            omega: Vector3::new(x[3], x[4], x[5]),
            wheel_angle: Vector3::new(x[6], x[7], x[8]),
            wheel_speed: Vector3::new(x[9], x[10], x[11]),
            ..CubeState::upright()
        }
    }

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        let seized = input.motors.seized;
        if lock::newly(&seized, &self.seized) {
            let before = self.state().energy(&self.model);
            let speeds = Vector3::new(self.x[9], self.x[10], self.x[11]);
            let (dq, dtheta) = lock::stop(
                &self.inertia_inv,
                &self.model.a,
                self.model.params.iw,
                &seized,
                &speeds,
            );
            for k in 0..3 {
                self.x[3 + k] += dq[k];
                self.x[9 + k] = if seized[k] {
                    0.0
                } else {
                    self.x[9 + k] + dtheta[k]
                };
            }
            self.x[12] += self.state().energy(&self.model) - before;
        }
        self.seized = seized;
        if let Some(impulse) = &input.impulse {
            let before = self.state().energy(&self.model);
            let q = frames::quat_from_angles(&Vector3::new(self.x[0], self.x[1], self.x[2]));
            let dh = impulse
                .point
                .cross(&q.inverse_transform_vector(&impulse.linear));
            let dq = self.inertia_inv * dh;
            let dtheta = -(self.model.a.transpose() * dq);
            for k in 0..3 {
                self.x[3 + k] += dq[k];
                self.x[9 + k] += dtheta[k];
            }
            self.x[13] += self.state().energy(&self.model) - before;
        }
        let wheel_speed = Vector3::new(self.x[9], self.x[10], self.x[11]);
        let out = input.motors.drive(&input.volts, &wheel_speed);
        self.x = rk4(&self.x, self.dt, |x| self.derivative(input, x));
        self.t += self.dt;
        out
    }

    fn motor_work(&self) -> f64 {
        self.x[12]
    }

    fn external_work(&self) -> f64 {
        self.x[13]
    }
}
