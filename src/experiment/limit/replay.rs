//! A witness replayed through the rig every run is built with, to check it independently.

use crate::control::{Command, Controller, ControllerKind, Saturation};
use crate::model::{CubeState, Model};
use crate::scene::Scene;

use super::Tail;
use super::case::applied;

/// The rig of `scene` (its push at the witnessed magnitude or any other) on the exact plant
/// with the witness `witness` (volts, or currents with a current limit, per piece of `piece_s`
/// s from the start of push `push`) replayed open loop, then the scene's LQR with tilt-first
/// saturation (behind the recovery law for [`Tail::Recovery`]): the search's own set-up, built
/// the way every run is built, to check a witness independently.
pub fn replay(
    scene: &Scene,
    push: usize,
    witness: &[[f64; 3]],
    piece_s: f64,
    tail: Tail,
) -> Result<crate::sim::Rig, crate::error::Error> {
    use crate::control::{Handover, OpenLoop, OpenLoopSettings, VoltageSegment};
    use crate::experiment::rig::{self, RigRequest};
    let start = scene
        .spec()
        .disturbances
        .get(push)
        .map_or(0.0, |d| d.start());
    let mut rig = rig::build(
        scene,
        &RigRequest {
            plant: Some(crate::plant::PlantKind::Exact),
            controller: Some(scene.controller_spec(Some(ControllerKind::Lqr))),
            ..RigRequest::default()
        },
    )?;
    let schedule = OpenLoopSettings {
        volts: [0.0; 3],
        schedule: witness
            .iter()
            .enumerate()
            .map(|(k, v)| VoltageSegment {
                from: start + k as f64 * piece_s,
                volts: *v,
            })
            .collect(),
    };
    let first: Box<dyn Controller> = match scene.truth.params.i_max {
        None => Box::new(OpenLoop::new(schedule)),
        Some(_) => Box::new(Currents {
            schedule,
            model: scene.truth.clone(),
        }),
    };
    let until = start + witness.len() as f64 * piece_s;
    let mut then = std::mem::replace(
        &mut rig.controller,
        Box::new(OpenLoop::new(Default::default())),
    );
    if tail == Tail::Recovery {
        let law = crate::control::RecoverySettings::default();
        then = Box::new(crate::control::Recovery::<f64>::new(
            &law,
            &scene.model,
            then,
        ));
    }
    rig.controller = Box::new(Handover::new(first, start, until, then));
    rig.saturation = Saturation::TiltFirst;
    Ok(rig)
}

/// A schedule of currents (A, in an open-loop schedule's volts fields), driven as the search
/// drives them ([`applied`]).
struct Currents {
    schedule: crate::control::OpenLoopSettings,
    model: Model,
}

impl Controller for Currents {
    fn name(&self) -> &'static str {
        "currents"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        let i = self.schedule.volts_at(measured.t);
        Command::Volts(applied(&self.model, &i, &measured.wheel_speed))
    }
}
