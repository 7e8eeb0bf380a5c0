//! A controlled fall: from the corner onto an edge, or onto a face by way of an edge, or from
//! an edge onto one of its two faces.
//!
//! Corner to edge: the LQR on the corner follows a minimum-jerk path of the attitude from
//! upright to the edge balance pose (`cubli_control::turn` per angle; the law reads the rate
//! less the path's), and within `catch_deg` of that pose the edge's LQR holds the cube there.
//! The hand-over waits for the pose itself (0.1 deg): the edge's law acts about the edge only,
//! so handing over 2 deg early lets the last 2 deg of the fall go free (1.5 rad/s at the floor
//! instead of 0.18).
//!
//! Edge to face: after `hold_s` on the edge, the edge's LQR follows a minimum-jerk path of the
//! angle about the edge from the balance to the face's (45 deg), reading the attitude turned
//! back by the path's angle and the rate less the path's; on the face the wheels are let go.
//!
//! What the wheels can do bounds how slowly it lands. From the corner to an edge the centre of
//! mass falls from l to the edge's lever d (0.340 J with the paper's cube); the wheels take
//! energy off the body only as the work of their torque over the turn, at most
//! tau_max x 35.26 deg about the fall's axis. Through a 10 A driver (0.355 N m about it from the
//! two wheels not on the edge) that is 0.218 J, so the body keeps at least 0.12 J and meets the
//! floor at 2.6 rad/s or more whatever the law. From the edge to a face one wheel brakes
//! (0.251 N m through 10 A, 0.197 J over 45 deg) against 0.44 J.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::reference::{Reference, Signal};
use super::{Command, Controller, Telemetry};
use crate::model::{CubeState, Model, Pose, Wheel, frames, support};

/// Where a fall ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Onto {
    /// The edge along this wheel's axis (from the corner).
    Edge(Wheel),
    /// The face through the corner O whose normal is this wheel's axis (from the corner by way
    /// of one of its edges, or from an edge of it).
    Face(Wheel),
}

/// A fall, as a scene names it: `Fall(onto: Edge(A))`, `Fall(onto: Face(B))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FallSettings {
    /// Where the fall ends.
    pub onto: Onto,
    /// When the fall starts, s (the cube balances first).
    pub start_s: f64,
    /// How long each path takes (upright to the edge, the edge to the face), s.
    pub duration_s: f64,
    /// The edge's law takes over within this of the edge balance, deg.
    pub catch_deg: f64,
    /// Time on the edge before going on to a face, s.
    pub hold_s: f64,
}

impl Default for FallSettings {
    fn default() -> Self {
        Self {
            onto: Onto::Edge(Wheel::A),
            start_s: 0.5,
            duration_s: 0.8,
            catch_deg: 0.1,
            hold_s: 0.5,
        }
    }
}

impl FallSettings {
    /// The edge the fall goes by, given where it starts: the start's own edge, the target
    /// edge, or for a face from the corner the first of the face's two edges through O.
    pub fn edge(&self, start: Pose) -> Wheel {
        match (start, self.onto) {
            (Pose::Edge(w, _), _) | (_, Onto::Edge(w)) => w,
            (_, Onto::Face(f)) => Wheel::ALL.into_iter().find(|w| *w != f).unwrap_or(Wheel::A),
        }
    }

    /// The corner law's reference: each attitude angle from upright to its value at the edge
    /// balance along a minimum-jerk path.
    pub fn reference(&self, model: &Model, edge: Wheel) -> Reference {
        let end = frames::angles_from_quat(&support::edge_balance(model, edge));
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

/// Where the fall is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Corner,
    /// On the edge since this time, s.
    Edge(f64),
    /// On the face: the wheels let go.
    Face,
}

/// The fall: the corner law along its path, the edge's law, along its path to a face.
pub struct Fall {
    settings: FallSettings,
    model: Model,
    edge_wheel: Wheel,
    /// The edge balance's attitude, and the edge's axis in B.
    edge_pose: UnitQuaternion<f64>,
    edge_axis: nalgebra::Unit<Vector3<f64>>,
    reference: Reference,
    /// The face's angle about the edge from the edge balance, rad, if the fall goes on to one.
    face_angle: Option<f64>,
    corner: Box<dyn Controller>,
    edge: Box<dyn Controller>,
    stage: Stage,
}

impl Fall {
    /// The fall of `settings` on `model` starting at `start`: `corner` an LQR following
    /// [`FallSettings::reference`], `edge` the edge balance along [`FallSettings::edge`].
    pub fn new(
        settings: FallSettings,
        model: &Model,
        start: Pose,
        corner: Box<dyn Controller>,
        edge: Box<dyn Controller>,
    ) -> Self {
        let edge_wheel = settings.edge(start);
        let face_angle = match settings.onto {
            Onto::Face(f) => Some(support::edge_angle(
                model,
                edge_wheel,
                &Pose::Face(f).attitude(model),
            )),
            Onto::Edge(_) => None,
        };
        Self {
            settings,
            model: model.clone(),
            edge_wheel,
            edge_pose: support::edge_balance(model, edge_wheel),
            edge_axis: support::axis(model, edge_wheel),
            reference: settings.reference(model, edge_wheel),
            face_angle,
            corner,
            edge,
            stage: match start {
                Pose::Edge(..) => Stage::Edge(settings.start_s - settings.hold_s),
                _ => Stage::Corner,
            },
        }
    }

    /// The body rate along the corner's path at `t`, rad/s: its angles' rates, by a central
    /// difference, turned into body rates for R = Rz(gamma) Ry(beta) Rx(alpha).
    fn path_rate(&self, t: f64) -> Vector3<f64> {
        let h = 1e-4;
        let at = self.reference.at(t);
        let d = (self.reference.at(t + h) - self.reference.at(t - h)) / (2.0 * h);
        let (sa, ca) = at.x.sin_cos();
        let (sb, cb) = at.y.sin_cos();
        Vector3::new(
            d.x - sb * d.z,
            ca * d.y + sa * cb * d.z,
            -sa * d.y + ca * cb * d.z,
        )
    }

    /// The edge law's command on the way to the face from `since` (s): it reads the attitude
    /// turned back about the edge by the path's angle, and the rate less the path's.
    fn towards_face(&mut self, s: &CubeState, dt: f64, since: f64, face: f64) -> Command {
        let path = cubli_control::turn::Heading::new(
            0.0,
            face,
            since + self.settings.hold_s,
            self.settings.duration_s,
        );
        let (angle, h) = (path.at(s.t), 1e-4);
        let rate = (path.at(s.t + h) - path.at(s.t - h)) / (2.0 * h);
        let axis = self.edge_axis;
        let mut seen = *s;
        seen.q = s.q * UnitQuaternion::from_axis_angle(&axis, -angle);
        seen.omega -= axis.into_inner() * rate;
        self.edge.update(&seen, dt)
    }
}

impl Controller for Fall {
    fn name(&self) -> &'static str {
        "fall"
    }

    fn update(&mut self, s: &CubeState, dt: f64) -> Command {
        match self.stage {
            Stage::Corner => {
                // The whole rotation from the edge balance pose (the edge angle alone is the
                // part about the edge, zero at upright too).
                if (self.edge_pose.inverse() * s.q).angle() < self.settings.catch_deg.to_radians() {
                    self.stage = Stage::Edge(s.t);
                    return self.update(s, dt);
                }
                let mut relative = *s;
                relative.omega -= self.path_rate(s.t);
                self.corner.update(&relative, dt)
            }
            Stage::Edge(since) => match self.face_angle {
                None => self.edge.update(s, dt),
                Some(face) => {
                    let theta = support::edge_angle(&self.model, self.edge_wheel, &s.q);
                    if (theta - face).abs() < self.settings.catch_deg.to_radians() {
                        self.stage = Stage::Face;
                        return Command::Volts(Vector3::zeros());
                    }
                    self.towards_face(s, dt, since, face)
                }
            },
            Stage::Face => Command::Volts(Vector3::zeros()),
        }
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        match self.stage {
            Stage::Corner => self.corner.telemetry(),
            Stage::Edge(_) => self.edge.telemetry(),
            Stage::Face => None,
        }
    }
}
