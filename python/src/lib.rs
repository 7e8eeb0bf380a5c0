//! The Python module `cubli._cubli`: scenes, runs, sweeps and the environments' cubes over
//! the simulator's library. The package `cubli` (python/cubli) wraps it in its documented
//! API and the Gymnasium classes; the arithmetic all happens here, with the GIL released.

mod cube;
mod cubes;
mod errors;
mod render;
mod run;
mod scene;
mod sweep;

use pyo3::prelude::*;

use cubli::record::csv;

#[pymodule]
fn _cubli(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scene::PyScene>()?;
    m.add_class::<cubes::PyCubes>()?;
    m.add_function(wrap_pyfunction!(scene::load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene::default_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(run::main, m)?)?;
    m.add("CSV_COLUMNS", csv::HEADER.split(',').collect::<Vec<_>>())?;
    m.add(
        "STATE_FIELDS",
        [
            "t", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "OmA", "OmB", "OmC", "alpha", "beta",
            "gamma",
        ]
        .to_vec(),
    )?;
    m.add("OBSERVATION_LEN", cube::OBSERVATION_LEN)?;
    Ok(())
}
