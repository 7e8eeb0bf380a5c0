//! The Python module `cubli._cubli`: scenes, runs, sweeps and the environments' cubes over
//! the simulator's library. The package `cubli` (python/cubli) wraps it in its documented
//! API and the Gymnasium classes; the arithmetic all happens here, with the GIL released.

mod cube;
mod cubes;
mod errors;
mod observe;
mod render;
mod run;
mod scene;
mod sweep;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use cubli::model::{CubeState, field};
use cubli::record::csv;

#[pymodule]
fn _cubli(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<cubes::PyCubes>()?;
    m.add_function(wrap_pyfunction!(scene::load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene::default_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::volts_for_torque, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(run::main, m)?)?;
    m.add("CSV_COLUMNS", csv::COLUMNS.map(|c| c.name).to_vec())?;
    m.add("STATE_FIELDS", field::names(&CubeState::FIELDS))?;
    m.add("OBSERVATION_LEN", observe::OBSERVATION_LEN)?;
    let observations = PyDict::new(m.py());
    for (name, observe) in observe::Observe::ALL {
        observations.set_item(name, field::names(observe.fields()))?;
    }
    m.add("OBSERVATION_FIELDS", observations)?;
    let tasks = PyDict::new(m.py());
    for t in cube::TaskKind::ALL {
        let task = PyDict::new(m.py());
        task.set_item("scene", t.scene)?;
        task.set_item("error_scale_deg", t.error_scale_deg)?;
        task.set_item("angle_scale_deg", t.angle_scale_deg)?;
        task.set_item("brakes", t.brakes)?;
        task.set_item("baseline", t.baseline.name())?;
        let start = match t.start {
            cube::Start::Attitude => Some("attitude"),
            cube::Start::EdgeAngle => Some("edge-angle"),
            cube::Start::Fixed => None,
        };
        task.set_item("start", start)?;
        task.set_item("init_deg", t.init_deg)?;
        task.set_item("reach_sides", t.reach_sides)?;
        tasks.set_item(t.name, task)?;
    }
    m.add("TASKS", tasks)?;
    Ok(())
}
