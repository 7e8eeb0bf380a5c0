//! Runs assembled from scenes, plants, controllers and recorders.

pub mod bench;
pub mod budget;
pub mod compare;
pub mod crosscheck;
pub mod single;
pub mod surface;
pub mod tune;

use crate::control::Controller;
use crate::error::Error;
use crate::model::Model;
use crate::plant::Plant;
use crate::sim::{self, Ending, Ideal, Outcome, RunOptions, Trajectory};

/// Runs `plant` under `controller` with a perfect sensor, keeping every record in memory; a
/// run that turns non-finite ends there, its records kept.
pub fn simulate_to_the_end(
    model: &Model,
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    options: &RunOptions,
) -> (Trajectory, Outcome) {
    let mut trajectory = Trajectory::default();
    // An in-memory trajectory cannot fail to record.
    let outcome = sim::run(
        model,
        plant,
        &mut Ideal,
        controller,
        options,
        &mut [&mut trajectory],
    )
    .unwrap_or(Outcome {
        ending: Ending::Completed,
        steps: 0,
        final_state: plant.state(),
    });
    (trajectory, outcome)
}

/// Runs `plant` under `controller` with a perfect sensor, keeping every record in memory.
/// A state that turns non-finite is an error.
pub fn simulate(
    model: &Model,
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    options: &RunOptions,
) -> Result<(Trajectory, Outcome), Error> {
    let (trajectory, outcome) = simulate_to_the_end(model, plant, controller, options);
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
