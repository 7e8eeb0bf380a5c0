//! `Cubes`: the environments' N cubes stepped together (in parallel above a few).

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{
    PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2,
};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use cubli::experiment::RecordingRequest;
use cubli::experiment::sweep::AxisValue;
use cubli::plant::PlantKind;
use cubli::scene::{Scene, SceneError};

use crate::cube::{Cube, Shaping, Task, TaskKind};
use crate::errors::{InputError, admit, scene_error};
use crate::observe::{OBSERVATION_LEN, Observe};
use crate::scene::{PyScene, fields};

/// Memory one cube holds, bytes, rounded up: its rig (the exact plant's state or Rapier's
/// multibody world, the controller, the sensors) and its observation rows.
fn cube_bytes(plant: PlantKind) -> u64 {
    match plant {
        PlantKind::Rapier => 64_000,
        PlantKind::RapierRigid => 24_000,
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
pub(crate) struct PyCubes {
    task: Task,
    /// The scaled observation's angle scale theta_s, rad.
    angle_scale: f64,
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
    #[pyo3(signature = (scene, count, task, observe="measured", allow_large=false, edge_bonus=0.0, corner_bonus=0.0))]
    fn new(
        scene: &PyScene,
        count: usize,
        task: &str,
        observe: &str,
        allow_large: bool,
        edge_bonus: f64,
        corner_bonus: f64,
    ) -> PyResult<Self> {
        admit_cubes(&scene.scene, count, allow_large)?;
        let kind = TaskKind::named(task).ok_or_else(|| {
            let names: Vec<_> = TaskKind::ALL.iter().map(|t| t.name).collect();
            InputError::new_err(format!(
                "task {task:?}: expected one of {}",
                names.join(", ")
            ))
        })?;
        let observe = match Observe::ALL.iter().find(|(name, _)| *name == observe) {
            Some((_, Observe::Raw)) if scene.scene.spec().sensors.is_none() => {
                return Err(InputError::new_err(format!(
                    "{}: observe=\"raw\" needs `sensors` in the scene",
                    scene.scene.source()
                )));
            }
            Some((_, o)) => *o,
            None => {
                return Err(InputError::new_err(format!(
                    "observe {observe:?}: expected \"measured\" or \"raw\""
                )));
            }
        };
        Ok(Self {
            task: Task {
                json: cubli::experiment::sweep::path::scene_json(scene.scene.spec())
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
                scene: scene.scene.clone(),
                observe,
                brakes: kind.brakes,
                error_scale: cubli::model::frames::to_rad(kind.error_scale_deg),
                baseline: kind.baseline,
                reach_sides: kind.reach_sides,
                shaping: Shaping {
                    edge: edge_bonus,
                    corner: corner_bonus,
                },
            },
            angle_scale: cubli::model::frames::to_rad(kind.angle_scale_deg),
            cubes: Mutex::new((0..count).map(|_| None).collect()),
        })
    }

    #[getter]
    fn observation_len(&self) -> usize {
        OBSERVATION_LEN
    }

    /// The observation at the task's balance, at rest (float32): the attitude of the corner or
    /// edge balance with every rate and wheel still (raw: no rotation, the specific force of
    /// gravity at rest), for the scene's nominal model.
    #[getter]
    fn equilibrium<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let eq = crate::observe::equilibrium(
            self.task.scene.truth(),
            self.task.scene.balance(),
            self.task.observe,
        );
        PyArray1::from_vec(py, eq.iter().map(|&x| x as f32).collect())
    }

    /// What each component of the observation is divided by in its scaled form (float32):
    /// theta_s for angles, omega_s for rates, Omega_s for wheel speeds, g for specific forces
    /// (`crate::observe::Scale`), from the scene's nominal model.
    #[getter]
    fn observation_scale<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let s = crate::observe::observation_scale(
            self.task.scene.model(),
            self.angle_scale,
            self.task.observe,
        );
        PyArray1::from_vec(py, s.iter().map(|&x| x as f32).collect())
    }

    #[getter]
    fn action_len(&self) -> usize {
        self.task.action_len()
    }

    /// Builds a cube of the task with the fields `values` set (and seed 0), as a reset would,
    /// and drops it: a SceneError for a value the plant cannot take (its mass split, say), which
    /// the scene's own checks pass. The envs check every value a randomize rule can draw here.
    fn check(&self, py: Python<'_>, values: Vec<(String, Bound<'_, PyAny>)>) -> PyResult<()> {
        let f = fields(&values)?;
        let task = &self.task;
        py.detach(|| Cube::new(task, &f, 0).map(drop))
            .map_err(scene_error)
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
    /// volts, the active disturbances, the reward's two terms, how the episode ended (None
    /// while it goes on).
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
        d.set_item("target_distance_m", s.target_distance)?;
        d.set_item("reward_balance", s.reward_balance)?;
        d.set_item("reward_effort", s.reward_effort)?;
        d.set_item("edge_error_deg", cubli::model::frames::to_deg(s.edge_error))?;
        d.set_item("reward_edge", s.reward_edge)?;
        d.set_item("reward_corner", s.reward_corner)?;
        d.set_item("ending", cube.ended().map(|e| e.name()))?;
        Ok(d)
    }

    /// The `initial` fields (path, value) that start a new episode where cube `i` is now.
    fn restart_fields<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
        let fields = self.cube(i)?.restart_fields();
        fields
            .into_iter()
            .map(|(path, value)| {
                let v = match value {
                    AxisValue::Number(x) => x.into_pyobject(py)?.into_any(),
                    AxisValue::Vector(v) => v.into_pyobject(py)?.into_any(),
                    AxisValue::Name(n) => n.into_pyobject(py)?.into_any(),
                };
                Ok((path, v))
            })
            .collect()
    }

    /// Every cube's `info` at once, as arrays (a cube not reset reads zeros): t (s),
    /// tilt_deg, balance_error_deg, wheel_speed, current, volts (N x 3), disturbances_active
    /// (N, bit k set while disturbance k acts), reward_balance, reward_effort, edge_error_deg,
    /// reward_edge, reward_corner.
    fn infos<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let cubes = self.cubes();
        let n = cubes.len();
        let all: Vec<crate::cube::StepInfo> = (cubes.iter())
            .map(|c| c.as_ref().map(Cube::info).unwrap_or_default())
            .collect();
        let deg = cubli::model::frames::to_deg;
        let column =
            |f: &dyn Fn(&crate::cube::StepInfo) -> f64| all.iter().map(f).collect::<Vec<f64>>();
        let triple = |f: &dyn Fn(&crate::cube::StepInfo) -> [f64; 3]| -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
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
        d.set_item(
            "target_distance_m",
            PyArray1::from_vec(py, column(&|s| s.target_distance)),
        )?;
        d.set_item(
            "reward_balance",
            PyArray1::from_vec(py, column(&|s| s.reward_balance)),
        )?;
        d.set_item(
            "reward_effort",
            PyArray1::from_vec(py, column(&|s| s.reward_effort)),
        )?;
        d.set_item(
            "edge_error_deg",
            PyArray1::from_vec(py, column(&|s| deg(s.edge_error))),
        )?;
        d.set_item(
            "reward_edge",
            PyArray1::from_vec(py, column(&|s| s.reward_edge)),
        )?;
        d.set_item(
            "reward_corner",
            PyArray1::from_vec(py, column(&|s| s.reward_corner)),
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
        let pixels = py.detach(|| crate::render::draw(&model, &state, width, height));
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
