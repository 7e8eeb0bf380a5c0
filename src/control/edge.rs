//! Balance on an edge: the scene's PID, fuzzy PID, LQR or backstepping law acting on the one
//! angle theta about the edge (model::edge), through the one wheel on that axis. The laws are
//! the control crate's (`cubli_control::edge`); this file designs the LQR gain and reads the
//! edge angle.
//!
//! The error is e = -theta (the balance is the reference) and ec its filtered rate; the laws
//! take the settings of the x axis (PID gains, fuzzy scales) or, for the LQR, the x weights on
//! the state (theta, theta', Omega_j) of the linearised pendulum
//! (I_e - Iw) theta'' = m g d theta + u, Omega_j' = -u / Iw - theta'', u the torque on the cube
//! about a_j. The command is that torque as a body torque along a_j, which the allocation gives
//! to wheel j alone (the other axes are normal to it).

use nalgebra::{SMatrix, Vector3};

use cubli_control::Real;
use cubli_control::edge::{self, EdgeMeasured, Law};

use super::fuzzy_pid::{FuzzyPid, Source};
use super::lqr::{self, LqrError, LqrSettings};
use super::reference::Reference;
use super::{Command, Controller, ControllerSpec, FuzzyEngine, Telemetry};
use crate::model::edge::EdgeModel;
use crate::model::{CubeState, Model, Wheel, support};

/// A balance on the edge along `wheel`: the control crate's in `T`, with the edge's geometry.
pub struct EdgeBalance<T: Real = f64> {
    name: &'static str,
    model: Model,
    wheel: Wheel,
    balance: edge::EdgeBalance<T, Source<T>>,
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

impl<T: Real> EdgeBalance<T> {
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
            ControllerSpec::Pid(s) => (Law::Pid(s.cast()), "pid"),
            ControllerSpec::FuzzyPid(s) => {
                let f = FuzzyPid::<T>::new(s.clone(), engine(), Reference::default());
                (Law::FuzzyPid(f.into_law()), "fuzzy-pid")
            }
            ControllerSpec::Lqr(s) => {
                let k = lqr_gain(s, model, wheel, dt)?;
                (Law::Lqr(k.map(T::of)), "lqr")
            }
            // A registered kind balances the edge itself, from the state it is given; a turn is
            // the corner's only (the scene's validation says so).
            ControllerSpec::Nonlinear(s) => {
                let e = EdgeModel::new(model, wheel);
                let g = s.gains(model);
                let gains = cubli_control::nonlinear::NonlinearGains::placed(
                    T::of(e.mgd),
                    T::of(std::f64::consts::TAU * s.natural_hz),
                    T::of(s.damping),
                    T::of(g.lambda),
                    T::zero(),
                );
                let law = edge::EdgeNonlinear {
                    gains,
                    mgd: T::of(e.mgd),
                    inertia: T::of(e.inertia),
                    iw: T::of(e.iw),
                };
                (Law::Nonlinear(law), "nonlinear")
            }
            ControllerSpec::OpenLoop(_)
            | ControllerSpec::JumpUp(_)
            | ControllerSpec::Turn(_)
            | ControllerSpec::Fall(_)
            | ControllerSpec::Walk(_)
            | ControllerSpec::Custom(_) => {
                return Ok(None);
            }
        };
        Ok(Some(Self {
            name,
            model: model.clone(),
            wheel,
            balance: edge::EdgeBalance::new(law),
        }))
    }

    /// The edge's axis a_j in B.
    fn axis(&self) -> Vector3<f64> {
        self.model.a.column(self.wheel.index()).into_owned()
    }
}

impl<T: Real> Controller for EdgeBalance<T> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let m = EdgeMeasured {
            theta: T::of(support::edge_angle(&self.model, self.wheel, &measured.q)),
            rate: T::of(measured.omega.dot(&self.axis())),
            wheel_speed: T::of(measured.wheel_speed[self.wheel.index()]),
            dt: T::of(dt),
        };
        let u = self.balance.update(&m).to_f64();
        Command::BodyTorque(u * self.axis())
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        Some(self.balance.telemetry().to_f64())
    }
}
