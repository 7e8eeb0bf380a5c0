//! Balance on an edge: the PID, the fuzzy PID, the LQR or the backstepping law on the one angle
//! theta about the edge, through the one wheel on that axis.
//!
//! The error is e = -theta (the balance is the reference) and ec its filtered rate; the laws
//! take the gains of the corner's x axis (PID gains, fuzzy scales) or, for the LQR, a gain on
//! the state (theta, theta', Omega_j) of the linearised pendulum
//! (I_e - Iw) theta'' = m g d theta + u, Omega_j' = -u / Iw - theta''. The output u is the
//! torque on the cube about the edge (N m), which the wheel on that axis gives alone.

use nalgebra::{SMatrix, Vector3};

use crate::fuzzy::Corrections;
use crate::fuzzy_pid::FuzzyPid;
use crate::nonlinear::NonlinearGains;
use crate::pid::{AxisState, PidGains};
use crate::{Real, Telemetry};

/// What an edge controller reads each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMeasured<T> {
    /// The angle about the edge from its balance, rad.
    pub theta: T,
    /// Its rate, rad/s.
    pub rate: T,
    /// The speed of the wheel on the edge's axis, rad/s.
    pub wheel_speed: T,
    /// The control period, s (positive).
    pub dt: T,
}

/// The law on the edge.
#[derive(Debug, Clone)]
pub enum Law<T: Real, C> {
    /// The PID with the x axis's gains.
    Pid(PidGains<T>),
    /// The fuzzy PID, asked for the gains of its x axis.
    FuzzyPid(FuzzyPid<T, C>),
    /// u = -K (theta, theta', Omega_j).
    Lqr(SMatrix<T, 1, 3>),
    /// The corner's backstepping law in one dimension (`crate::nonlinear`): with the
    /// momentum about the edge H = I_e theta' + Iw Omega_j and gravity's torque
    /// v = m g d sin theta, w_d = -(H + kappa v) / a and
    /// u = -2 v + M w_d' - lambda M (theta' - w_d), M = I_e - Iw.
    Nonlinear(EdgeNonlinear<T>),
}

/// The edge's backstepping law: its gains and the pendulum it balances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeNonlinear<T> {
    /// The gains (the yaw gain unused).
    pub gains: NonlinearGains<T>,
    /// m g d, the gravity moment about the edge, N m.
    pub mgd: T,
    /// I_e, the locked inertia about the edge, kg m^2.
    pub inertia: T,
    /// Iw, the rotor's axial inertia, kg m^2.
    pub iw: T,
}

/// An edge balance: its law, the error's filter and integral, and the telemetry.
#[derive(Debug, Clone)]
pub struct EdgeBalance<T: Real, C> {
    law: Law<T, C>,
    axis: AxisState<T>,
    telemetry: Telemetry<T>,
}

impl<T: Real, C: Corrections<T>> EdgeBalance<T, C> {
    /// A balance with this law, at rest.
    pub fn new(law: Law<T, C>) -> Self {
        Self {
            law,
            axis: AxisState::at_rest(),
            telemetry: Telemetry::zero(),
        }
    }

    /// The torque on the cube about the edge (N m) for the step that starts at `m`.
    #[inline]
    pub fn update(&mut self, m: &EdgeMeasured<T>) -> T {
        let (theta, rate, dt) = (m.theta, m.rate, m.dt);
        let e = -theta;
        let zero = T::zero();
        let (u, gains) = match &self.law {
            Law::Pid(s) => {
                let ec = self.axis.update_rate(e, dt, s.tf);
                let i = self.axis.integrate(s.ki[0], e, dt, s.i_limit);
                (s.kp[0] * e + i + s.kd[0] * ec, [s.kp[0], s.ki[0], s.kd[0]])
            }
            Law::FuzzyPid(f) => {
                let base = &f.base().base;
                let ec = self.axis.update_rate(e, dt, base.tf);
                let [kp, ki, kd] = f.gains(0, e, ec);
                let i = self.axis.integrate(ki, e, dt, base.i_limit);
                (kp * e + i + kd * ec, [kp, ki, kd])
            }
            Law::Lqr(k) => {
                let x = Vector3::new(theta, rate, m.wheel_speed);
                ((-(k * x))[0], [k[0], zero, k[1]])
            }
            Law::Nonlinear(n) => {
                let k = &n.gains;
                let (sin, cos) = theta.sin_cos_portable();
                let v = n.mgd * sin;
                let h = n.inertia * rate + n.iw * m.wheel_speed;
                let w_d = -(h + k.kappa * v) / k.a;
                let w_d_dot = -(v + k.kappa * n.mgd * cos * rate) / k.a;
                let body = n.inertia - n.iw;
                let u = -T::of(2.0) * v + body * (w_d_dot - k.lambda * (rate - w_d));
                (u, [k.a, k.kappa, k.lambda])
            }
        };
        self.telemetry.error = Vector3::new(e, zero, zero);
        self.telemetry.error_rate = Vector3::new(-rate, zero, zero);
        self.telemetry.gains[0] = gains;
        u
    }

    /// The internals of the last update (on the x row).
    pub fn telemetry(&self) -> &Telemetry<T> {
        &self.telemetry
    }
}
