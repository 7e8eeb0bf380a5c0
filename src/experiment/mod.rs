//! Runs assembled from scenes, plants, controllers and recorders.

pub mod bench;
pub mod budget;
pub mod capture;
pub mod compare;
pub mod crosscheck;
pub mod learn_jump;
pub mod limit;
pub mod overrides;
mod peer_config;
pub mod plot_runs;
pub mod rig;
pub mod single;
pub mod surface;
pub mod sweep;
pub mod tune;

use crate::error::Error;
use crate::sim::{self, Ending, Outcome, Rig, Trajectory};

/// Runs the rig keeping every record in memory; a run that turns non-finite ends there, its
/// records kept.
pub fn simulate_to_the_end(rig: &mut Rig) -> (Trajectory, Outcome) {
    let mut trajectory = Trajectory::default();
    // An in-memory trajectory cannot fail to record.
    let outcome = sim::run(rig, &mut [&mut trajectory]).unwrap_or(Outcome {
        ending: Ending::Completed,
        steps: 0,
        final_state: rig.plant.state(),
    });
    (trajectory, outcome)
}

/// The error of a run whose controller outside the simulator failed: why, and when.
pub(crate) fn lost(rig: &Rig, ending: Ending) -> Option<Error> {
    let Ending::Lost { t, step } = ending else {
        return None;
    };
    let why = rig.controller.fault().unwrap_or_default();
    Some(Error::Lost(crate::error::Lost { why, t, step }))
}

/// Runs the rig keeping every record in memory. A state that turns non-finite, or a
/// controller outside the simulator that fails, is an error.
pub fn simulate(rig: &mut Rig) -> Result<(Trajectory, Outcome), Error> {
    let (trajectory, outcome) = simulate_to_the_end(rig);
    if let Some(e) = lost(rig, outcome.ending) {
        return Err(e);
    }
    match outcome.ending {
        Ending::NonFinite { t, step, culprit } => Err(Error::NonFinite {
            t,
            step,
            culprit,
            kept: None,
        }),
        _ => Ok((trajectory, outcome)),
    }
}

pub use crosscheck::{Crosscheck, Drive, crosscheck};
pub use single::{
    RecordingRequest, RunReport, RunRequest, Swapped, rerun_recorder, run_scene, run_scene_with,
    utc_stamp,
};
