//! The exact rigid-body model, RK4.
//!
//! ```text
//!     (J - Iw A A^T) w' = r_c x (m R^T g_W) - w x H - A tau,   H = J w + Iw A Omega
//!     Omega' = tau / Iw - A^T w',   q' = 1/2 q (x) (0, w),   phi' = Omega
//! ```
//!
//! The voltage is held over the step; the back-EMF (and so tau) is evaluated at every stage.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{Plant, PlantConfig, PlantKind, rk4};
use crate::model::state::STATE_LEN;
use crate::model::{CubeState, Model, MotorOutput, motor};

/// Integration state: [`CubeState::to_array`], then the motor work.
const N: usize = STATE_LEN + 1;

pub struct ExactPlant {
    model: Model,
    dt: f64,
    state: CubeState,
    work: f64,
}

impl ExactPlant {
    pub fn new(config: &PlantConfig) -> Self {
        Self {
            model: config.model.clone(),
            dt: config.dt,
            state: config.initial,
            work: 0.0,
        }
    }
}

/// Accelerations of the exact model: (omega', Omega') for a given attitude, rates and
/// rotor torques (N m).
pub fn accelerations(
    model: &Model,
    q: &UnitQuaternion<f64>,
    omega: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
    tau: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let p = &model.params;
    let g_body = q.inverse_transform_vector(&model.gravity_world()) * p.m;
    let h = model.j * omega + p.iw * model.a * wheel_speed;
    let rhs = model.r_c.cross(&g_body) - omega.cross(&h) - model.a * tau;
    let omega_dot = model.m_eff_inv * rhs;
    let wheel_accel = tau / p.iw - model.a.transpose() * omega_dot;
    (omega_dot, wheel_accel)
}

fn derivative(model: &Model, volts: &Vector3<f64>, x: &[f64; N]) -> [f64; N] {
    let quat = Quaternion::new(x[0], x[1], x[2], x[3]);
    let omega = Vector3::new(x[4], x[5], x[6]);
    let wheel_speed = Vector3::new(x[7], x[8], x[9]);
    let tau = motor::drive(&model.params, volts, &wheel_speed).torque;
    // Unit quaternion only for the rotation of gravity; the raw one for q'.
    let q = UnitQuaternion::new_normalize(quat);
    let (omega_dot, wheel_accel) = accelerations(model, &q, &omega, &wheel_speed, &tau);
    let q_dot = quat * Quaternion::from_imag(omega) * 0.5;
    [
        q_dot.w,
        q_dot.i,
        q_dot.j,
        q_dot.k,
        omega_dot.x,
        omega_dot.y,
        omega_dot.z,
        wheel_accel.x,
        wheel_accel.y,
        wheel_accel.z,
        wheel_speed.x,
        wheel_speed.y,
        wheel_speed.z,
        tau.dot(&wheel_speed),
    ]
}

impl Plant for ExactPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Exact
    }

    fn state(&self) -> CubeState {
        self.state
    }

    fn step(&mut self, volts: &Vector3<f64>) -> MotorOutput {
        let volts = motor::clip_volts(&self.model.params, volts);
        let s = &self.state;
        let out = motor::drive(&self.model.params, &volts, &s.wheel_speed);
        let mut x = [0.0; N];
        x[..STATE_LEN].copy_from_slice(&s.to_array());
        x[STATE_LEN] = self.work;
        let model = &self.model;
        let y = rk4(&x, self.dt, |x| derivative(model, &volts, x));
        self.state = CubeState::from_array(s.t + self.dt, &y);
        self.work = y[STATE_LEN];
        out
    }

    fn motor_work(&self) -> f64 {
        self.work
    }
}
