//! Turning on the corner: the LQR balances while the yaw reference moves from the scene's to a
//! commanded heading along the minimum-jerk profile of `cubli_control::turn`, no faster than a
//! peak yaw rate. Yaw is the third attitude angle gamma, the rotation about the vertical z_B
//! at the balance; the LQR's yaw error takes the short way round.
//!
//! The vertical angular momentum cannot change, so the body's yaw rate w_z spins the wheels
//! along the vertical: (A Omega)_z = -Iz w_z / Iw, 4.3 rad/s of each wheel per rad/s of turn
//! with the paper's inertias. [`TurnSettings::wheel_speed`] gives that at the peak rate, which
//! the scene's validation holds within half the motors' no-load speed v_max / Kb.

use serde::{Deserialize, Serialize};

use super::lqr::LqrSettings;
use super::reference::{Reference, Signal};
use super::{Command, Controller, Telemetry};
use crate::model::{CubeState, Params, frames};

/// A turn to a heading, as a scene names it: `Turn(heading_deg: 90.0)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurnSettings {
    /// The heading to turn to and hold: gamma, deg.
    pub heading_deg: f64,
    /// The peak yaw rate of the turn, deg/s.
    pub rate_deg_s: f64,
    /// When the turn starts, s (the cube balances first).
    pub start_s: f64,
    /// The balancing LQR's weights.
    pub law: LqrSettings,
}

impl Default for TurnSettings {
    fn default() -> Self {
        Self {
            heading_deg: 90.0,
            rate_deg_s: 30.0,
            start_s: 0.5,
            law: LqrSettings::default(),
        }
    }
}

impl TurnSettings {
    /// `base` with its yaw reference turning from its value at the start to the heading.
    pub fn reference(&self, base: Reference) -> Reference {
        let from_deg = frames::to_deg(base.gamma.at(self.start_s));
        let heading = cubli_control::turn::Heading::for_rate(
            from_deg,
            self.heading_deg,
            self.start_s,
            self.rate_deg_s,
        );
        Reference {
            gamma: Signal::Smooth {
                from_deg,
                to_deg: self.heading_deg,
                start_s: self.start_s,
                duration_s: heading.end() - self.start_s,
            },
            ..base
        }
    }

    /// The speed each wheel takes along the vertical at the turn's peak rate, rad/s: the
    /// vertical momentum Iz w_z + Iw (A Omega)_z held, shared by the three wheels equally
    /// ((A Omega)_z = sqrt3 Omega).
    pub fn wheel_speed(&self, p: &Params) -> f64 {
        p.iz * frames::to_rad(self.rate_deg_s) / (3f64.sqrt() * p.iw)
    }
}

/// The LQR following a turn's reference, named `turn` in reports.
pub struct Turn {
    balance: Box<dyn Controller>,
}

impl Turn {
    /// `balance` (an LQR built on the turn's reference) as the turn.
    pub fn new(balance: Box<dyn Controller>) -> Self {
        Self { balance }
    }
}

impl Controller for Turn {
    fn name(&self) -> &'static str {
        "turn"
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        self.balance.update(measured, dt)
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        self.balance.telemetry()
    }
}
