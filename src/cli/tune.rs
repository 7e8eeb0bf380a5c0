//! `cubli tune`: a controller's gains tuned on a scene with Nelder-Mead, printed as RON to paste
//! into the scene.

use std::path::PathBuf;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::experiment::{budget, compare, tune};
use crate::scene;

use super::common::{
    ControllerArg, LargeArgs, PlantArg, admit, at_least_two, controller_arg, emit, load_for,
};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct TuneArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    /// Controller to tune (starting from the scene's settings for it).
    #[arg(long, value_parser = controller_arg, value_name = "KIND")]
    pub controller: ControllerArg,
    /// Number of runs of the scene the search may spend (at least 2).
    #[arg(long, default_value_t = 400, allow_negative_numbers = true,
          value_parser = at_least_two)]
    pub budget: usize,
    /// Plant to use instead of the scene's own.
    #[arg(long, value_enum)]
    pub plant: Option<PlantArg>,
    /// Start from the built-in hand-set settings instead of the scene's.
    #[arg(long)]
    pub from_defaults: bool,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: TuneArgs) -> Result<(), Error> {
    let TuneArgs {
        scene,
        controller,
        budget: runs,
        plant,
        from_defaults,
        large,
        set: args_set,
    } = args;
    let scene = load_for(scene.as_deref(), None, &args_set)?;
    let kind = plant.map(Into::into).unwrap_or(scene.spec().plant);
    let spec = scene.controller_spec(Some(controller.into()));
    admit(
        &budget::Work::runs(&scene, kind, &spec, runs as u64 + 1),
        &large,
    )?;
    let bar = indicatif::ProgressBar::new(runs as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} runs, best cost {msg} ({elapsed})",
    ) {
        bar.set_style(style);
    }
    let result = tune::tune(
        &scene,
        controller.into(),
        kind,
        runs,
        from_defaults,
        &|n, best| {
            bar.set_position(n as u64);
            bar.set_message(format!("{best:.5}"));
        },
    )?;
    bar.finish_and_clear();
    let best = scene::to_ron(&result.spec);
    let eval = compare::evaluate(&scene, kind, &result.spec)?;
    emit(&format!(
        "# tuned {} on {} ({} plant): cost {:.5} from {:.5} in {} runs\n\n{best}\n\n{}",
        ControllerKind::from(controller).name(),
        scene.source(),
        kind.name(),
        result.cost,
        result.initial_cost,
        result.evaluations,
        compare::Table(&eval)
    ));
    Ok(())
}
