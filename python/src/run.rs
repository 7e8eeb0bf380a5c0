//! `cubli.run`: a scene run with the scene's controller, a named one or a Python callable, its
//! trajectory returned as arrays; and the `cubli` command's entry.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use cubli::control::{Channel, Command, Controller, ControllerKind, DriveMode, Drivers, Signals};
use cubli::experiment::{RecordingRequest, RunRequest};
use cubli::model::{CubeState, field};
use cubli::plant::PlantKind;
use cubli::record::csv;
use cubli::scene::Scene;
use cubli::sensing::CountsSlot;
use cubli::sim::{Observer, StepRecord};

use crate::errors::{InputError, OutputError, SceneError, admit, run_error, scene_error};
use crate::scene::PyScene;

/// A Python callable in the loop: `f(state) -> volts`, or `-> body torque` with
/// `output="torque"`; with `input="counts"`, `f(counts)` on the sensors' registers. It returns
/// the command, or a dict of the command, its signals' values and its estimate. A raised
/// exception or a reply that cannot be read ends the run (as a controller that stopped
/// answering) and is raised again after it.
struct PyController {
    f: Py<PyAny>,
    /// Whether the callable returns a body torque (N m) for the allocation, not volts.
    torque: bool,
    error: Arc<Mutex<Option<PyErr>>>,
    fault: Option<String>,
    /// With `input="counts"`: where the counts come from, and the front end's description.
    counts: Option<(Arc<Mutex<CountsSlot>>, Py<PyDict>)>,
    /// The signals it named (`signals=`), and their last values.
    channels: Vec<Channel>,
    signals: Signals,
    /// Its drivers' modes and brakes at its last update, and the scene's brake torque (N m).
    drivers: Drivers,
    brake_nm: Option<f64>,
}

/// What a callable returned: its command, its signals' values, its estimate.
struct PyReply {
    command: [f64; 3],
    signals: Vec<f64>,
    estimate: Option<[f64; 7]>,
    drivers: Drivers,
}

impl PyController {
    /// The callable's argument: the measured state's array, or the counts' dict.
    fn argument<'py>(&self, py: Python<'py>, measured: &CubeState) -> PyResult<Bound<'py, PyAny>> {
        let Some((slot, front)) = &self.counts else {
            let state = PyArray1::from_slice(py, &field::values(&CubeState::FIELDS, measured));
            return Ok(state.into_any());
        };
        let slot = slot.lock().unwrap_or_else(|p| p.into_inner());
        let c = slot.counts.as_ref();
        let imus: Vec<Vec<i16>> = c
            .map(|c| c.imus.iter().map(|i| i.to_vec()).collect())
            .unwrap_or_default();
        // Modulo 2^32, as a board's 32-bit timers count them.
        let wheels: Vec<i64> = c
            .map(|c| c.wheels.map(|w| i64::from(w as i32)).to_vec())
            .unwrap_or_default();
        let out = PyDict::new(py);
        out.set_item("t", measured.t)?;
        out.set_item(
            "imus",
            numpy::PyArray2::from_vec2(py, &imus)
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
        )?;
        out.set_item("wheels", PyArray1::from_vec(py, wheels))?;
        out.set_item("front_end", front.bind(py))?;
        Ok(out.into_any())
    }

    /// Reads what the callable returned.
    fn reply(&self, out: &Bound<'_, PyAny>) -> PyResult<PyReply> {
        let (what, unit) = if self.torque {
            ("a body torque", "N m about x_B, y_B, z_B")
        } else {
            ("three wheel voltages", "V")
        };
        let wrong = |got: String| {
            PyValueError::new_err(format!(
                "the controller must return {what} as floats (a sequence or array of 3 \
                 numbers, {unit}), or a dict of them as \"command\" with \"signals\" and \
                 \"estimate\"; it returned {got}"
            ))
        };
        let described = |b: &Bound<'_, PyAny>| {
            b.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| "something else".into())
        };
        let numbers = |b: &Bound<'_, PyAny>, n: usize, what: &str| -> PyResult<Vec<f64>> {
            if b.is_instance_of::<pyo3::types::PyString>() {
                return Err(wrong(format!("the string {b} as {what}")));
            }
            let v: Vec<f64> = b.extract().map_err(|_| wrong(described(b)))?;
            if v.len() != n {
                return Err(wrong(format!("{} values as {what} ({n} wanted)", v.len())));
            }
            Ok(v)
        };
        let Ok(dict) = out.cast::<PyDict>() else {
            let v = numbers(out, 3, "the command")?;
            return Ok(PyReply {
                command: [v[0], v[1], v[2]],
                signals: Vec::new(),
                estimate: None,
                drivers: Drivers::default(),
            });
        };
        let command = dict
            .get_item("command")?
            .ok_or_else(|| wrong("a dict without \"command\"".into()))?;
        let v = numbers(&command, 3, "\"command\"")?;
        let signals = match dict.get_item("signals")? {
            Some(s) => numbers(
                &s,
                self.channels.len(),
                "\"signals\" (one per name in signals=)",
            )?,
            None => vec![f64::NAN; self.channels.len()],
        };
        let estimate = match dict.get_item("estimate")? {
            Some(e) => {
                let e = numbers(
                    &e,
                    7,
                    "\"estimate\" (attitude w, x, y, z; body rate, rad/s)",
                )?;
                Some(std::array::from_fn(|k| e[k]))
            }
            None => None,
        };
        let mut drivers = Drivers::default();
        if let Some(m) = dict.get_item("modes")? {
            drivers.modes = drive_modes(&m).map_err(wrong)?;
        }
        if let Some(b) = dict.get_item("brake")? {
            let b = numbers(&b, 3, "\"brake\" (N m a wheel)")?;
            let cap = self.brake_nm.unwrap_or(0.0);
            if b.iter().any(|t| !(t.is_finite() && *t >= 0.0))
                || (cap == 0.0 && b.iter().any(|t| *t > 0.0))
            {
                return Err(wrong(format!(
                    "the brake torques {b:?} (N m, 0 or more; the scene's brake holds {cap} N m)"
                )));
            }
            drivers.brake = std::array::from_fn(|k| b[k].min(cap));
        }
        Ok(PyReply {
            drivers,
            command: [v[0], v[1], v[2]],
            signals,
            estimate,
        })
    }
}

/// Three drivers' modes by name ("drive", "coast", "short"), or what was wrong with them.
fn drive_modes(m: &Bound<'_, PyAny>) -> Result<[DriveMode; 3], String> {
    let names: Vec<String> = m.extract().map_err(|_| format!("{m} as \"modes\""))?;
    if names.len() != 3 {
        return Err(format!("{} names as \"modes\" (3 wanted)", names.len()));
    }
    let mut out = [DriveMode::Drive; 3];
    for (slot, name) in out.iter_mut().zip(&names) {
        *slot = match name.as_str() {
            "drive" => DriveMode::Drive,
            "coast" => DriveMode::Coast,
            "short" => DriveMode::Short,
            other => {
                return Err(format!(
                    "the mode {other:?} (\"drive\", \"coast\" or \"short\")"
                ));
            }
        };
    }
    Ok(out)
}

impl Controller for PyController {
    fn name(&self) -> &'static str {
        "python"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        if self.fault.is_some() {
            return Command::Volts(Vector3::zeros());
        }
        let reply = Python::attach(|py| -> PyResult<PyReply> {
            let arg = self.argument(py, measured)?;
            let out = self.f.call1(py, (arg,))?;
            self.reply(out.bind(py))
        });
        match reply {
            Ok(r) => {
                self.signals = Signals::default();
                self.signals.extend(r.signals);
                self.drivers = r.drivers;
                if let (Some((slot, _)), Some(e)) = (&self.counts, r.estimate) {
                    let q = nalgebra::Quaternion::new(e[0], e[1], e[2], e[3]);
                    let mut slot = slot.lock().unwrap_or_else(|p| p.into_inner());
                    slot.estimate = Some((
                        nalgebra::UnitQuaternion::from_quaternion(q),
                        Vector3::new(e[4], e[5], e[6]),
                    ));
                }
                let v = Vector3::from(r.command);
                if self.torque {
                    Command::BodyTorque(v)
                } else {
                    Command::Volts(v)
                }
            }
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

    fn channels(&self) -> Vec<Channel> {
        self.channels.clone()
    }

    fn signals(&self) -> Signals {
        self.signals
    }

    fn drivers(&self) -> Drivers {
        self.drivers
    }
}

/// Every record's CSV row, kept.
#[derive(Default)]
struct Columns(Vec<[f64; csv::COLUMNS.len()]>, Vec<Signals>);

impl Observer for Columns {
    fn observe(&mut self, model: &cubli::model::Model, record: &StepRecord) -> std::io::Result<()> {
        self.0.push(csv::values(model, record));
        self.1.push(record.signals);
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

/// What one count is, as a board's configuration says: per IMU its gyro's and
/// accelerometer's count and its axes into B (column by column, or None along B), the
/// encoders' count and speed window, the physics step.
fn front_end<'py>(
    py: Python<'py>,
    f: &cubli::sensing::FrontEnd,
    dt: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let imus: Vec<_> = f.imus.iter().collect();
    out.set_item(
        "gyro_lsb",
        imus.iter()
            .map(|i| f64::from(i.gyro_lsb))
            .collect::<Vec<_>>(),
    )?;
    out.set_item(
        "accel_lsb",
        imus.iter()
            .map(|i| f64::from(i.accel_lsb))
            .collect::<Vec<_>>(),
    )?;
    let axes: Vec<Option<Vec<f64>>> = imus
        .iter()
        .map(|i| i.to_body.map(|m| m.iter().map(|x| f64::from(*x)).collect()))
        .collect();
    out.set_item("to_body", axes)?;
    out.set_item("encoder_lsb", f64::from(f.count_angle))?;
    out.set_item("window", f.window)?;
    out.set_item("dt", dt)?;
    Ok(out)
}

/// The callable in the loop (`None`: the scene's or a named controller), reading what `input`
/// says and reporting `signals`.
fn swapped(
    py: Python<'_>,
    scene: &Scene,
    callable: Option<Py<PyAny>>,
    input: &str,
    signals: &[(String, String)],
    torque: bool,
    error: &Arc<Mutex<Option<PyErr>>>,
) -> PyResult<Option<cubli::experiment::Swapped>> {
    let counts = match (input, callable.is_some()) {
        ("state", _) => None,
        ("counts", true) => Some(
            cubli::experiment::rig::counting_sensor(scene)
                .map_err(|why| InputError::new_err(format!("input=\"counts\": {why}")))?,
        ),
        ("counts", false) => {
            return Err(InputError::new_err(
                "input=\"counts\": only for a callable controller (a built-in one reads the scene's estimate)",
            ));
        }
        (other, _) => {
            return Err(InputError::new_err(format!(
                "input {other:?}: expected \"state\" or \"counts\""
            )));
        }
    };
    if !signals.is_empty() && callable.is_none() {
        return Err(InputError::new_err(
            "signals=: only for a callable controller",
        ));
    }
    let channels = cubli::control::signals::checked(signals).map_err(InputError::new_err)?;
    let swapped = match callable {
        Some(f) => {
            let (sensor, counts) = match counts {
                Some(c) => {
                    let front = front_end(py, &c.front_end, scene.spec().dt)?.unbind();
                    (
                        Some(Box::new(c.sensor) as Box<dyn cubli::sim::Sensor>),
                        Some((c.slot, front)),
                    )
                }
                None => (None, None),
            };
            let controller = Box::new(PyController {
                f,
                torque,
                error: error.clone(),
                fault: None,
                counts,
                channels,
                signals: Signals::default(),
                drivers: Drivers::default(),
                brake_nm: scene.spec().actuator.brake.map(|b| b.torque),
            });
            Some(cubli::experiment::Swapped { controller, sensor })
        }
        None => None,
    };
    Ok(swapped)
}

#[pyfunction]
#[pyo3(signature = (scene, controller=None, plant=None, duration=None, pushes=Vec::new(), record=None, csv=None, allow_large=false, output="volts", overrides=Vec::new(), input="state", signals=Vec::new()))]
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
    input: &str,
    signals: Vec<(String, String)>,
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
        quiet: false,
    };
    let swapped = swapped(py, scene, callable, input, &signals, torque, &error)?;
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
    let names: Vec<&str> = report
        .signals
        .summaries()
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    Ok((json, trajectory(py, &columns, &names)?))
}

/// One float64 array per CSV column, in the CSV's order, then one per controller's signal.
fn trajectory<'py>(
    py: Python<'py>,
    columns: &Columns,
    signals: &[&str],
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (k, name) in csv::COLUMNS.map(|c| c.name).into_iter().enumerate() {
        let column: Vec<f64> = columns.0.iter().map(|row| row[k]).collect();
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    for (k, name) in signals.iter().enumerate() {
        let column: Vec<f64> = columns.1.iter().map(|s| s.get(k)).collect();
        dict.set_item(*name, PyArray1::from_vec(py, column))?;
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
