//! `cubli run`: run a scene and print a summary (final attitude, largest tilt, floor contact).

use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::experiment::{self, RunRequest, budget};
use crate::record::file;

use super::common::{
    ControllerArg, LargeArgs, PlantArg, RemoteArgs, RerunArgs, admit, controller_arg, emit,
    load_for, note, print_text, push_arg,
};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
    pub scene: Option<PathBuf>,
    /// Plant to use instead of the scene's own.
    #[arg(long, value_enum)]
    pub plant: Option<PlantArg>,
    /// Simulated time in seconds instead of the scene's own.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Controller to use instead of the scene's own (settings from the scene if it has
    /// them, else the built-in tuned defaults).
    #[arg(long, value_parser = controller_arg, value_name = "KIND")]
    pub controller: Option<ControllerArg>,
    /// Write the trajectory, one row per step, to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: RerunArgs,
    /// Also run this plant with the same voltages and draw it as a translucent ghost.
    #[arg(long, value_enum, value_name = "PLANT")]
    pub ghost: Option<PlantArg>,
    /// Pace the run to the wall clock (for watching it live).
    #[arg(long)]
    pub realtime: bool,
    /// Push the cube: a horizontal force of FORCE_N newtons fixed in the world at
    /// AZIMUTH_DEG from world x towards world y (default 0), at the top vertex, on the
    /// steps that start in [T, T + DURATION_S). Repeatable.
    #[arg(long, value_name = "T,FORCE_N,DURATION_S[,AZIMUTH_DEG]", value_parser = push_arg,
          allow_hyphen_values = true)]
    pub push: Vec<crate::sim::DisturbanceSpec>,
    /// Print the summary as one JSON object on standard output, and nothing else there.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub remote: RemoteArgs,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// Runs the command.
pub fn run(args: RunArgs) -> Result<(), Error> {
    let RunArgs {
        scene,
        plant,
        duration,
        controller,
        csv,
        rerun,
        ghost,
        realtime,
        push,
        json,
        remote,
        large,
        set,
    } = args;
    let (remote, quiet) = remote.for_run()?;
    let scene = load_for(scene.as_deref(), duration, &set)?;
    if let Some(p) = push.iter().find(|p| p.start() >= scene.spec().duration) {
        return Err(Error::Usage(format!(
            "--push starts at {} s, at or after the end of the run ({} s)",
            p.start(),
            scene.spec().duration
        )));
    }
    let inputs: Vec<PathBuf> = (scene.files().iter().cloned())
        .chain(
            remote
                .iter()
                .filter_map(|r| r.input_file().map(Path::to_path_buf)),
        )
        .collect();
    file::check_outputs(&inputs, &rerun.outputs(&csv))?;
    if rerun.no_rerun && ghost.is_some() {
        note("--ghost is ignored with --no-rerun: the ghost is drawn only in the recording");
    }
    if rerun.no_rerun && realtime {
        note("--realtime is ignored with --no-rerun: it paces the recording's live view");
    }
    let mut recording = rerun.request(&scene.name(), "")?;
    if let Some(r) = recording.as_mut() {
        r.ghost = ghost.map(Into::into);
        r.realtime = realtime;
    }
    let kind = plant.map(Into::into).unwrap_or(scene.spec().plant);
    let spec = scene.controller_spec(controller.map(Into::into));
    let work = budget::single_run(
        &scene,
        kind,
        &spec,
        remote.as_ref(),
        ghost.map(Into::into),
        csv.as_deref(),
        recording.as_ref(),
    );
    admit(&work, &large)?;
    let request = RunRequest {
        plant: Some(kind),
        duration: None,
        controller: controller.map(Into::into),
        csv: csv.clone(),
        recording,
        disturbances: push,
        remote,
        quiet,
    };
    let controller_text = if let Some(r) = &request.remote {
        r.label(spec.kind())
    } else if spec == crate::control::ControllerSpec::default() {
        "no controller (open loop at 0 V)".to_string()
    } else {
        spec.kind().name().to_string()
    };
    if !json {
        print_heading(&scene, kind, &controller_text);
    }
    let report = experiment::run_scene(&scene, &request)?;
    for n in &report.notices {
        note(n);
    }
    let label = match &request.remote {
        Some(r) => r.label(spec.kind()),
        None => spec.kind().name().to_string(),
    };
    print_report(&report, &scene, kind, &label, csv.as_deref(), json);
    if let Some(e) = report.non_finite {
        return Err(e);
    }
    match report.recording_failure {
        Some(why) => Err(Error::Recording(why)),
        None => Ok(()),
    }
}

/// Prints a run's summary (or its JSON), its goal, its disturbances and its files.
fn print_report(
    report: &experiment::RunReport,
    scene: &crate::scene::Scene,
    kind: crate::plant::PlantKind,
    controller: &str,
    csv: Option<&Path>,
    json: bool,
) {
    if json {
        emit(&report.to_json(scene, kind, controller, csv));
        emit("\n");
    } else {
        print_text(report, csv);
    }
}

/// The lines before a run's summary: the scene, its plant and controller, what `--set` set and
/// a held start.
fn print_heading(scene: &crate::scene::Scene, kind: crate::plant::PlantKind, controller: &str) {
    emit(&format!(
        "scene {} on the {} plant under {controller}\n",
        scene.source(),
        kind.name(),
    ));
    for (p, v) in scene.set() {
        emit(&format!("set:            {p} = {v}\n"));
    }
    let held = scene.spec().initial.held_s;
    if held > 0.0 {
        emit(&format!(
            "held:           still at the start until t = {held:.3} s, then let go\n"
        ));
    }
}
