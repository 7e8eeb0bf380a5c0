//! The exact rigid-body model, RK4.
//!
//! ```text
//!     (J - Iw A A^T) w' = r_c x (m R^T g_W) - w x H - A tau + tau_ext,   H = J w + Iw A Omega
//!     Omega' = tau / Iw - A^T w',   q' = 1/2 q (x) (0, w),   phi' = Omega
//! ```
//!
//! tau_ext = p x (R^T F) + R^T T is the external wrench's torque about O in B. The voltage and
//! the wrench are held over the step; the motor law (back-EMF, faults) is evaluated at every
//! stage. An impulse J at the body point p changes H by p x R^T J at once while each rotor's
//! own axial momentum Iw (a_j . w + Omega_j) stays, so (J - Iw A A^T) dw = p x R^T J and
//! dOmega = -A^T dw.
//!
//! On an edge (a hinge along a_j through O) the cube turns about a_j only: the hinge's reaction
//! torque is normal to a_j, so projecting the equation on a_j removes it, and w' = a_j s with
//! s (a_j . (J - Iw A A^T) a_j) = a_j . rhs. Every place that uses (J - Iw A A^T)^-1 uses
//! a_j a_j^T / (a_j . (J - Iw A A^T) a_j) instead: the accelerations, the impulse response and
//! the lock of seized rotors.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use super::{BuildError, Impulse, Plant, PlantConfig, PlantInput, PlantKind, Wrench, lock};
use crate::model::state::STATE_LEN;
use crate::model::{CubeState, Model, MotorOutput, Support};
use crate::numerics::rk4;

/// Integration state: [`CubeState::to_array`], then the motor work and the external work.
const N: usize = STATE_LEN + 2;

/// The exact rigid-body model of the cube and its wheels, integrated with RK4.
#[derive(Clone)]
pub struct ExactPlant {
    model: Model,
    /// The cube's inverse effective inertia under its support (free wheels), 1/(kg m^2).
    m_inv: Matrix3<f64>,
    dt: f64,
    state: CubeState,
    work: f64,
    external_work: f64,
    /// Rotors seized at the last step.
    seized: [bool; 3],
}

impl ExactPlant {
    /// The plant for this configuration (pivot or edge).
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        let model = &config.model;
        let mut state = config.initial;
        let m_inv = match config.support {
            Support::Pivot => model.m_eff_inv,
            Support::Edge(w) => {
                let a = model.a.column(w.index()).into_owned();
                // On the hinge the rates are along a_j; the initial state is held to it.
                state.omega = a * a.dot(&state.omega);
                hinge_inverse(model, &a)
            }
            Support::Floor(_) => {
                return Err(BuildError::Unsupported {
                    plant: "exact",
                    support: "floor",
                    why: "on the floor the exact plant is ContactPlant",
                });
            }
        };
        Ok(Self {
            model: model.clone(),
            m_inv,
            dt: config.dt,
            state,
            work: 0.0,
            external_work: 0.0,
            seized: [false; 3],
        })
    }
}

/// a a^T / (a . (J - Iw A A^T) a): the inverse effective inertia on the hinge along `a`.
pub fn hinge_inverse(model: &Model, a: &Vector3<f64>) -> Matrix3<f64> {
    let m_eff = model.j - model.params.iw * model.a * model.a.transpose();
    a * a.transpose() / a.dot(&(m_eff * a))
}

/// The jump of (omega, Omega) that an impulse causes at attitude `q` (see the module doc).
pub fn impulse_response(
    model: &Model,
    m_inv: &Matrix3<f64>,
    q: &UnitQuaternion<f64>,
    impulse: &Impulse,
) -> (Vector3<f64>, Vector3<f64>) {
    let dh = impulse
        .point
        .cross(&q.inverse_transform_vector(&impulse.linear));
    let dw = m_inv * dh;
    (dw, -(model.a.transpose() * dw))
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
    accelerations_under(
        model,
        q,
        omega,
        wheel_speed,
        tau,
        &model.gravity_world(),
        None,
    )
}

/// [`accelerations`] under gravity `gravity` (world, m/s^2) and an external torque about O in
/// B (N m).
pub fn accelerations_under(
    model: &Model,
    q: &UnitQuaternion<f64>,
    omega: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
    tau: &Vector3<f64>,
    gravity: &Vector3<f64>,
    external: Option<&Vector3<f64>>,
) -> (Vector3<f64>, Vector3<f64>) {
    let m_inv = &model.m_eff_inv;
    accelerations_with(model, m_inv, q, omega, wheel_speed, tau, gravity, external)
}

/// [`accelerations_under`] with the inverse effective inertia `m_inv` of a support.
#[allow(clippy::too_many_arguments)]
pub fn accelerations_with(
    model: &Model,
    m_inv: &Matrix3<f64>,
    q: &UnitQuaternion<f64>,
    omega: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
    tau: &Vector3<f64>,
    gravity: &Vector3<f64>,
    external: Option<&Vector3<f64>>,
) -> (Vector3<f64>, Vector3<f64>) {
    let p = &model.params;
    let g_body = q.inverse_transform_vector(gravity) * p.m;
    let h = model.j * omega + p.iw * model.a * wheel_speed;
    let mut rhs = model.r_c.cross(&g_body) - omega.cross(&h) - model.a * tau;
    if let Some(t) = external {
        rhs += t;
    }
    let omega_dot = m_inv * rhs;
    let wheel_accel = tau / p.iw - model.a.transpose() * omega_dot;
    (omega_dot, wheel_accel)
}

fn derivative(model: &Model, m_inv: &Matrix3<f64>, input: &PlantInput, x: &[f64; N]) -> [f64; N] {
    let quat = Quaternion::new(x[0], x[1], x[2], x[3]);
    let omega = Vector3::new(x[4], x[5], x[6]);
    let wheel_speed = Vector3::new(x[7], x[8], x[9]);
    let mut tau = input.motors.drive(&input.volts, &wheel_speed).torque;
    // Unit quaternion only for the rotation of gravity; the raw one for q'.
    let q = UnitQuaternion::new_normalize(quat);
    let external = external_torque(&input.wrench, &q);
    let accel = |tau: &Vector3<f64>| {
        accelerations_with(
            model,
            m_inv,
            &q,
            &omega,
            &wheel_speed,
            tau,
            &input.gravity,
            external.as_ref(),
        )
    };
    let (mut omega_dot, mut wheel_accel) = accel(&tau);
    if input.motors.seized.contains(&true) {
        // The accelerations are affine in tau: adding the lock's torques holds the seized
        // rotors exactly.
        tau += lock::torques(
            m_inv,
            &model.a,
            model.params.iw,
            &input.motors.seized,
            &wheel_accel,
        );
        (omega_dot, wheel_accel) = accel(&tau);
    }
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
        external.map(|t| t.dot(&omega)).unwrap_or(0.0),
    ]
}

/// The wrench's torque about O in B, `None` when nothing acts (so that a run without
/// disturbances computes exactly what it did before they existed).
fn external_torque(wrench: &Wrench, q: &UnitQuaternion<f64>) -> Option<Vector3<f64>> {
    (!wrench.is_zero()).then(|| wrench.torque_about_pivot_body(q))
}

impl Plant for ExactPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Exact
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn state(&self) -> CubeState {
        self.state
    }

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        let seized = input.motors.seized;
        if lock::newly(&seized, &self.seized) {
            // The rotors stop at once; the energy they lose is work of the rotor torques.
            let before = self.state.energy(&self.model);
            let m = &self.model;
            let s = &mut self.state;
            (s.omega, s.wheel_speed) = lock::stopped(
                &self.m_inv,
                &m.a,
                m.params.iw,
                &seized,
                &s.omega,
                &s.wheel_speed,
            );
            self.work += self.state.energy(&self.model) - before;
        }
        self.seized = seized;
        if let Some(impulse) = &input.impulse {
            let before = self.state.energy(&self.model);
            let (dw, dom) = impulse_response(&self.model, &self.m_inv, &self.state.q, impulse);
            self.state.omega += dw;
            self.state.wheel_speed += dom;
            self.external_work += self.state.energy(&self.model) - before;
        }
        let s = &self.state;
        let out = input.motors.drive(&input.volts, &s.wheel_speed);
        let mut x = [0.0; N];
        x[..STATE_LEN].copy_from_slice(&s.to_array());
        x[STATE_LEN] = self.work;
        x[STATE_LEN + 1] = self.external_work;
        let (model, m_inv) = (&self.model, &self.m_inv);
        let y = rk4(&x, self.dt, |x| derivative(model, m_inv, input, x));
        self.state = CubeState::from_array(s.t + self.dt, &y);
        self.work = y[STATE_LEN];
        self.external_work = y[STATE_LEN + 1];
        out
    }

    fn motor_work(&self) -> f64 {
        self.work
    }

    fn external_work(&self) -> f64 {
        self.external_work
    }
}
