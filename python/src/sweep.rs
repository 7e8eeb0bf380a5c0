//! `cubli.sweep`: a sweep run into a folder, stoppable by Ctrl-C.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use cubli::experiment::sweep::{self, Sweep};

use crate::errors::{InputError, admit, run_error, scene_error};

/// Runs a sweep file into `out` (a fresh folder when not given); returns the folder.
#[pyfunction(name = "sweep")]
#[pyo3(signature = (path, jobs=None, out=None, allow_large=false))]
pub(crate) fn run_sweep(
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
        Some(0) => return Err(InputError::new_err("jobs must be at least 1")),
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
