//! A controlled fall from the corner onto an edge: the LQR on the corner follows a
//! minimum-jerk path of the attitude from upright to the edge balance pose (`cubli_control::turn`
//! per angle; the law reads the rate less the path's), and once the cube is within `catch_deg`
//! of that pose the edge's own LQR holds it there, balancing on the edge. The hand-over waits
//! for the pose itself (0.1 deg): the edge's law acts about the edge only, so handing over 2 deg
//! early lets the last 2 deg of the fall go free (1.5 rad/s at the floor instead of 0.18).
//!
//! What the wheels can do bounds how slowly it lands. The centre of mass falls from l to the
//! edge's lever d (0.340 J with the paper's cube); the wheels take that energy off the body only
//! by the work of their torque over the turn, at most tau_max x 35.26 deg about the fall's axis.
//! Through a 10 A driver (0.355 N m about it from the two wheels not on the edge) that is
//! 0.218 J, so the body keeps at least 0.12 J and meets the floor at 2.6 rad/s or more whatever
//! the law; with the paper's unlimited current the wheels can take it all.

use serde::{Deserialize, Serialize};

use super::reference::{Reference, Signal};
use super::{Command, Controller, Telemetry};
use crate::model::{CubeState, Model, Wheel, frames, support};

/// A fall onto an edge, as a scene names it: `Fall(onto: A)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FallSettings {
    /// The edge to fall onto: the one along this wheel's axis.
    pub onto: Wheel,
    /// When the fall starts, s (the cube balances first).
    pub start_s: f64,
    /// How long the path from upright to the edge takes, s.
    pub duration_s: f64,
    /// The edge's law takes over within this of the edge balance, deg.
    pub catch_deg: f64,
}

impl Default for FallSettings {
    fn default() -> Self {
        Self {
            onto: Wheel::A,
            start_s: 0.5,
            duration_s: 0.8,
            catch_deg: 0.1,
        }
    }
}

impl FallSettings {
    /// The corner law's reference: each attitude angle from upright to its value at the edge
    /// balance along a minimum-jerk path.
    pub fn reference(&self, model: &Model) -> Reference {
        let end = frames::angles_from_quat(&support::edge_balance(model, self.onto));
        let path = |to: f64| Signal::Smooth {
            from_deg: 0.0,
            to_deg: frames::to_deg(to),
            start_s: self.start_s,
            duration_s: self.duration_s,
        };
        Reference {
            alpha: path(end.x),
            beta: path(end.y),
            gamma: path(end.z),
        }
    }
}

/// The fall: the corner law along the path, then the edge's law.
pub struct Fall {
    settings: FallSettings,
    model: Model,
    reference: Reference,
    corner: Box<dyn Controller>,
    edge: Box<dyn Controller>,
    on_edge: bool,
}

impl Fall {
    /// The fall of `settings` on `model`: `corner` an LQR following [`FallSettings::reference`],
    /// `edge` the edge balance along `settings.onto`.
    pub fn new(
        settings: FallSettings,
        model: &Model,
        corner: Box<dyn Controller>,
        edge: Box<dyn Controller>,
    ) -> Self {
        Self {
            settings,
            model: model.clone(),
            reference: settings.reference(model),
            corner,
            edge,
            on_edge: false,
        }
    }
}

impl Fall {
    /// The body rate along the path at `t`, rad/s: its angles' rates, by a central difference,
    /// turned into body rates for R = Rz(gamma) Ry(beta) Rx(alpha).
    fn path_rate(&self, t: f64) -> nalgebra::Vector3<f64> {
        let h = 1e-4;
        let at = self.reference.at(t);
        let d = (self.reference.at(t + h) - self.reference.at(t - h)) / (2.0 * h);
        let (sa, ca) = at.x.sin_cos();
        let (sb, cb) = at.y.sin_cos();
        nalgebra::Vector3::new(
            d.x - sb * d.z,
            ca * d.y + sa * cb * d.z,
            -sa * d.y + ca * cb * d.z,
        )
    }
}

impl Controller for Fall {
    fn name(&self) -> &'static str {
        "fall"
    }

    fn update(&mut self, s: &CubeState, dt: f64) -> Command {
        // The whole rotation from the edge balance pose (the edge angle alone is the part
        // about the edge, zero at upright too).
        let off = (support::edge_balance(&self.model, self.settings.onto).inverse() * s.q).angle();
        if !self.on_edge && off < self.settings.catch_deg.to_radians() {
            self.on_edge = true;
        }
        if self.on_edge {
            return self.edge.update(s, dt);
        }
        // The law reads the rate less the path's, so that it follows the path instead of
        // lagging it: the rate error, where the LQR's rate states were the rate.
        let mut relative = *s;
        relative.omega -= self.path_rate(s.t);
        self.corner.update(&relative, dt)
    }

    fn telemetry(&self) -> Option<Telemetry> {
        if self.on_edge {
            self.edge.telemetry()
        } else {
            self.corner.telemetry()
        }
    }
}
