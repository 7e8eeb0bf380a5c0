//! `cubli crosscheck`: a scene on the Rapier plant, its voltages replayed into the exact and
//! paper models (or each plant in closed loop), their largest differences and invariant drifts.

use std::path::PathBuf;

use crate::error::Error;
use crate::experiment::{self, budget};
use crate::record::file::{self, Naming};

use super::common::{LargeArgs, RerunArgs, admit, emit, load_for, note};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct CrosscheckArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    /// Write the three trajectories side by side to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Keep going after a vertex reaches the floor (no plant models the floor).
    #[arg(long)]
    pub through_floor: bool,
    /// Run the scene's controller on every plant instead of replaying the Rapier plant's
    /// voltages (open-loop replay of a balancing run diverges: upright is unstable).
    #[arg(long)]
    pub closed_loop: bool,
    #[command(flatten)]
    pub rerun: RerunArgs,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: CrosscheckArgs) -> Result<(), Error> {
    let CrosscheckArgs {
        scene,
        csv,
        through_floor,
        closed_loop,
        rerun,
        large,
        set: args_set,
    } = args;
    let scene = load_for(scene.as_deref(), None, &args_set)?;
    file::check_outputs(scene.files(), &rerun.outputs(&csv))?;
    let spec = scene.controller_spec(None);
    let recording = rerun.request(&scene.name(), "-crosscheck")?;
    admit(
        &budget::crosscheck(&scene, &spec, csv.as_deref(), recording.as_ref()),
        &large,
    )?;
    if let Some(path) = &csv {
        // Fail on an unusable path before the run, not after it.
        drop(file::Pending::create(path, Naming::Replace).map_err(Error::create_output(path))?);
    }
    let drive = if closed_loop {
        experiment::Drive::ClosedLoop
    } else {
        experiment::Drive::Replay
    };
    emit(&format!("# crosscheck of {}\n\n", scene.source()));
    let check = experiment::crosscheck(&scene, !through_floor, drive)?;
    emit(&check.to_string());
    if let Some(path) = &csv {
        check.write_csv(path)?;
        emit(&format!("\ntrajectories: {}\n", path.display()));
    }
    if let Some(r) = recording {
        let (saved, notices) = check.record(&r)?;
        for n in &notices {
            note(n);
        }
        emit(&format!(
            "recording:    {0}\nopen it with: rerun {0}\n",
            saved.display()
        ));
    }
    match check.non_finite() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
