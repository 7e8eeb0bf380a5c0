//! Runs assembled from scenes, plants, controllers and recorders.

pub mod bench;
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

/// Runs `plant` under `controller` with a perfect sensor, keeping every record in memory.
/// A state that turns non-finite is an error.
pub fn simulate(
    model: &Model,
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    options: &RunOptions,
) -> Result<(Trajectory, Outcome), Error> {
    let mut trajectory = Trajectory::default();
    let outcome = sim::run(
        model,
        plant,
        &mut Ideal,
        controller,
        options,
        &mut [&mut trajectory],
    )
    .expect("in-memory trajectories cannot fail");
    match outcome.ending {
        Ending::NonFinite { t, step } => Err(Error::NonFinite {
            t,
            step,
            kept: None,
        }),
        _ => Ok((trajectory, outcome)),
    }
}

pub use crosscheck::{Crosscheck, Drive, crosscheck};
pub use single::{RecordingRequest, RunReport, RunRequest, run_scene, utc_stamp};
