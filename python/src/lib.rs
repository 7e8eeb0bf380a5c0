//! The Python module `cubli._cubli`: scenes, runs, sweeps and the environments' cubes over
//! the simulator's library. The package `cubli` (python/cubli) wraps it in its documented
//! API and the Gymnasium classes; the arithmetic all happens here, with the GIL released.

mod cube;
mod render;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use numpy::{
    PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2,
};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use cubli::control::{Command, Controller, ControllerKind};
use cubli::experiment::sweep::{self, AxisValue, Sweep};
use cubli::experiment::{RecordingRequest, RunRequest};
use cubli::model::CubeState;
use cubli::plant::PlantKind;
use cubli::record::csv;
use cubli::scene::{Scene, SceneError};
use cubli::sim::{Observer, StepRecord};

use cube::{Cube, OBSERVATION_LEN, Observe, Task};

/// The environments' default scenes, embedded: (name, source, text).
const SCENES: [(&str, &str, &str); 3] = [
    (
        "balance",
        "scenes/gym/balance.ron (embedded)",
        include_str!("../../scenes/gym/balance.ron"),
    ),
    (
        "edge-balance",
        "scenes/gym/edge-balance.ron (embedded)",
        include_str!("../../scenes/gym/edge-balance.ron"),
    ),
    (
        "jump-up",
        "scenes/gym/jump-up.ron (embedded)",
        include_str!("../../scenes/gym/jump-up.ron"),
    ),
];

fn scene_error(e: SceneError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Bad input (the binary's exit code 2) is a `ValueError`, a failed run a `RuntimeError`.
fn run_error(e: cubli::error::Error) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// A number, a sequence of numbers or the name of a choice (`"Exact"`), as a field takes it.
fn axis_value(v: &Bound<'_, PyAny>) -> PyResult<AxisValue> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok(AxisValue::Number(x));
    }
    if let Ok(name) = v.extract::<String>() {
        return Ok(AxisValue::Name(name));
    }
    v.extract::<Vec<f64>>().map(AxisValue::Vector).map_err(|_| {
        PyValueError::new_err(format!(
            "{v}: a field takes a number, a sequence of numbers or the name of a choice"
        ))
    })
}

fn fields(values: &[(String, Bound<'_, PyAny>)]) -> PyResult<Vec<(String, AxisValue)>> {
    values
        .iter()
        .map(|(p, v)| Ok((p.clone(), axis_value(v)?)))
        .collect()
}

/// A JSON value as the Python object `json.loads` makes of it.
fn to_python<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// A validated scene; its fields are read and set by the paths sweeps use.
#[pyclass(name = "Scene", module = "cubli._cubli", from_py_object)]
#[derive(Clone)]
struct PyScene {
    scene: Scene,
}

#[pymethods]
impl PyScene {
    /// Reads scene text; `source` names it in messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<text>"))]
    fn from_text(text: &str, source: &str) -> PyResult<Self> {
        cubli::scene::parse(text, source)
            .map(|scene| Self { scene })
            .map_err(scene_error)
    }

    /// The value of a field.
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_value(self.scene.spec())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let v =
            sweep::path::get(&json, path).map_err(|e| scene_error(self.scene.error_at(path, e)))?;
        to_python(py, &v)
    }

    /// Sets a field (validated with the whole scene; on error the scene is unchanged).
    fn set(&mut self, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = axis_value(value)?;
        self.scene = sweep::with_fields(&self.scene, &[(path, v)], None).map_err(scene_error)?;
        Ok(())
    }

    /// A copy with these fields set.
    fn with_values(&self, values: Vec<(String, Bound<'_, PyAny>)>) -> PyResult<Self> {
        let f = fields(&values)?;
        let refs: Vec<(&str, AxisValue)> = f.iter().map(|(p, v)| (p.as_str(), v.clone())).collect();
        sweep::with_fields(&self.scene, &refs, None)
            .map(|scene| Self { scene })
            .map_err(scene_error)
    }

    /// The whole scene as RON, every field resolved.
    fn to_ron(&self) -> String {
        cubli::scene::to_ron(self.scene.spec())
    }

    #[getter]
    fn source(&self) -> String {
        self.scene.source().to_string()
    }

    #[getter]
    fn name(&self) -> String {
        self.scene.name()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.scene.spec().dt
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.scene.spec().duration
    }

    #[getter]
    fn control_every(&self) -> u64 {
        self.scene.spec().control_every.max(1)
    }

    #[getter]
    fn v_max(&self) -> f64 {
        self.scene.truth().params.v_max
    }

    #[getter]
    fn plant(&self) -> &'static str {
        self.scene.spec().plant.name()
    }

    #[getter]
    fn controller(&self) -> &'static str {
        self.scene.spec().controller.kind().name()
    }

    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scene.warnings().to_vec()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, plant={}, controller={}, duration={} s)",
            self.scene.source(),
            self.plant(),
            self.controller(),
            self.duration()
        )
    }
}

/// Reads and validates a scene file.
#[pyfunction]
fn load_scene(path: PathBuf) -> PyResult<PyScene> {
    cubli::scene::load(&path)
        .map(|scene| PyScene { scene })
        .map_err(scene_error)
}

/// The embedded default scene of an environment (`balance`, `edge-balance`, `jump-up`), or
/// the binary's embedded default (`paper-balance`).
#[pyfunction]
fn default_scene(name: &str) -> PyResult<PyScene> {
    if name == "paper-balance" {
        return PyScene::from_text(
            cubli::scene::DEFAULT_SCENE,
            cubli::scene::DEFAULT_SCENE_NAME,
        );
    }
    let (_, source, text) = SCENES
        .iter()
        .find(|s| s.0 == name)
        .ok_or_else(|| PyValueError::new_err(format!("no default scene {name:?}")))?;
    PyScene::from_text(text, source)
}

/// The measured state as a Python controller gets it: t (s), q (w, x, y, z), omega (rad/s,
/// body), wheel speeds (rad/s), alpha, beta, gamma (rad).
fn state_array(m: &CubeState) -> [f64; 14] {
    let a = m.angles();
    let q = m.q.quaternion();
    [
        m.t,
        q.w,
        q.i,
        q.j,
        q.k,
        m.omega.x,
        m.omega.y,
        m.omega.z,
        m.wheel_speed.x,
        m.wheel_speed.y,
        m.wheel_speed.z,
        a.x,
        a.y,
        a.z,
    ]
}

/// A Python callable in the loop: `f(state) -> volts`. A raised exception or a reply that is
/// not three numbers ends the run (as a controller that stopped answering) and is raised again
/// after it.
struct PyController {
    f: Py<PyAny>,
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
            let state = PyArray1::from_slice(py, &state_array(measured));
            let out = self.f.call1(py, (state,))?;
            let wrong = |got: String| {
                PyValueError::new_err(format!(
                    "the controller must return three wheel voltages as floats (a sequence \
                     or array of 3 numbers, V); it returned {got}"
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
struct Columns(Vec<[f64; csv::COLUMNS]>);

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
    [PlantKind::Rapier, PlantKind::Exact, PlantKind::Paper]
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            PyValueError::new_err(format!("plant {name:?}: expected rapier, exact or paper"))
        })
}

fn controller_kind(name: &str) -> PyResult<ControllerKind> {
    match ControllerKind::parse(name) {
        Some(k) if k != ControllerKind::JumpUp => Ok(k),
        _ => Err(PyValueError::new_err(format!(
            "controller {name:?}: expected fuzzy-pid, pid, lqr, open-loop or a callable"
        ))),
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
            .map_err(|e| PyValueError::new_err(format!("duration: {e}")))?,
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
        rows.saturating_mul((csv::COLUMNS * std::mem::size_of::<f64>()) as u64),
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

/// The command line's refusal of large work, as a `ValueError` that names `allow_large=True`;
/// a warning when the work is long (or large and allowed).
fn admit(work: &cubli::experiment::budget::Work, allow_large: bool) -> PyResult<()> {
    match work.admit(allow_large) {
        Ok(Some(note)) => Python::attach(|py| {
            py.import("warnings")?.call_method1("warn", (note,))?;
            Ok(())
        }),
        Ok(None) => Ok(()),
        Err(e) => Err(PyValueError::new_err(
            e.to_string().replace("--allow-large", "allow_large=True"),
        )),
    }
}

#[pyfunction]
#[pyo3(signature = (scene, controller=None, plant=None, duration=None, pushes=Vec::new(), record=None, csv=None, allow_large=false))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    scene: &PyScene,
    controller: Option<Bound<'py, PyAny>>,
    plant: Option<&str>,
    duration: Option<f64>,
    pushes: Vec<(f64, f64, f64, f64)>,
    record: Option<PathBuf>,
    csv: Option<PathBuf>,
    allow_large: bool,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    let scene = &scene.scene;
    let error = Arc::new(Mutex::new(None));
    let (kind, callable) = match &controller {
        None => (None, None),
        Some(c) if c.is_callable() => (None, Some(c.clone().unbind())),
        Some(c) => (Some(controller_kind(&c.extract::<String>()?)?), None),
    };
    let plant = plant.map(plant_kind).transpose()?;
    let disturbances = pushes
        .iter()
        .map(|p| cubli::sim::checked_push(p.0, p.1, p.2, p.3))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PyValueError::new_err(format!("push: {e}")))?;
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
    let report = report.map_err(run_error)?;
    if let Some(e) = error.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    if let Some(why) = &report.recording_failure {
        return Err(PyRuntimeError::new_err(format!(
            "the recording failed: {why}"
        )));
    }
    let kind = plant.unwrap_or(scene.spec().plant);
    let json = report.to_json(scene, kind, named.name(), csv.as_deref());
    let dict = PyDict::new(py);
    for (k, name) in csv::HEADER.split(',').enumerate() {
        let column: Vec<f64> = columns.0.iter().map(|row| row[k]).collect();
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok((json, dict))
}

/// Runs a sweep file into `out` (a fresh folder when not given); returns the folder.
#[pyfunction(name = "sweep")]
#[pyo3(signature = (path, jobs=None, out=None, allow_large=false))]
fn run_sweep(
    py: Python<'_>,
    path: PathBuf,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    allow_large: bool,
) -> PyResult<PathBuf> {
    let sweep = Sweep::load(&path).map_err(scene_error)?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let jobs = match jobs {
        Some(0) => return Err(PyValueError::new_err("jobs must be at least 1")),
        Some(j) => j.min(cores),
        None => cores,
    };
    let work = cubli::experiment::budget::sweep(sweep.trials(), sweep.trial_seconds(), jobs);
    admit(&work, allow_large)?;
    let out = out.unwrap_or_else(|| {
        std::env::temp_dir().join(format!(
            "cubli-{}-{}-{}",
            sweep.name,
            cubli::experiment::utc_stamp(),
            std::process::id()
        ))
    });
    let stop = Arc::new(AtomicBool::new(false));
    let (folder, flag) = (out.clone(), stop.clone());
    let worker = std::thread::spawn(move || {
        let options = sweep::SweepOptions {
            jobs,
            out: folder,
            shard: sweep::Shard::WHOLE,
            resume: false,
            record_failures: false,
            progress: Box::new(|_, _, _| {}),
            stop: Some(flag),
        };
        sweep::run(&sweep, &options).map(|ran| ran.summary.all_ran(&options.out).err())
    });
    while !worker.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(20)));
        if let Err(e) = py.check_signals() {
            stop.store(true, Ordering::Relaxed);
            let _ = py.detach(|| worker.join());
            return Err(e);
        }
    }
    match worker.join() {
        // Trials that could not run are no outcome: the rows stay, and the caller is told.
        Ok(r) => {
            if let Some(failed) = r.map_err(run_error)? {
                py.import("warnings")?
                    .call_method1("warn", (failed.to_string(),))?;
            }
        }
        Err(_) => return Err(PyRuntimeError::new_err("the sweep's thread panicked")),
    }
    Ok(out)
}

/// Memory one cube holds, bytes, rounded up: its rig (the exact plant's state or Rapier's
/// multibody world, the controller, the sensors) and its observation rows.
fn cube_bytes(plant: PlantKind) -> u64 {
    match plant {
        PlantKind::Rapier => 64_000,
        PlantKind::Exact | PlantKind::Paper => 8_000,
    }
}

/// Time to build one cube at a reset, s, rounded up.
const CUBE_RESET_SECONDS: f64 = 50e-6;

/// Refuses, as the command line refuses large work, `count` cubes of `scene` that would not fit
/// in memory (a `ValueError` naming the limit and `allow_large=True`).
fn admit_cubes(scene: &Scene, count: usize, allow_large: bool) -> PyResult<()> {
    use cubli::experiment::budget::Work;
    let each = cube_bytes(scene.spec().plant);
    let work = Work::seconds_of(
        &format!("building {count} cubes"),
        count as f64 * CUBE_RESET_SECONDS,
    )
    .holding(
        &format!("{count} cubes (about {} kB each)", each / 1000),
        (count as u64).saturating_mul(each),
    )
    .advising("Step fewer cubes (num_envs)");
    admit(&work, allow_large)
}

/// N cubes of one task, stepped together (in parallel above a few). Usable from any Python
/// thread, one call at a time (Python's borrow of the object makes each call exclusive), and
/// dropped from any: a rig may hold a live viewer's channel, which is not Sync, so the cubes
/// sit behind a mutex that exclusive calls pass without locking.
#[pyclass(name = "Cubes", module = "cubli._cubli")]
struct PyCubes {
    task: Task,
    cubes: Mutex<Vec<Option<Cube>>>,
}

/// A reset: the cube, its fields (path, value) and its seed.
type Reset<'py> = (usize, Vec<(String, Bound<'py, PyAny>)>, u64);

/// Cubes stepped in parallel from this many on (below it, threads cost more than they give).
const PARALLEL_FROM: usize = 8;

impl PyCubes {
    /// The cubes, for a call that holds the object exclusively.
    fn cubes(&mut self) -> &mut Vec<Option<Cube>> {
        self.cubes
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn cube(&mut self, i: usize) -> PyResult<&mut Cube> {
        self.cubes()
            .get_mut(i)
            .and_then(Option::as_mut)
            .ok_or_else(|| PyIndexError::new_err(format!("cube {i} is not reset")))
    }
}

#[pymethods]
impl PyCubes {
    #[new]
    #[pyo3(signature = (scene, count, observe="measured", brakes=false, error_scale_deg=10.0, baseline="lqr", allow_large=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scene: &PyScene,
        count: usize,
        observe: &str,
        brakes: bool,
        error_scale_deg: f64,
        baseline: &str,
        allow_large: bool,
    ) -> PyResult<Self> {
        admit_cubes(&scene.scene, count, allow_large)?;
        let observe = match observe {
            "measured" => Observe::Measured,
            "raw" if scene.scene.spec().sensors.is_some() => Observe::Raw,
            "raw" => {
                return Err(PyValueError::new_err(format!(
                    "{}: observe=\"raw\" needs `sensors` in the scene",
                    scene.scene.source()
                )));
            }
            o => {
                return Err(PyValueError::new_err(format!(
                    "observe {o:?}: expected \"measured\" or \"raw\""
                )));
            }
        };
        let baseline = match ControllerKind::parse(baseline) {
            Some(k) if k != ControllerKind::OpenLoop => k,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "baseline {baseline:?}: expected lqr, pid, fuzzy-pid or jump-up"
                )));
            }
        };
        if !(error_scale_deg > 0.0 && error_scale_deg.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "error_scale_deg must be above 0, got {error_scale_deg}"
            )));
        }
        Ok(Self {
            task: Task {
                json: serde_json::to_value(scene.scene.spec())
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
                scene: scene.scene.clone(),
                observe,
                brakes,
                error_scale: cubli::model::frames::to_rad(error_scale_deg),
                baseline,
            },
            cubes: Mutex::new((0..count).map(|_| None).collect()),
        })
    }

    #[getter]
    fn observation_len(&self) -> usize {
        OBSERVATION_LEN
    }

    #[getter]
    fn action_len(&self) -> usize {
        self.task.action_len()
    }

    /// Starts new episodes: for each (cube, fields, seed), a fresh rig of the scene with those
    /// fields and that seed; writes their first observations into the rows of `obs`.
    fn reset(
        &mut self,
        py: Python<'_>,
        items: Vec<Reset<'_>>,
        mut obs: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<()> {
        let n = self.cubes().len();
        let mut jobs = Vec::with_capacity(items.len());
        for (i, f, seed) in &items {
            if *i >= n {
                return Err(PyIndexError::new_err(format!("cube {i} of {n}")));
            }
            jobs.push((*i, fields(f)?, *seed));
        }
        let task = &self.task;
        let built: Vec<(usize, Result<Cube, SceneError>)> = py.detach(|| {
            jobs.into_par_iter()
                .map(|(i, f, seed)| (i, Cube::new(task, &f, seed)))
                .collect()
        });
        let obs = obs
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        for (i, cube) in built {
            let cube = cube.map_err(scene_error)?;
            cube.observation(&mut obs[i * OBSERVATION_LEN..(i + 1) * OBSERVATION_LEN]);
            if let Some(old) = self.cubes()[i].as_mut() {
                old.finish_recording();
            }
            self.cubes()[i] = Some(cube);
        }
        Ok(())
    }

    /// Steps every cube whose `active` entry is true with its row of `actions`; writes the
    /// observations, rewards and terminations into the given arrays (the others' rows are
    /// left as they are).
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        active: numpy::PyReadonlyArray1<'_, bool>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let n = self.cubes().len();
        let a_len = self.task.action_len();
        let bad =
            |what: &str| PyValueError::new_err(format!("{what}: wrong shape or not contiguous"));
        let actions = actions.as_slice().map_err(|_| bad("actions"))?;
        let active = active.as_slice().map_err(|_| bad("active"))?;
        let obs = obs.as_slice_mut().map_err(|_| bad("obs"))?;
        let rewards = rewards.as_slice_mut().map_err(|_| bad("rewards"))?;
        let terminated = terminated.as_slice_mut().map_err(|_| bad("terminated"))?;
        if actions.len() != n * a_len
            || active.len() != n
            || obs.len() != n * OBSERVATION_LEN
            || rewards.len() != n
            || terminated.len() != n
        {
            return Err(bad("arrays"));
        }
        if let Some(i) = (0..n).find(|i| active[*i] && self.cubes()[*i].is_none()) {
            return Err(PyIndexError::new_err(format!("cube {i} is not reset")));
        }
        let one = |(cube, (a, on)): (&mut Option<Cube>, (&[f32], &bool))| {
            let cube = cube.as_mut().filter(|_| *on)?;
            let (reward, ended) = cube.step(a);
            let mut o = [0f32; OBSERVATION_LEN];
            cube.observation(&mut o);
            Some((reward, ended, o))
        };
        let stepped: Vec<Option<(f64, bool, [f32; OBSERVATION_LEN])>> = py.detach(|| {
            let work = self
                .cubes()
                .par_iter_mut()
                .zip(actions.par_chunks(a_len).zip(active.par_iter()));
            if n >= PARALLEL_FROM {
                work.map(one).collect()
            } else {
                work.with_min_len(n.max(1)).map(one).collect()
            }
        });
        for (i, s) in stepped.into_iter().enumerate() {
            if let Some((reward, ended, o)) = s {
                rewards[i] = reward;
                terminated[i] = ended;
                obs[i * OBSERVATION_LEN..(i + 1) * OBSERVATION_LEN].copy_from_slice(&o);
            }
        }
        Ok(())
    }

    /// What cube `i`'s last step did: t, tilt and balance error (deg), wheel speeds, currents,
    /// volts, the active disturbances' bits, how the episode ended (None while it goes on).
    fn info<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let cube = self.cube(i)?;
        let s = cube.info();
        let d = PyDict::new(py);
        d.set_item("t", s.t)?;
        d.set_item("tilt_deg", cubli::model::frames::to_deg(s.tilt))?;
        d.set_item(
            "balance_error_deg",
            cubli::model::frames::to_deg(s.balance_error),
        )?;
        d.set_item("wheel_speed", PyArray1::from_slice(py, &s.wheel_speed))?;
        d.set_item("current", PyArray1::from_slice(py, &s.current))?;
        d.set_item("volts", PyArray1::from_slice(py, &s.volts))?;
        let active: Vec<usize> = (0..64).filter(|k| s.active & (1u64 << k) != 0).collect();
        d.set_item("disturbances_active", active)?;
        d.set_item("ending", cube.ended().map(|e| e.name()))?;
        Ok(d)
    }

    /// Every cube's `info` at once, as arrays (a cube not reset reads zeros): t (s),
    /// tilt_deg, balance_error_deg, wheel_speed, current, volts (N x 3), disturbances_active
    /// (N, bit k set while disturbance k acts).
    fn infos<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let cubes = self.cubes();
        let n = cubes.len();
        let all: Vec<cube::StepInfo> = (cubes.iter())
            .map(|c| c.as_ref().map(Cube::info).unwrap_or_default())
            .collect();
        let deg = cubli::model::frames::to_deg;
        let column = |f: &dyn Fn(&cube::StepInfo) -> f64| all.iter().map(f).collect::<Vec<f64>>();
        let triple = |f: &dyn Fn(&cube::StepInfo) -> [f64; 3]| -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
            PyArray1::from_vec(py, all.iter().flat_map(f).collect()).reshape([n, 3])
        };
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, column(&|s| s.t)))?;
        d.set_item("tilt_deg", PyArray1::from_vec(py, column(&|s| deg(s.tilt))))?;
        d.set_item(
            "balance_error_deg",
            PyArray1::from_vec(py, column(&|s| deg(s.balance_error))),
        )?;
        d.set_item("wheel_speed", triple(&|s| s.wheel_speed)?)?;
        d.set_item("current", triple(&|s| s.current)?)?;
        d.set_item("volts", triple(&|s| s.volts)?)?;
        d.set_item(
            "disturbances_active",
            PyArray1::from_vec(py, all.iter().map(|s| s.active).collect()),
        )?;
        Ok(d)
    }

    /// The disturbances of cube `i`'s episode: (start s, end s, label).
    fn events(&mut self, i: usize) -> PyResult<Vec<(f64, f64, String)>> {
        Ok(self.cube(i)?.events())
    }

    /// The action the baseline controller would take now, per cube (rows of `out`).
    fn baseline_actions(
        &mut self,
        py: Python<'_>,
        mut out: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<()> {
        let a_len = self.task.action_len();
        let out = out
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if out.len() != self.cubes().len() * a_len {
            return Err(PyValueError::new_err("out: wrong shape"));
        }
        py.detach(|| {
            self.cubes()
                .par_iter_mut()
                .zip(out.par_chunks_mut(a_len))
                .try_for_each(|(c, o)| {
                    if let Some(c) = c.as_mut() {
                        o.copy_from_slice(&c.baseline_action()?);
                    }
                    Ok(())
                })
        })
        .map_err(scene_error)
    }

    /// A picture of cube `i`, height x width x 3 (RGB, uint8).
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if width < 16 || height < 16 || width > 4096 || height > 4096 {
            return Err(PyValueError::new_err(format!(
                "a picture of {width} x {height}: 16 to 4096 pixels a side"
            )));
        }
        let cube = self.cube(i)?;
        let (model, state) = (cube.model().clone(), cube.state());
        let pixels = py.detach(|| render::draw(&model, &state, width, height));
        PyArray1::from_vec(py, pixels).reshape([height as usize, width as usize, 3])
    }

    /// Records cube `i`'s episode to the .rrd file `path` (a free variant of it if the name is
    /// taken) and a viewer at `connect` (a Rerun URL), until its next reset or
    /// `finish_recording`.
    #[pyo3(signature = (i, path, connect=None))]
    fn record(&mut self, i: usize, path: PathBuf, connect: Option<String>) -> PyResult<()> {
        let mut r = RecordingRequest::file(&path);
        // The environments name their episodes' files: an earlier file of that name stays.
        r.naming = cubli::record::file::Naming::Fresh;
        if let Some(url) = connect {
            r.live = cubli::record::viewer::Live::Connect(url);
        }
        self.cube(i)?.record(&r).map_err(PyValueError::new_err)
    }

    /// Ends cube `i`'s recording; returns its file.
    fn finish_recording(&mut self, i: usize) -> PyResult<Option<PathBuf>> {
        Ok(self.cube(i)?.finish_recording())
    }

    /// The scene of cube `i`'s episode (with its drawn fields and seed).
    fn scene(&mut self, i: usize) -> PyResult<PyScene> {
        Ok(PyScene {
            scene: self.cube(i)?.scene().clone(),
        })
    }
}

impl Drop for PyCubes {
    fn drop(&mut self) {
        for c in self.cubes().iter_mut().flatten() {
            c.finish_recording();
        }
    }
}

/// The binary's command line on `argv` (the program's name first), in this process: what the
/// package's `cubli` command runs. Returns the exit code (clap ends the process itself on
/// `--help`, `--version` and bad usage).
#[pyfunction]
fn main(py: Python<'_>, argv: Vec<String>) -> i32 {
    py.detach(|| cubli::cli::run_with(cubli::control::registry::Registry::new(), argv))
}

#[pymodule]
fn _cubli(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScene>()?;
    m.add_class::<PyCubes>()?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(default_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(main, m)?)?;
    m.add("CSV_COLUMNS", csv::HEADER.split(',').collect::<Vec<_>>())?;
    m.add(
        "STATE_FIELDS",
        [
            "t", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "OmA", "OmB", "OmC", "alpha", "beta",
            "gamma",
        ]
        .to_vec(),
    )?;
    m.add("OBSERVATION_LEN", OBSERVATION_LEN)?;
    Ok(())
}
