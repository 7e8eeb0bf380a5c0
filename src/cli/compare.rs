//! `cubli compare`: one run of a scene per controller, and a markdown table of measures for
//! each (settling, overshoot, steady-state error, IAE, ITAE, wheel speeds, voltage, energy).

use std::path::PathBuf;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::experiment::{budget, compare};

use super::common::{
    ControllerArg, LargeArgs, PlantArg, RemoteArgs, admit, controller_arg, emit, load_for,
};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    /// Controllers to compare, comma-separated.
    #[arg(long, value_parser = controller_arg, value_delimiter = ',', value_name = "KIND",
          default_values = ["fuzzy-pid", "pid", "lqr"])]
    pub controllers: Vec<ControllerArg>,
    /// Plant to use instead of the scene's own.
    #[arg(long, value_enum)]
    pub plant: Option<PlantArg>,
    #[command(flatten)]
    pub remote: RemoteArgs,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: CompareArgs) -> Result<(), Error> {
    let CompareArgs {
        scene,
        controllers,
        plant,
        remote,
        large,
        set: args_set,
    } = args;
    let remote = remote.remote()?;
    let scene = load_for(scene.as_deref(), None, &args_set)?;
    let kind = plant.map(Into::into).unwrap_or(scene.spec().plant);
    let kinds: Vec<ControllerKind> = controllers.into_iter().map(Into::into).collect();
    let work = budget::compare(&scene, kind, &kinds, remote.as_ref());
    admit(&work, &large)?;
    let results = compare::compare(&scene, kind, &kinds, remote.as_ref())?;
    let mut text = format!("# {} on the {} plant\n\n", scene.source(), kind.name());
    text += &compare::Overview(&results).to_string();
    for r in &results {
        text += "\n";
        text += &compare::Table(r).to_string();
    }
    emit(&text);
    match results.iter().find_map(|r| r.non_finite()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
