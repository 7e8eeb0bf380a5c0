//! Balance on an edge: the scene's PID, fuzzy PID or LQR acting on the one angle theta about
//! the edge (model::edge), through the one wheel on that axis.
//!
//! The error is e = -theta (the balance is the reference) and ec its filtered rate; the laws
//! take the settings of the x axis (PID gains, fuzzy scales) or, for the LQR, the x weights on
//! the state (theta, theta', Omega_j) of the linearised pendulum
//! (I_e - Iw) theta'' = m g d theta + u, Omega_j' = -u / Iw - theta'', u the torque on the cube
//! about a_j. The command is that torque as a body torque along a_j, which the allocation gives
//! to wheel j alone (the other axes are normal to it).

use nalgebra::{SMatrix, Vector3};

use super::fuzzy_pid::FuzzyPid;
use super::lqr::{self, LqrError, LqrSettings};
use super::pid::PidSettings;
use super::reference::Reference;
use super::{Command, Controller, ControllerSpec, FuzzyEngine, Telemetry};
use crate::model::edge::EdgeModel;
use crate::model::{CubeState, Model, Wheel, support};
use cubli_control::pid::AxisState;

enum Law {
    Pid(PidSettings),
    /// The corner's fuzzy PID, asked for the gains of its x axis.
    FuzzyPid(Box<FuzzyPid>),
    /// u = -K (theta, theta', Omega_j).
    Lqr(SMatrix<f64, 1, 3>),
}

pub struct EdgeBalance {
    name: &'static str,
    model: Model,
    wheel: Wheel,
    law: Law,
    axis: AxisState<f64>,
    telemetry: Telemetry,
}

/// The LQR gain K of u = -K (theta, theta', Omega_j) for the edge along `wheel`.
pub fn lqr_gain(
    settings: &LqrSettings,
    model: &Model,
    wheel: Wheel,
    dt: f64,
) -> Result<SMatrix<f64, 1, 3>, LqrError> {
    let s = settings;
    let weights = [s.q_angle[0], s.q_rate[0], s.q_wheel];
    if !(s.r > 0.0 && s.r.is_finite()) || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(LqrError::Weights(format!("{s:?}")));
    }
    let e = EdgeModel::new(model, wheel);
    let m = e.inertia - e.iw;
    let a = SMatrix::<f64, 3, 3>::new(0.0, 1.0, 0.0, e.mgd / m, 0.0, 0.0, -e.mgd / m, 0.0, 0.0);
    let b = SMatrix::<f64, 3, 1>::new(0.0, 1.0 / m, -1.0 / m - 1.0 / e.iw);
    let (ad, bd) = lqr::discretise_any(&a, &b, dt);
    let q = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::from(weights));
    lqr::dlqr(&ad, &bd, &q, &SMatrix::<f64, 1, 1>::new(s.r))
}

impl EdgeBalance {
    /// The feedback controller of `spec` balancing on the edge along `wheel` at step `dt`
    /// (s); `None` for an open-loop spec, which needs no balance point.
    pub fn new(
        spec: &ControllerSpec,
        model: &Model,
        wheel: Wheel,
        dt: f64,
        engine: impl FnOnce() -> FuzzyEngine,
    ) -> Result<Option<Self>, LqrError> {
        let (law, name) = match spec {
            ControllerSpec::Pid(s) => (Law::Pid(*s), "pid"),
            ControllerSpec::FuzzyPid(s) => (
                Law::FuzzyPid(Box::new(FuzzyPid::new(
                    s.clone(),
                    engine(),
                    Reference::default(),
                ))),
                "fuzzy-pid",
            ),
            ControllerSpec::Lqr(s) => (Law::Lqr(lqr_gain(s, model, wheel, dt)?), "lqr"),
            ControllerSpec::OpenLoop(_) | ControllerSpec::JumpUp(_) => return Ok(None),
        };
        Ok(Some(Self {
            name,
            model: model.clone(),
            wheel,
            law,
            axis: AxisState::at_rest(),
            telemetry: Telemetry::default(),
        }))
    }

    /// The edge's axis a_j in B.
    fn axis(&self) -> Vector3<f64> {
        self.model.a.column(self.wheel.index()).into_owned()
    }
}

impl Controller for EdgeBalance {
    fn name(&self) -> &'static str {
        self.name
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let theta = support::edge_angle(&self.model, self.wheel, &measured.q);
        let rate = measured.omega.dot(&self.axis());
        let e = -theta;
        let (u, gains) = match &self.law {
            Law::Pid(s) => {
                let ec = self.axis.update_rate(e, dt, s.tf);
                let i = self.axis.integrate(s.ki[0], e, dt, s.i_limit);
                (s.kp[0] * e + i + s.kd[0] * ec, [s.kp[0], s.ki[0], s.kd[0]])
            }
            Law::FuzzyPid(f) => {
                let base = &f.settings().base;
                let ec = self.axis.update_rate(e, dt, base.tf);
                let [kp, ki, kd] = f.gains(0, e, ec);
                let i = self.axis.integrate(ki, e, dt, base.i_limit);
                (kp * e + i + kd * ec, [kp, ki, kd])
            }
            Law::Lqr(k) => {
                let x = Vector3::new(theta, rate, measured.wheel_speed[self.wheel.index()]);
                ((-(k * x))[0], [k[0], 0.0, k[1]])
            }
        };
        self.telemetry.error = Vector3::new(e, 0.0, 0.0);
        self.telemetry.error_rate = Vector3::new(-rate, 0.0, 0.0);
        self.telemetry.gains[0] = gains;
        Command::BodyTorque(u * self.axis())
    }

    fn telemetry(&self) -> Option<Telemetry> {
        Some(self.telemetry)
    }
}
