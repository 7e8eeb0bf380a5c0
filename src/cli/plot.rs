//! `cubli plot`: the paper's figures from run CSVs (`run --csv`): each run's attitude and wheel
//! speeds against time, a floor run's track, and with several runs their tilts together.

use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::record::file;

use super::common::emit;

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// Trajectory CSVs.
    #[arg(required = true)]
    pub csvs: Vec<PathBuf>,
    /// Folder for the PNGs.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The scene the runs came from: a run over the floor gets its centre's track too (the
    /// CSV holds the corner O and the attitude, the scene the cube).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: PlotArgs) -> Result<(), Error> {
    let PlotArgs { csvs, out, scene } = args;
    let scene = scene.map(|s| super::common::load(Some(&s))).transpose()?;
    std::fs::create_dir_all(&out).map_err(Error::create_output(&out))?;
    let outputs = crate::experiment::plot_runs::outputs(&csvs, &out);
    let named: Vec<(&str, &Path)> = outputs.iter().map(|p| ("--out", p.as_path())).collect();
    file::check_outputs(&csvs, &named)?;
    let model = scene.as_ref().map(|s| s.truth());
    for p in crate::experiment::plot_runs::plot(&csvs, &out, model)? {
        emit(&format!("figure: {}\n", p.display()));
    }
    Ok(())
}
