//! Runs assembled from scenes, plants, controllers and recorders.

pub mod bench;
pub mod budget;
pub mod compare;
pub mod crosscheck;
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

/// Runs the rig keeping every record in memory. A state that turns non-finite is an error.
pub fn simulate(rig: &mut Rig) -> Result<(Trajectory, Outcome), Error> {
    let (trajectory, outcome) = simulate_to_the_end(rig);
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
pub use single::{RecordingRequest, RunReport, RunRequest, run_scene, utc_stamp};
