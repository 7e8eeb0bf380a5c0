//! Learning a jump-up's wheel speeds from its trials, in the manner of Muehlebach and
//! D'Andrea's learning algorithm for the Cubli's jump-up (the journal version of "Nonlinear
//! Analysis and Control of a Reaction Wheel-based 3D Inverted Pendulum"): after each trial
//! every stage that did not hold has its speed corrected from what the trial showed.
//!
//! Each stage brakes a spun-up wheel and the cube rises about its edge (or its corner). The
//! trial tells how much energy the brake delivered: the potential energy the centre of mass
//! gained from where the brake began, plus, if the catching law took the cube, the kinetic
//! energy it had then (1/2 w.J w about the pivot). The stage needed m g (h_balance - h_start)
//! and a margin for the catch; [`cubli_control::jump::learnt_speed`] scales the speed by the
//! root of the ratio (the brake delivers the rotor's momentum, so energy goes as speed
//! squared, whatever its losses). A stage that held keeps its speed; the learning ends at the
//! first trial that meets the scene's goal.

use crate::control::{ControllerSpec, Phase};
use crate::error::Error;
use crate::experiment::sweep::{self, AxisValue};
use crate::model::{CubeState, Model, support};
use crate::plant::PlantKind;
use crate::scene::Scene;
use crate::sim::{StepRecord, Trajectory};

/// The energy a stage is given on top of what it needs (`control::jump::LEARNING_MARGIN`).
pub const MARGIN: f64 = crate::control::jump::LEARNING_MARGIN;

/// What one stage of a trial showed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageEnergy {
    /// The energy the brake delivered, J.
    pub delivered: f64,
    /// What reaching the balance needed, J.
    pub needed: f64,
    /// Whether the stage held (the next stage began, or the goal was met).
    pub held: bool,
}

/// One trial: the speeds it ran, what it reached, what it showed, the speeds it leads to.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The edge wheel's speed, rad/s.
    pub edge_speed: f64,
    /// Each corner wheel's speed, rad/s.
    pub corner_speed: f64,
    /// The last stage the supervisor entered.
    pub stage: Option<Phase>,
    /// Whether the trial met the scene's goal.
    pub success: bool,
    /// The edge stage, if its brake came.
    pub edge: Option<StageEnergy>,
    /// The corner stage, if its brake came.
    pub corner: Option<StageEnergy>,
    /// The speeds of the next trial (edge, corner), rad/s.
    pub next: (f64, f64),
}

/// The stage between `brake` and `caught` in `records`: what it delivered and needed to rise
/// to `height` (the centre of mass's height at the stage's balance, m).
fn stage(
    model: &Model,
    records: &[StepRecord],
    brake: Phase,
    caught: Phase,
    height: f64,
) -> Option<StageEnergy> {
    let p = &model.params;
    let start = records.iter().position(|r| r.phase == Some(brake))?;
    let h = |s: &CubeState| s.com_position(model).z;
    let h0 = h(&records[start].state);
    let after = &records[start..];
    let catch = after.iter().find(|r| r.phase == Some(caught));
    let delivered = match catch {
        Some(r) => {
            let w = r.state.omega;
            0.5 * w.dot(&(model.j * w)) + p.m * p.g * (h(&r.state) - h0)
        }
        None => after
            .iter()
            .take_while(|r| r.phase == Some(brake))
            .map(|r| p.m * p.g * (h(&r.state) - h0))
            .fold(f64::NEG_INFINITY, f64::max),
    };
    Some(StageEnergy {
        delivered,
        needed: p.m * p.g * (height - h0),
        held: false,
    })
}

/// Runs up to `trials` jump-ups of `scene` (on `plant`, else its own), learning the speeds;
/// `each` is told every trial as it ends, and with `record` each trial k is recorded to Rerun
/// as `record/trial-k.rrd`. Returns the trials and the scene with the last speeds. A scene
/// whose controller is no jump-up is refused.
pub fn learn(
    scene: &Scene,
    plant: Option<PlantKind>,
    trials: usize,
    record: Option<&std::path::Path>,
    mut each: impl FnMut(&Trial),
) -> Result<(Vec<Trial>, Scene), Error> {
    let ControllerSpec::JumpUp(jump) = scene.spec().controller else {
        return Err(scene
            .error_at(
                "controller",
                "learn-jump learns a jump-up's wheel speeds: the scene's controller must be \
                 JumpUp(..)"
                    .into(),
            )
            .into());
    };
    let model = scene.truth().clone();
    let edge_height = support::edge_lever(&model, jump.edge);
    let corner_height = model.params.l;
    let (mut edge_speed, mut corner_speed) = (jump.edge_speed, jump.corner_speed);
    let mut done = Vec::new();
    let mut current = scene.clone();
    for k in 1..=trials {
        current = with_speeds(scene, edge_speed, corner_speed)?;
        let request = crate::experiment::RunRequest {
            plant,
            recording: record.map(|dir| {
                crate::experiment::RecordingRequest::file(&dir.join(format!("trial-{k}.rrd")))
            }),
            ..Default::default()
        };
        let mut traj = Trajectory::default();
        let report = crate::experiment::run_scene_with(&current, &request, None, &mut [&mut traj])?;
        let success = report.verdict.success;
        let records = &traj.records;
        let reached = records.iter().filter_map(|r| r.phase).next_back();
        let mut edge = stage(
            &model,
            records,
            Phase::BrakeEdge,
            Phase::HoldEdge,
            edge_height,
        );
        let mut corner = stage(
            &model,
            records,
            Phase::BrakeCorner,
            Phase::HoldCorner,
            corner_height,
        );
        if let Some(e) = edge.as_mut() {
            e.held = success || records.iter().any(|r| r.phase == Some(Phase::SpinCorner));
        }
        if let Some(c) = corner.as_mut() {
            c.held = success;
        }
        let step = |speed: f64, s: &Option<StageEnergy>| match s {
            Some(s) if !s.held => {
                cubli_control::jump::learnt_speed(speed, s.delivered, s.needed * (1.0 + MARGIN))
            }
            _ => speed,
        };
        let next = (step(edge_speed, &edge), step(corner_speed, &corner));
        let trial = Trial {
            edge_speed,
            corner_speed,
            stage: reached,
            success,
            edge,
            corner,
            next,
        };
        each(&trial);
        done.push(trial);
        if success {
            break;
        }
        (edge_speed, corner_speed) = next;
    }
    Ok((done, current))
}

/// `scene` with the jump-up's speeds set and no retry within a trial (validated as a scene).
fn with_speeds(scene: &Scene, edge: f64, corner: f64) -> Result<Scene, Error> {
    Ok(sweep::with_fields(
        scene,
        &[
            ("controller.edge_speed", AxisValue::Number(edge)),
            ("controller.corner_speed", AxisValue::Number(corner)),
            // A trial is one attempt: the learning is from trial to trial.
            ("controller.retries", AxisValue::Number(0.0)),
        ],
        None,
    )?)
}
