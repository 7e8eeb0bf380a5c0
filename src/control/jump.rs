//! Jump-up: from lying on a face to the edge, and from the edge to the corner, by spinning
//! wheels up and braking them; a supervisor runs the sequence and hands over to the balance
//! controllers.
//!
//! Stage 1 (face to edge E): wheel E spins up, its reaction pressing the cube onto the floor
//! (the spin-up torque is held under the m g s / 2 that would tip it about the far edge), then
//! its brake transfers the rotor's momentum Iw Omega to the cube, which turns about the edge.
//! The energy bound: reaching the edge raises the centre of mass by d - s/2 (d = l sqrt(2/3)),
//! so with the rotor locked (I_e about the edge) Iw Omega >= sqrt(2 I_e m g (d - s/2)).
//! The edge controller catches it within `catch_edge_deg` of the edge balance.
//!
//! Stage 2 (edge to corner): holding the edge with wheel E, the other two wheels spin up so
//! that their momentum points along k = a_E x z_B (the axis about which the corner balance is
//! 35.26 deg away), braking them turns the cube about the corner O. The bound: the centre of
//! mass rises by l - d, so Iw |Omega_j| sqrt 2 >= sqrt(2 (k . J k) m g (l - d)). The corner
//! controller catches it within `catch_corner_deg` of upright.

use cubli_control::Real;
use cubli_control::jump::{self, Step};
use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::{Command, Controller, ControllerKind, Drivers, Telemetry};
use crate::model::brake::BrakeSpec;
use crate::model::{CubeState, Model, Wheel, support};

/// How a scene sets up the jump.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JumpSettings {
    /// The edge the cube jumps onto (the wheel on its axis).
    pub edge: Wheel,
    /// The controller that catches and holds the cube on the edge and on the corner (its
    /// settings are the scene's entry of that kind).
    pub catch: ControllerKind,
    /// Wheel speed before the first brake, rad/s.
    pub edge_speed: f64,
    /// Speed of each of the two other wheels before the second brake, rad/s.
    pub corner_speed: f64,
    /// Most torque a spin-up puts on a wheel, N m.
    pub spin_torque: f64,
    /// The edge controller takes over within this of the edge balance, deg.
    pub catch_edge_deg: f64,
    /// The corner controller takes over within this tilt of upright, deg.
    pub catch_corner_deg: f64,
    /// Time held on the edge before the second stage, s.
    pub hold_s: f64,
    /// Let the edge brake go once the cube has the energy to rise to the edge and this share
    /// more (`cubli_control::jump::EdgeRelease`), the rotor keeping the rest; none: brake the
    /// rotor to a stop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_margin: Option<f64>,
    /// Jump onto the edge again, at most this many times, when the first stage ends lying on a
    /// face, its wheel speed learnt from how near the balance it came
    /// (`cubli_control::jump::EdgeRetry`).
    pub retries: u32,
}

/// The energy a stage is given on top of what it needs to reach its balance, as a share of
/// that, when a retry or `cubli learn-jump` learns its speed: the catching law (10 and 8 deg
/// from the balance) takes the cube with some speed left. Set from the shipped 10 A jump
/// (`scenes/jump-up-10a.ron`), whose edge speeds 112 to 119 rad/s deliver -3.6 % to +9.3 % of
/// the edge stage's need and jump up: the middle, +3 %, for both stages.
pub const LEARNING_MARGIN: f64 = 0.03;

impl Default for JumpSettings {
    fn default() -> Self {
        Self {
            edge: Wheel::A,
            catch: ControllerKind::Lqr,
            edge_speed: 130.0,
            corner_speed: 95.0,
            spin_torque: 0.5,
            catch_edge_deg: 10.0,
            catch_corner_deg: 8.0,
            hold_s: 1.0,
            release_margin: None,
            retries: 0,
        }
    }
}

pub use cubli_control::jump::Phase;

/// The least wheel speeds the two stages need by energy (rad/s): (wheel E for the edge, each
/// other wheel for the corner).
pub fn energy_bounds(model: &Model, edge: Wheel) -> (f64, f64) {
    let p = &model.params;
    let d = support::edge_lever(model, edge);
    let i_edge = support::edge_inertia(model, edge);
    let first = (2.0 * i_edge * p.m * p.g * (d - model.side / 2.0)).sqrt() / p.iw;
    let k = corner_axis(model, edge);
    let i_k = k.dot(&(model.j * k.into_inner()));
    let second = (2.0 * i_k * p.m * p.g * (p.l - d)).sqrt() / (p.iw * std::f64::consts::SQRT_2);
    (first, second)
}

/// k = a_E x z_B normalised: turning about it by 35.26 deg takes the edge balance to the
/// corner balance.
fn corner_axis(model: &Model, edge: Wheel) -> Unit<Vector3<f64>> {
    Unit::new_normalize(support::axis(model, edge).cross(&Vector3::z()))
}

/// The jump-up supervisor: from a face onto an edge, then onto the corner, by braking spun-up
/// wheels. The control crate's (`cubli_control::jump`), with the scene's catching controllers.
pub struct JumpUp<T: Real = f64> {
    supervisor: jump::Supervisor<T>,
    settings: JumpSettings,
    model: Model,
    edge_controller: Box<dyn Controller>,
    corner_controller: Box<dyn Controller>,
}

impl<T: Real> JumpUp<T> {
    /// A supervisor for this model and these settings, starting in its first stage.
    pub fn new(
        settings: JumpSettings,
        model: &Model,
        brake: BrakeSpec,
        edge_controller: Box<dyn Controller>,
        corner_controller: Box<dyn Controller>,
    ) -> Self {
        let p = &model.params;
        let s = &settings;
        let t = T::of;
        let crate_settings = jump::JumpSettings {
            edge: s.edge.index(),
            edge_speed: t(s.edge_speed),
            corner_speed: t(s.corner_speed),
            spin_torque: t(s.spin_torque),
            catch_edge: t(s.catch_edge_deg.to_radians()),
            catch_corner: t(s.catch_corner_deg.to_radians()),
            hold_s: t(s.hold_s),
            settled: t(0.5f64.to_radians()),
            a: model.a.map(t),
            corner_axis: corner_axis(model, s.edge).into_inner().map(t),
            iw: t(p.iw),
            rm: t(p.rm),
            kt: t(p.kt),
            kb: t(p.kb),
            brake_torque: t(brake.torque),
            brake_engage_s: t(brake.engage_s),
            release: s.release_margin.map(|margin| jump::EdgeRelease {
                inertia: t(support::edge_inertia(model, s.edge) - p.iw),
                mgd: t(p.m * p.g * support::edge_lever(model, s.edge)),
                margin: t(margin),
            }),
            retry: (s.retries > 0).then(|| jump::EdgeRetry {
                mgd: t(p.m * p.g * support::edge_lever(model, s.edge)),
                margin: t(LEARNING_MARGIN),
                tries: s.retries,
            }),
        };
        Self {
            supervisor: jump::Supervisor::new(crate_settings),
            settings,
            model: model.clone(),
            edge_controller,
            corner_controller,
        }
    }

    /// The stage the jump is in.
    pub fn phase(&self) -> Phase {
        self.supervisor.phase()
    }
}

impl<T: Real> Controller for JumpUp<T> {
    fn name(&self) -> &'static str {
        "jump-up"
    }

    fn update(&mut self, s: &CubeState, dt: f64) -> Command {
        let m = jump::JumpMeasured {
            t: T::of(s.t),
            theta: T::of(support::edge_angle(&self.model, self.settings.edge, &s.q)),
            tilt: T::of(s.tilt()),
            wheel_speed: s.wheel_speed.map(T::of),
            edge_rate: T::of(s.omega.dot(&support::axis(&self.model, self.settings.edge))),
        };
        match self.supervisor.update(&m) {
            Step::Volts(v) => Command::Volts(v.map(T::to_f64)),
            Step::Edge => self.edge_controller.update(s, dt),
            Step::EdgeAndSpin => {
                // The edge controller keeps wheel E; the spin-up drives the other two.
                let edge = match self.edge_controller.update(s, dt) {
                    Command::BodyTorque(u) => Some(u.map(T::of)),
                    Command::Volts(_) | Command::Allocated { .. } => None,
                };
                let speed = s.wheel_speed.map(T::of);
                let v = self.supervisor.spin_with_edge(edge.as_ref(), &speed);
                Command::Volts(v.map(T::to_f64))
            }
            Step::Corner => self.corner_controller.update(s, dt),
        }
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        match self.phase() {
            Phase::HoldEdge | Phase::SpinCorner => self.edge_controller.telemetry(),
            Phase::HoldCorner => self.corner_controller.telemetry(),
            _ => None,
        }
    }

    fn drivers(&self) -> Drivers {
        Drivers::braking(self.supervisor.brakes().map(T::to_f64))
    }

    fn phase(&self) -> Option<Phase> {
        Some(self.phase())
    }
}
