//! `cubli.Scene`: scenes read, and their fields read and set by the paths sweeps use.

use std::path::PathBuf;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use cubli::experiment::sweep::{self, AxisValue};
use cubli::scene::Scene;

use crate::errors::{InputError, scene_error};

/// The environments' default scenes, embedded: (name, source, text).
const SCENES: [(&str, &str, &str); 5] = [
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
    (
        "fall",
        "scenes/gym/fall.ron (embedded)",
        include_str!("../../scenes/gym/fall.ron"),
    ),
    (
        "walk",
        "scenes/gym/walk.ron (embedded)",
        include_str!("../../scenes/gym/walk.ron"),
    ),
];

/// A number, a sequence of numbers or the name of a choice (`"Exact"`), as a field takes it.
fn axis_value(v: &Bound<'_, PyAny>) -> PyResult<AxisValue> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok(AxisValue::Number(x));
    }
    if let Ok(name) = v.extract::<String>() {
        return Ok(AxisValue::Name(name));
    }
    v.extract::<Vec<f64>>().map(AxisValue::Vector).map_err(|_| {
        InputError::new_err(format!(
            "{}: a field takes a number (within a float's range), a sequence of numbers or the \
             name of a choice",
            crate::errors::shown(v)
        ))
    })
}

pub(crate) fn fields(values: &[(String, Bound<'_, PyAny>)]) -> PyResult<Vec<(String, AxisValue)>> {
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
pub(crate) struct PyScene {
    pub(crate) scene: Scene,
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
        let json = sweep::path::scene_json(self.scene.spec())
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
pub(crate) fn load_scene(path: PathBuf) -> PyResult<PyScene> {
    cubli::scene::load(&path)
        .map(|scene| PyScene { scene })
        .map_err(scene_error)
}

/// The embedded default scene of an environment (`balance`, `edge-balance`, `jump-up`), or
/// the binary's embedded default (`paper-balance`).
#[pyfunction]
pub(crate) fn default_scene(name: &str) -> PyResult<PyScene> {
    if name == "paper-balance" {
        return PyScene::from_text(
            cubli::scene::DEFAULT_SCENE,
            cubli::scene::DEFAULT_SCENE_NAME,
        );
    }
    let (_, source, text) = SCENES
        .iter()
        .find(|s| s.0 == name)
        .ok_or_else(|| InputError::new_err(format!("no default scene {name:?}")))?;
    PyScene::from_text(text, source)
}
