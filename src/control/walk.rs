//! Walking: the cube rolls across the floor face by face, one step a heading.
//!
//! A step: lying on a face, the cube picks the side face whose outward normal points nearest
//! the step's heading, jumps onto the edge the two faces share (the jump-up's first stage: a
//! wheel spun up and braked), balances there for `hold_s`, and lowers itself onto the side
//! face (the fall's edge stage: the edge's law along a minimum-jerk path of the angle about the
//! edge). Its centre moves one side s towards the heading. Still on the new face for `rest_s`,
//! it takes the next step.
//!
//! The jump-up and the fall steer by the edges through the corner O. Every edge along a wheel
//! axis has the same lever and inertia about itself, so each step's laws are those of the edge
//! through O along the same axis, shown the attitude turned by the world rotation that takes
//! the step's edge balance to that edge's ([`faces::seen_through_o`]); the body rates and the
//! wheels are what they are.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{Command, Controller, Drivers, Phase, Telemetry};
use crate::model::faces::{self, Edge, Face};
use crate::model::{CubeState, Model, Pose, Wheel, support};

/// A walk, as a scene names it: `Walk(path: [0.0, 90.0, 180.0, 270.0])`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WalkSettings {
    /// The steps, each a heading on the floor, deg from x_W towards y_W. A heading must be one
    /// that the floor face's sides point to (the scene's check lists them); a step rolls over
    /// the edge of the side nearest it.
    pub path: Vec<f64>,
    /// Time balanced on each edge before lowering onto the next face, s.
    pub hold_s: f64,
    /// Time lying still on a face before the next step, s.
    pub rest_s: f64,
    /// A step not done within this ends the walk, s.
    pub step_timeout_s: f64,
}

impl Default for WalkSettings {
    fn default() -> Self {
        Self {
            path: vec![0.0],
            hold_s: 0.3,
            rest_s: 0.2,
            step_timeout_s: 8.0,
        }
    }
}

/// The edge balance is settled enough to start lowering within this, rad.
const SETTLED: f64 = 0.01;

/// The laws a walk is made of, built by the scene (which holds the brake, the jump-up's and
/// the fall's settings and the edge's LQR weights). Each is built for the edge through O.
pub trait WalkParts: Send {
    /// The jump-up's first stage onto the edge along `edge`'s axis, holding it until told.
    fn jump(&self, edge: Wheel) -> Result<Box<dyn Controller>, String>;
    /// The fall from the edge along `edge`'s axis onto the face whose normal is `onto`'s axis,
    /// its path starting at `start_s` (s).
    fn fall(&self, edge: Wheel, onto: Wheel, start_s: f64) -> Result<Box<dyn Controller>, String>;
}

/// Where the walk is.
enum Stage {
    /// Lying on a face; still since this time (s), if it is.
    Rest(Option<f64>),
    /// Rising onto the step's edge; balanced there since this time (s), if it is.
    Jump(Option<f64>),
    /// Lowering onto the side face.
    Lower,
    /// The path is walked, or a step failed.
    Done,
}

/// The step under way: its edge and face, the rotation its laws see it through, the law.
struct Step {
    started_s: f64,
    edge: Edge,
    onto: Face,
    /// The twist about the edge from its balance lying on the face left, rad (about 45 deg).
    left: f64,
    seen: UnitQuaternion<f64>,
    law: Box<dyn Controller>,
}

/// The walk supervisor.
pub struct Walk {
    settings: WalkSettings,
    model: Model,
    parts: Box<dyn WalkParts>,
    stage: Stage,
    /// Steps begun.
    begun: usize,
    /// The step under way, or the last.
    step: Option<Step>,
}

impl Walk {
    /// A walk along `settings.path` with the laws of `parts`.
    pub fn new(settings: WalkSettings, model: &Model, parts: Box<dyn WalkParts>) -> Self {
        Self {
            settings,
            model: model.clone(),
            parts,
            stage: Stage::Rest(None),
            begun: 0,
            step: None,
        }
    }

    /// The step's laws' view of `s`: the attitude turned as if on the edge through O.
    fn seen(&self, s: &CubeState) -> CubeState {
        let mut seen = *s;
        if let Some(step) = &self.step {
            seen.q = step.seen * s.q;
        }
        seen
    }

    /// Lying flat on `face` and still.
    fn lying_still(&self, s: &CubeState, face: Face) -> bool {
        faces::lying_still(&self.model, s, face)
    }

    /// Starts the next step from lying on a face, or ends the walk.
    fn begin_step(&mut self, s: &CubeState) {
        let Some(&heading) = self.settings.path.get(self.begun) else {
            self.stage = Stage::Done;
            return;
        };
        let down = faces::face_down(&self.model, &s.q);
        let (onto, _) = faces::face_towards(&self.model, &s.q, down, heading.to_radians());
        let Some(edge) = Edge::between(&self.model, down, onto) else {
            self.stage = Stage::Done;
            return;
        };
        match self.parts.jump(edge.wheel) {
            Ok(law) => {
                self.begun += 1;
                self.step = Some(Step {
                    started_s: s.t,
                    edge,
                    onto,
                    left: edge.angle(&self.model, &s.q),
                    seen: faces::seen_through_o(&self.model, &edge),
                    law,
                });
                self.stage = Stage::Jump(None);
            }
            Err(_) => self.stage = Stage::Done,
        }
    }

    /// Hands the step over from its jump to the fall onto its face, from `t` (s).
    fn lower(&mut self, s: &CubeState) {
        let Some(step) = &self.step else { return };
        // The side face lies at the twist about the edge opposite the one the step left.
        let left = step.left;
        let wheel = step.edge.wheel;
        let onto = Wheel::ALL.into_iter().find(|f| {
            *f != wheel
                && support::edge_angle(&self.model, wheel, &Pose::Face(*f).attitude(&self.model))
                    * left
                    < 0.0
        });
        match onto.map(|f| self.parts.fall(wheel, f, s.t)) {
            Some(Ok(law)) => {
                if let Some(step) = &mut self.step {
                    step.law = law;
                }
                self.stage = Stage::Lower;
            }
            _ => self.stage = Stage::Done,
        }
    }
}

impl Controller for Walk {
    fn name(&self) -> &'static str {
        "walk"
    }

    fn update(&mut self, s: &CubeState, dt: f64) -> Command {
        if let Some(step) = &self.step
            && !matches!(self.stage, Stage::Rest(_) | Stage::Done)
            && s.t - step.started_s > self.settings.step_timeout_s
        {
            self.stage = Stage::Done;
        }
        match self.stage {
            Stage::Rest(since) => {
                let face = faces::face_down(&self.model, &s.q);
                match (self.lying_still(s, face), since) {
                    (false, _) => self.stage = Stage::Rest(None),
                    (true, None) => self.stage = Stage::Rest(Some(s.t)),
                    (true, Some(t0)) if s.t - t0 >= self.settings.rest_s => {
                        self.begin_step(s);
                        if matches!(self.stage, Stage::Jump(_)) {
                            return self.update(s, dt);
                        }
                    }
                    (true, Some(_)) => {}
                }
                Command::Volts(Vector3::zeros())
            }
            Stage::Jump(held) => {
                let seen = self.seen(s);
                let Some(step) = self.step.as_mut() else {
                    return Command::Volts(Vector3::zeros());
                };
                let command = step.law.update(&seen, dt);
                let on_edge = step.law.phase() == Some(Phase::HoldEdge);
                let theta = step.edge.angle(&self.model, &s.q);
                match (on_edge, held) {
                    (false, _) => {}
                    (true, None) => self.stage = Stage::Jump(Some(s.t)),
                    (true, Some(t0)) => {
                        if s.t - t0 >= self.settings.hold_s && theta.abs() < SETTLED {
                            self.lower(s);
                        }
                    }
                }
                command
            }
            Stage::Lower => {
                let seen = self.seen(s);
                let Some(step) = self.step.as_mut() else {
                    return Command::Volts(Vector3::zeros());
                };
                let command = step.law.update(&seen, dt);
                let onto = step.onto;
                if self.lying_still(s, onto) {
                    self.stage = Stage::Rest(None);
                    return Command::Volts(Vector3::zeros());
                }
                command
            }
            Stage::Done => Command::Volts(Vector3::zeros()),
        }
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        match self.stage {
            Stage::Jump(_) | Stage::Lower => self.step.as_ref().and_then(|s| s.law.telemetry()),
            _ => None,
        }
    }

    fn drivers(&self) -> Drivers {
        match (&self.stage, &self.step) {
            (Stage::Jump(_), Some(step)) => step.law.drivers(),
            _ => Drivers::default(),
        }
    }

    fn phase(&self) -> Option<Phase> {
        match (&self.stage, &self.step) {
            (Stage::Jump(_), Some(step)) => step.law.phase(),
            _ => None,
        }
    }
}
