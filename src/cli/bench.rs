//! `cubli bench`: time a scene with and without the Rerun recording (every step logged).

use std::path::PathBuf;

use crate::error::Error;
use crate::experiment::{self, budget};

use super::common::{LargeArgs, admit, emit, load_for};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    /// Simulated time in seconds instead of the scene's own.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 10.0,
        allow_negative_numbers = true
    )]
    pub duration: f64,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: BenchArgs) -> Result<(), Error> {
    let BenchArgs {
        scene,
        duration,
        large,
        set,
    } = args;
    crate::record::viewer::require("cubli bench times the recording").map_err(Error::Usage)?;
    let scene = load_for(scene.as_deref(), Some(duration), &set)?;
    admit(&budget::bench(&scene), &large)?;
    emit(&experiment::bench::bench(&scene)?.to_string());
    Ok(())
}
