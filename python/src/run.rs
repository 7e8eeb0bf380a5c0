//! `cubli.run`: a scene run with the scene's controller, a named one or a Python callable, its
//! trajectory returned as arrays; and the `cubli` command's entry.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use cubli::control::{Command, Controller, ControllerKind};
use cubli::experiment::{RecordingRequest, RunRequest};
use cubli::model::{CubeState, field};
use cubli::plant::PlantKind;
use cubli::record::csv;
use cubli::scene::Scene;
use cubli::sim::{Observer, StepRecord};

use crate::errors::{InputError, OutputError, SceneError, admit, run_error, scene_error};
use crate::scene::PyScene;

/// A Python callable in the loop: `f(state) -> volts`, or `-> body torque` with
/// `output="torque"`. A raised exception or a reply that is not three numbers ends the run (as a
/// controller that stopped answering) and is raised again after it.
struct PyController {
    f: Py<PyAny>,
    /// Whether the callable returns a body torque (N m) for the allocation, not volts.
    torque: bool,
    error: Arc<Mutex<Option<PyErr>>>,
    fault: Option<String>,
}

impl Controller for PyController {
    fn name(&self) -> &'static str {
        "python"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        if self.fault.is_some() {
            return Command::Volts(Vector3::zeros());
        }
        let reply = Python::attach(|py| -> PyResult<[f64; 3]> {
            let state = PyArray1::from_slice(py, &field::values(&CubeState::FIELDS, measured));
            let out = self.f.call1(py, (state,))?;
            let (what, unit) = if self.torque {
                ("a body torque", "N m about x_B, y_B, z_B")
            } else {
                ("three wheel voltages", "V")
            };
            let wrong = |got: String| {
                PyValueError::new_err(format!(
                    "the controller must return {what} as floats (a sequence or array of 3 \
                     numbers, {unit}); it returned {got}"
                ))
            };
            let bound = out.bind(py);
            if bound.is_instance_of::<pyo3::types::PyString>() {
                return Err(wrong(format!("the string {bound}")));
            }
            let v: Vec<f64> = bound.extract().map_err(|_| {
                wrong(
                    bound
                        .repr()
                        .map(|r| r.to_string())
                        .unwrap_or_else(|_| "something else".into()),
                )
            })?;
            <[f64; 3]>::try_from(v.as_slice()).map_err(|_| wrong(format!("{} values", v.len())))
        });
        match reply {
            Ok(v) if self.torque => Command::BodyTorque(Vector3::from(v)),
            Ok(v) => Command::Volts(Vector3::from(v)),
            Err(e) => {
                self.fault = Some(e.to_string());
                *self.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                Command::Volts(Vector3::zeros())
            }
        }
    }

    fn fault(&self) -> Option<String> {
        self.fault.clone()
    }
}

/// Every record's CSV row, kept.
#[derive(Default)]
struct Columns(Vec<[f64; csv::COLUMNS.len()]>);

impl Observer for Columns {
    fn observe(&mut self, model: &cubli::model::Model, record: &StepRecord) -> std::io::Result<()> {
        self.0.push(csv::values(model, record));
        Ok(())
    }
}

/// Steps between two looks for a pending Ctrl-C.
const SIGNAL_EVERY: u64 = 2000;

/// Stops the run with Ctrl-C: every [`SIGNAL_EVERY`] steps it asks Python for pending signals.
struct Interrupt {
    seen: Arc<Mutex<Option<PyErr>>>,
}

impl Observer for Interrupt {
    fn observe(&mut self, _: &cubli::model::Model, record: &StepRecord) -> std::io::Result<()> {
        if !record.step.is_multiple_of(SIGNAL_EVERY) {
            return Ok(());
        }
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => Ok(()),
            Err(e) => {
                *self.seen.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                Err(std::io::Error::new(
                    std::io::ErrorKind::Interrupted,
                    "interrupted",
                ))
            }
        }
    }
}

fn plant_kind(name: &str) -> PyResult<PlantKind> {
    PlantKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            InputError::new_err(format!(
                "plant {name:?}: expected rapier, rapier-rigid, exact or paper"
            ))
        })
}

/// The `controller` argument: a built-in controller's name, or a callable `f(state) -> volts`.
pub(crate) enum ControllerArg {
    Named(ControllerKind),
    Callable(Py<PyAny>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for ControllerArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_callable() {
            return Ok(ControllerArg::Callable(obj.to_owned().unbind()));
        }
        let expected = "expected fuzzy-pid, pid, lqr, nonlinear, turn, open-loop or a callable";
        let Ok(name) = obj.extract::<String>() else {
            return Err(InputError::new_err(format!(
                "controller {}: {expected}",
                obj.to_owned()
            )));
        };
        match ControllerKind::parse(&name) {
            Some(k) if k != ControllerKind::JumpUp => Ok(ControllerArg::Named(k)),
            _ => Err(InputError::new_err(format!(
                "controller {name:?}: {expected}"
            ))),
        }
    }
}

/// Runs a scene; returns the summary as `--json` prints it and the CSV's columns.
/// Time of one call of a Python controller, s (measured on the reference machine, rounded up).
const PY_CALL_SECONDS: f64 = 10e-6;

/// Refuses (a `ValueError` naming the limit) a run the command line would refuse for its time,
/// disk or memory: the run, its outputs, the trajectory arrays it returns and the calls of a
/// Python controller; a warning when it is long.
#[allow(clippy::too_many_arguments)]
fn admit_run(
    scene: &Scene,
    plant: Option<PlantKind>,
    kind: Option<ControllerKind>,
    callable: bool,
    duration: Option<f64>,
    csv: Option<&std::path::Path>,
    record: Option<&std::path::Path>,
    allow_large: bool,
) -> PyResult<()> {
    use cubli::experiment::budget;
    let scene = match duration {
        Some(d) => scene
            .with_duration(d)
            .map_err(|e| SceneError::new_err(format!("duration: {e}")))?,
        None => scene.clone(),
    };
    let rows = scene.steps() + 1;
    let spec = scene.controller_spec(kind);
    let recording = record.map(RecordingRequest::file);
    let mut work = budget::single_run(
        &scene,
        plant.unwrap_or(scene.spec().plant),
        &spec,
        None,
        None,
        csv,
        recording.as_ref(),
    )
    .holding(
        "the returned trajectory",
        rows.saturating_mul((csv::COLUMNS.len() * std::mem::size_of::<f64>()) as u64),
    )
    .advising("Shorten the run (duration=), enlarge `dt`, record less");
    if callable {
        let calls = scene.steps() / scene.spec().control_every.max(1);
        work = work.and(budget::Work::seconds_of(
            &format!("{calls} calls of the Python controller"),
            calls as f64 * PY_CALL_SECONDS,
        ));
    }
    admit(&work, allow_large)
}

/// Whether a callable's `output` is a body torque (`"torque"`) rather than volts (`"volts"`).
fn returns_torque(output: &str) -> PyResult<bool> {
    match output {
        "volts" => Ok(false),
        "torque" => Ok(true),
        other => Err(InputError::new_err(format!(
            "output {other:?}: expected \"volts\" or \"torque\""
        ))),
    }
}

/// `scene` with `overrides` (path, RON text) set, as `--set` sets them.
fn with_overrides(scene: &Scene, overrides: &[(String, String)]) -> PyResult<Scene> {
    let set = overrides
        .iter()
        .map(|(p, v)| format!("{p}={v}").parse::<cubli::experiment::overrides::Override>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| InputError::new_err(format!("overrides: {e}")))?;
    cubli::experiment::overrides::apply(scene.clone(), &set).map_err(scene_error)
}

#[pyfunction]
#[pyo3(signature = (scene, controller=None, plant=None, duration=None, pushes=Vec::new(), record=None, csv=None, allow_large=false, output="volts", overrides=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<'py>(
    py: Python<'py>,
    scene: &PyScene,
    controller: Option<ControllerArg>,
    plant: Option<&str>,
    duration: Option<f64>,
    pushes: Vec<(f64, f64, f64, f64)>,
    record: Option<PathBuf>,
    csv: Option<PathBuf>,
    allow_large: bool,
    output: &str,
    overrides: Vec<(String, String)>,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    let scene = &with_overrides(&scene.scene, &overrides)?;
    let torque = returns_torque(output)?;
    let error = Arc::new(Mutex::new(None));
    let (kind, callable) = match controller {
        None => (None, None),
        Some(ControllerArg::Callable(f)) => (None, Some(f)),
        Some(ControllerArg::Named(k)) => (Some(k), None),
    };
    let plant = plant.map(plant_kind).transpose()?;
    let disturbances = pushes
        .iter()
        .map(|p| cubli::sim::checked_push(p.0, p.1, p.2, p.3))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| InputError::new_err(format!("push: {e}")))?;
    // Never an input as an output, nor one output twice, as on the command line.
    let outputs: Vec<(&str, &std::path::Path)> = [("csv", &csv), ("record", &record)]
        .into_iter()
        .filter_map(|(name, p)| p.as_deref().map(|p| (name, p)))
        .collect();
    cubli::record::file::check_outputs(scene.files(), &outputs).map_err(|e| run_error(e.into()))?;
    admit_run(
        scene,
        plant,
        kind,
        callable.is_some(),
        duration,
        csv.as_deref(),
        record.as_deref(),
        allow_large,
    )?;
    let request = RunRequest {
        plant,
        duration,
        controller: kind,
        csv: csv.clone(),
        recording: record.as_deref().map(RecordingRequest::file),
        disturbances,
        remote: None,
    };
    let swapped: Option<Box<dyn Controller>> = callable.map(|f| {
        Box::new(PyController {
            f,
            torque,
            error: error.clone(),
            fault: None,
        }) as Box<dyn Controller>
    });
    let named = if swapped.is_some() {
        ControllerKind::Custom("python")
    } else {
        scene.controller_spec(kind).kind()
    };
    let interrupted = Arc::new(Mutex::new(None));
    let (report, columns) = py.detach(|| {
        let mut columns = Columns::default();
        let mut interrupt = Interrupt {
            seen: interrupted.clone(),
        };
        let report = cubli::experiment::run_scene_with(
            scene,
            &request,
            swapped,
            &mut [&mut columns, &mut interrupt],
        );
        (report, columns)
    });
    if let Some(e) = interrupted.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    let mut report = report.map_err(run_error)?;
    if let Some(e) = error.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    // As on the command line: an error, the rows before it written.
    if let Some(e) = report.non_finite.take() {
        return Err(run_error(e));
    }
    if let Some(why) = &report.recording_failure {
        return Err(OutputError::new_err(format!("the recording failed: {why}")));
    }
    let kind = plant.unwrap_or(scene.spec().plant);
    let json = report.to_json(scene, kind, named.name(), csv.as_deref());
    Ok((json, trajectory(py, &columns)?))
}

/// One float64 array per CSV column, in the CSV's order.
fn trajectory<'py>(py: Python<'py>, columns: &Columns) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (k, name) in csv::COLUMNS.map(|c| c.name).into_iter().enumerate() {
        let column: Vec<f64> = columns.0.iter().map(|row| row[k]).collect();
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok(dict)
}

/// The wheel voltages (V) the simulator's allocation gives for `torque` (N m about x_B, y_B,
/// z_B) at `wheel_speeds` (rad/s) on `scene`'s nominal model: its saturation rule, supply and
/// current limit and failed wheel, as for a Rust controller's body torque.
#[pyfunction]
pub(crate) fn volts_for_torque(
    scene: &PyScene,
    torque: [f64; 3],
    wheel_speeds: [f64; 3],
) -> PyResult<[f64; 3]> {
    let s = &scene.scene;
    if !torque.iter().chain(&wheel_speeds).all(|x| x.is_finite()) {
        return Err(InputError::new_err(format!(
            "torque {torque:?}, wheel_speeds {wheel_speeds:?}: must be finite"
        )));
    }
    let spec = s.spec();
    let volts = cubli::control::allocation::volts_in::<f64>(
        s.model(),
        &Vector3::from(torque),
        &Vector3::from(wheel_speeds),
        spec.failed_wheel.map(|w| w.index()),
        spec.saturation,
    );
    Ok(volts.into())
}

/// The binary's command line on `argv` (the program's name first), in this process: what the
/// package's `cubli` command runs. Returns the exit code (clap ends the process itself on
/// `--help`, `--version` and bad usage).
#[pyfunction]
pub(crate) fn main(py: Python<'_>, argv: Vec<String>) -> i32 {
    py.detach(|| cubli::cli::run_with(cubli::control::registry::Registry::new(), argv))
}
