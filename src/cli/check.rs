//! `cubli check`: validate a scene and print it with every parameter resolved.

use std::path::PathBuf;

use crate::error::Error;
use crate::scene;

use super::common::{emit, load_for};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: CheckArgs) -> Result<(), Error> {
    let CheckArgs { scene, set } = args;
    let scene = load_for(scene.as_deref(), None, &set)?;
    // The plant and every controller the scene names must be buildable: its own to run, the
    // alternatives designed (the rules about the controller that runs hold when one is run).
    crate::plant::build(scene.spec().plant, &scene.plant_config())?;
    scene.build_controller(&scene.spec().controller)?;
    for spec in &scene.spec().alternatives {
        scene.design_controller(spec)?;
    }
    emit(&format!("# {} is valid; resolved:\n", scene.source()));
    let text = scene::to_ron(&scene.spec());
    emit(&format!("{text}\n"));
    Ok(())
}
