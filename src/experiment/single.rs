//! One scene on one plant, with optional CSV output and a summary.

use std::path::PathBuf;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::plant::{self, PlantKind};
use crate::record::{CsvRecorder, Summary};
use crate::scene::Scene;
use crate::sim::{self, Ending, Ideal, Observer, RunOptions};

/// What to run and where to write it.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    /// Plant to use instead of the scene's own.
    pub plant: Option<PlantKind>,
    /// Duration to use instead of the scene's own, s.
    pub duration: Option<f64>,
    /// Controller to use instead of the scene's own.
    pub controller: Option<ControllerKind>,
    /// Trajectory CSV to write.
    pub csv: Option<PathBuf>,
}

/// Runs the scene and returns its summary. A fall is a result, not an error; a non-finite
/// state is an error, and the CSV keeps the rows written before it.
pub fn run_scene(scene: &Scene, request: &RunRequest) -> Result<Summary, Error> {
    let mut scene = scene.clone();
    if let Some(d) = request.duration {
        if !(d.is_finite() && d >= scene.spec.dt) {
            return Err(Error::Usage(format!(
                "--duration must be a finite number of seconds of at least one step ({} s), got {d}",
                scene.spec.dt
            )));
        }
        scene.spec.duration = d;
    }
    let kind = request.plant.unwrap_or(scene.spec.plant);
    let mut csv = match &request.csv {
        Some(path) => Some(
            CsvRecorder::create(path).map_err(|source| Error::CreateOutput {
                path: path.clone(),
                source,
            })?,
        ),
        None => None,
    };
    let mut plant = plant::build(kind, &scene.plant_config())?;
    let mut controller = scene.build_controller(&scene.controller_spec(request.controller))?;
    let mut summary = Summary::default();
    let options = RunOptions {
        steps: scene.steps(),
        dt: scene.spec.dt,
        stop_on_floor: true,
    };
    let result = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut summary];
        if let Some(c) = csv.as_mut() {
            observers.push(c);
        }
        sim::run(
            &scene.model,
            plant.as_mut(),
            &mut Ideal,
            controller.as_mut(),
            &options,
            &mut observers,
        )
    };
    let outcome = result.map_err(|source| Error::WriteOutput {
        path: request.csv.clone().unwrap_or_default(),
        source,
    })?;
    if let Ending::NonFinite { t, step } = outcome.ending {
        return Err(Error::NonFinite {
            t,
            step,
            kept: request.csv.clone(),
        });
    }
    Ok(summary)
}
