//! `cubli learn-jump`: a jump-up's wheel speeds learnt over trials, a line a trial, the learnt
//! speeds written as a scene.

use std::path::PathBuf;

use crate::error::Error;
use crate::experiment::learn_jump::{self, StageEnergy, Trial};

use super::common::{PlantArg, at_least_one, emit};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct LearnJumpArgs {
    /// Scene file (RON) whose controller is a JumpUp.
    pub scene: PathBuf,
    /// Trials at most (the learning stops at the first that meets the scene's goal).
    #[arg(long, default_value_t = 6, allow_negative_numbers = true, value_parser = at_least_one)]
    pub trials: u64,
    /// The scene's seed (its sensor noise) instead of its own.
    #[arg(long, allow_negative_numbers = true, value_parser = super::common::whole_number)]
    pub seed: Option<u64>,
    /// Write the scene with the learnt speeds here (default runs/<scene>-learnt.ron).
    #[arg(long, value_name = "LEARNT.ron")]
    pub out: Option<PathBuf>,
    /// Plant to use instead of the scene's own.
    #[arg(long, value_enum)]
    pub plant: Option<PlantArg>,
    /// Record each trial to Rerun, as DIR/trial-K.rrd (the folder made if need be).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// One stage of a trial as a line shows it.
fn stage(name: &str, s: &Option<StageEnergy>) -> String {
    match s {
        None => format!("{name} not reached"),
        Some(s) => format!(
            "{name} {} at {:+.1} % of the energy it needs ({:.4} of {:.4} J)",
            if s.held { "held" } else { "failed" },
            100.0 * (s.delivered / s.needed - 1.0),
            s.delivered,
            s.needed
        ),
    }
}

fn line(k: usize, t: &Trial) -> String {
    format!(
        "trial {k}: edge {:.2} rad/s, corner {:.2} rad/s; {}; {}; {}; next edge {:.2}, corner {:.2}",
        t.edge_speed,
        t.corner_speed,
        match (t.success, t.stage) {
            (true, _) => "jumped up".to_string(),
            (false, Some(p)) => format!("stopped at \"{p}\""),
            (false, None) => "no stage".to_string(),
        },
        stage("edge", &t.edge),
        stage("corner", &t.corner),
        t.next.0,
        t.next.1
    )
}

/// Runs the command.
pub fn run(args: LearnJumpArgs) -> Result<(), Error> {
    let LearnJumpArgs {
        scene: path,
        trials,
        seed,
        out,
        plant,
        record,
        set,
    } = args;
    let mut scene = super::common::load_for(Some(&path), None, &set)?;
    if let Some(s) = seed {
        scene = crate::experiment::sweep::with_fields(&scene, &[], Some(s))?;
    }
    let out = match out {
        Some(out) => out,
        // The default folder is made, as `run` makes runs/ for its recording.
        None => {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            std::fs::create_dir_all("runs").map_err(|source| Error::CreateOutput {
                path: PathBuf::from("runs"),
                source,
            })?;
            PathBuf::from(format!(
                "runs/{}-learnt.ron",
                stem.unwrap_or_else(|| "scene".into())
            ))
        }
    };
    crate::record::file::check_outputs(scene.files(), &[("--out", out.as_path())])?;
    if let Some(dir) = &record {
        std::fs::create_dir_all(dir).map_err(|source| Error::CreateOutput {
            path: dir.clone(),
            source,
        })?;
    }
    let mut k = 0;
    let each = |t: &Trial| {
        k += 1;
        emit(&format!("{}\n", line(k, t)));
    };
    let (done, learnt) = learn_jump::learn(
        &scene,
        plant.map(Into::into),
        trials as usize,
        record.as_deref(),
        each,
    )?;
    let text = format!(
        "// {} with the wheel speeds `cubli learn-jump` learnt in {} trials ({}).\n{}\n",
        path.display(),
        done.len(),
        if done.last().is_some_and(|t| t.success) {
            "the last jumped up"
        } else {
            "none jumped up"
        },
        crate::scene::to_ron(learnt.spec())
    );
    crate::record::file::write_whole(&out, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
    })?;
    emit(&format!("learnt scene: {}\n", out.display()));
    Ok(())
}
