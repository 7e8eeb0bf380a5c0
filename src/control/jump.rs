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

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::{Command, Controller, ControllerKind, Telemetry};
use crate::model::brake::BrakeSpec;
use crate::model::{CubeState, Model, Wheel, support};

/// Time constant of a spin-up once the torque limit no longer binds, s.
const SPIN_TIME: f64 = 0.02;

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
}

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
        }
    }
}

/// Where the jump is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Spinning up the wheel that lifts the cube onto its edge.
    SpinEdge,
    /// Braked: rising onto the edge.
    BrakeEdge,
    /// Balancing on the edge.
    HoldEdge,
    /// Spinning up the other two wheels for the corner.
    SpinCorner,
    /// Braked: rising onto the corner.
    BrakeCorner,
    /// Balancing on the corner.
    HoldCorner,
}

impl Phase {
    /// The stage as logs and `--json` name it.
    pub fn name(self) -> &'static str {
        match self {
            Phase::SpinEdge => "spin-up for the edge",
            Phase::BrakeEdge => "brake: rising to the edge",
            Phase::HoldEdge => "balancing on the edge",
            Phase::SpinCorner => "spin-up for the corner",
            Phase::BrakeCorner => "brake: rising to the corner",
            Phase::HoldCorner => "balancing on the corner",
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Phase {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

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

/// The jump-up supervisor: from a face onto an edge, then onto the corner, by braking spun-up wheels.
pub struct JumpUp {
    settings: JumpSettings,
    model: Model,
    brake: BrakeSpec,
    edge_controller: Box<dyn Controller>,
    corner_controller: Box<dyn Controller>,
    phase: Phase,
    /// When the phase began, s.
    since: f64,
    /// Wheel speed targets of the current spin-up, rad/s.
    target: Vector3<f64>,
    brakes: [f64; 3],
}

impl JumpUp {
    /// A supervisor for this model and these settings, starting in its first stage.
    pub fn new(
        settings: JumpSettings,
        model: &Model,
        brake: BrakeSpec,
        edge_controller: Box<dyn Controller>,
        corner_controller: Box<dyn Controller>,
    ) -> Self {
        Self {
            settings,
            model: model.clone(),
            brake,
            edge_controller,
            corner_controller,
            phase: Phase::SpinEdge,
            since: 0.0,
            target: Vector3::zeros(),
            brakes: [0.0; 3],
        }
    }

    /// The stage the jump is in.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.since = t;
    }

    /// Volts that put rotor torque `tau` (N m) on wheels spinning at `speed` (rad/s).
    fn volts_for(&self, tau: &Vector3<f64>, speed: &Vector3<f64>) -> Vector3<f64> {
        let p = &self.model.params;
        tau * (p.rm / p.kt) + speed * p.kb
    }

    /// Torques that bring the wheels in `mask` to their targets, no more than the spin torque.
    fn spin(&self, s: &CubeState, mask: [bool; 3]) -> Vector3<f64> {
        let limit = self.settings.spin_torque;
        Vector3::from_fn(|j, _| {
            if mask[j] {
                (self.model.params.iw * (self.target[j] - s.wheel_speed[j]) / SPIN_TIME)
                    .clamp(-limit, limit)
            } else {
                0.0
            }
        })
    }

    fn reached(&self, s: &CubeState, mask: [bool; 3]) -> bool {
        (0..3).all(|j| {
            !mask[j] || (s.wheel_speed[j] - self.target[j]).abs() < 0.01 * self.target[j].abs()
        })
    }
}

impl Controller for JumpUp {
    fn name(&self) -> &'static str {
        "jump-up"
    }

    fn update(&mut self, s: &CubeState, dt: f64) -> Command {
        let e = self.settings.edge.index();
        let others = [e != 0, e != 1, e != 2];
        let only_edge = [e == 0, e == 1, e == 2];
        let theta = support::edge_angle(&self.model, self.settings.edge, &s.q);
        let axis_e = self.model.a.column(e).into_owned();
        if self.phase == Phase::SpinEdge && self.target == Vector3::zeros() {
            // Turn towards the edge balance: momentum along -sign(theta) a_E.
            self.target[e] = -theta.signum() * self.settings.edge_speed;
        }
        match self.phase {
            Phase::SpinEdge if self.reached(s, only_edge) => self.enter(Phase::BrakeEdge, s.t),
            Phase::BrakeEdge if theta.abs() < self.settings.catch_edge_deg.to_radians() => {
                self.enter(Phase::HoldEdge, s.t)
            }
            Phase::HoldEdge
                if s.t - self.since >= self.settings.hold_s
                    && theta.abs() < 0.5f64.to_radians() =>
            {
                let k = corner_axis(&self.model, self.settings.edge);
                let (a, speed) = (self.model.a, self.settings.corner_speed);
                self.target = Vector3::from_fn(|j, _| {
                    if others[j] {
                        speed * a.column(j).dot(&k).signum()
                    } else {
                        0.0
                    }
                });
                self.enter(Phase::SpinCorner, s.t)
            }
            Phase::SpinCorner if self.reached(s, others) => self.enter(Phase::BrakeCorner, s.t),
            Phase::BrakeCorner if s.tilt() < self.settings.catch_corner_deg.to_radians() => {
                self.enter(Phase::HoldCorner, s.t)
            }
            _ => {}
        }
        let since = s.t - self.since;
        self.brakes = [0.0; 3];
        match self.phase {
            Phase::SpinEdge => {
                let tau = self.spin(s, only_edge);
                Command::Volts(self.volts_for(&tau, &s.wheel_speed))
            }
            Phase::BrakeEdge => {
                self.brakes[e] = self.brake.holding(since);
                Command::Volts(Vector3::zeros())
            }
            Phase::HoldEdge => self.edge_controller.update(s, dt),
            Phase::SpinCorner => {
                // The edge controller keeps wheel E; the spin-up drives the other two.
                let mut tau = self.spin(s, others);
                if let Command::BodyTorque(u) = self.edge_controller.update(s, dt) {
                    tau[e] = -u.dot(&axis_e);
                }
                Command::Volts(self.volts_for(&tau, &s.wheel_speed))
            }
            Phase::BrakeCorner => {
                let holding = self.brake.holding(since);
                for (b, free) in self.brakes.iter_mut().zip(others) {
                    if free {
                        *b = holding;
                    }
                }
                Command::Volts(Vector3::zeros())
            }
            Phase::HoldCorner => self.corner_controller.update(s, dt),
        }
    }

    fn telemetry(&self) -> Option<Telemetry> {
        match self.phase {
            Phase::HoldEdge | Phase::SpinCorner => self.edge_controller.telemetry(),
            Phase::HoldCorner => self.corner_controller.telemetry(),
            _ => None,
        }
    }

    fn brakes(&self) -> [f64; 3] {
        self.brakes
    }

    fn phase(&self) -> Option<Phase> {
        Some(self.phase)
    }
}
