//! `cubli sweep`: a sweep's trials in parallel into a results folder, or one trial again.

use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::experiment::{self, budget};

use super::common::{
    LargeArgs, RemoteArgs, admit, at_least_one, cores, emit, note, print_text, say, shard_arg,
    whole_number,
};

/// The `sweep` command's arguments.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Sweep file (RON; see docs/sweeps.md).
    pub sweep: PathBuf,
    /// Trials run at once (default, and at most: the machine's cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = at_least_one)]
    pub jobs: Option<u64>,
    /// Output folder (default runs/<sweep>-<UTC time>/).
    #[arg(long, value_name = "DIR", conflicts_with = "trial")]
    pub out: Option<PathBuf>,
    /// Run shard I of N only (I from 0 to N - 1: a job array's index): whole cases, the same
    /// number for each shard.
    #[arg(long, value_name = "I/N", allow_hyphen_values = true, value_parser = shard_arg,
          conflicts_with = "trial")]
    pub shard: Option<crate::experiment::sweep::Shard>,
    /// Continue the sweep whose results are in --out: rows that verify are kept, the others
    /// and the missing trials are run.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Record each trial that fell to DIR/failures/trial-N.rrd (and its trajectory to
    /// trial-N.csv), to watch in Rerun.
    #[arg(long, conflicts_with = "trial")]
    pub record_failures: bool,
    /// Run trial N alone again (its number in trials.csv) and print its summary.
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = whole_number)]
    pub trial: Option<u64>,
    /// With --trial: write its Rerun recording here.
    #[arg(long, value_name = "FILE", requires = "trial")]
    pub save: Option<PathBuf>,
    /// With --trial: write its trajectory, one row per step, to this CSV file.
    #[arg(long, value_name = "FILE", requires = "trial")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub remote: RemoteArgs,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// The `sweep` command.
pub fn run(args: SweepArgs) -> Result<(), Error> {
    use crate::experiment::sweep::{self, Sweep};
    let sweep = super::common::sweep_with_set(Sweep::load(&args.sweep)?, &args.set)?
        .on(args.remote.remote()?);
    for w in sweep.base.warnings() {
        say(&format!("warning: {w}"));
    }
    if args.record_failures {
        crate::record::viewer::require("--record-failures").map_err(Error::Usage)?;
    }
    if args.save.is_some() {
        crate::record::viewer::require("--save").map_err(Error::Usage)?;
    }
    if let Some(index) = args.trial {
        return rerun_trial(&sweep, index, args.save.as_deref(), args.csv.as_deref());
    }
    let shard = args.shard.unwrap_or(sweep::Shard::WHOLE);
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", sweep.name, experiment::utc_stamp()))
    });
    let cores = cores();
    let jobs = match args.jobs {
        Some(j) if j as usize > cores => {
            note(&format!(
                "--jobs {j} is more than the {cores} cores here; running {cores} trials at once"
            ));
            cores
        }
        Some(j) => j as usize,
        None => cores,
    };
    let count = sweep.design().shard_len(shard);
    let per_trial = sweep.trial_seconds();
    let work = budget::sweep(count, per_trial, jobs);
    admit(&work, &args.large)?;
    say(&format!(
        "sweep {}: {} trials ({} cases x {} controllers){} on {jobs} jobs into {}",
        sweep.source,
        count,
        sweep.cells() * sweep.samples(),
        sweep.spec.controllers.len(),
        if shard == sweep::Shard::WHOLE {
            String::new()
        } else {
            format!(", shard {}/{}", shard.index, shard.count)
        },
        out.display()
    ));
    let bar = progress_bar(count);
    let options = sweep::SweepOptions {
        jobs,
        out: out.clone(),
        shard,
        resume: args.resume,
        record_failures: args.record_failures,
        progress: Box::new(bar),
        stop: None,
    };
    let ran = sweep::run(&sweep, &options)?;
    for n in &ran.notes {
        note(&format!("--resume: trials.csv: {n}"));
    }
    let t = &ran.timing;
    say(&format!(
        "ran {} trials in {:.1} s on {} jobs: {:.2} trials/s",
        t.trials, t.seconds, t.jobs, t.trials_per_second
    ));
    emit(&ran.summary.to_string());
    emit(&format!("\nresults: {}\n", out.display()));
    ran.summary.all_ran(&out)
}

/// `sweep --trial N`: one trial run again, as `run` would run its scene, on what ran the
/// sweep.
fn rerun_trial(
    sweep: &crate::experiment::sweep::Sweep,
    index: u64,
    save: Option<&Path>,
    csv: Option<&Path>,
) -> Result<(), Error> {
    if index >= sweep.trials() {
        return Err(Error::Usage(format!(
            "--trial {index}: the sweep has {} trials (0 to {})",
            sweep.trials(),
            sweep.trials() - 1
        )));
    }
    let trial = sweep.trial(index);
    let values: Vec<String> = sweep
        .spec
        .axes
        .iter()
        .zip(&trial.values)
        .map(|(a, v)| format!("{} = {v}", a.path))
        .collect();
    emit(&format!(
        "trial {index} of {}: case {}, sample {}, {}, seed {}{}{}\n",
        sweep.source,
        trial.case,
        trial.sample,
        trial.label,
        trial.seed,
        if values.is_empty() { "" } else { "; " },
        values.join(", ")
    ));
    let report = crate::experiment::sweep::rerun_trial(sweep, &trial, save, csv)?;
    print_text(&report, csv);
    if let Some(e) = report.non_finite {
        return Err(e);
    }
    match report.recording_failure {
        Some(why) => Err(Error::Recording(why)),
        None => Ok(()),
    }
}

/// Progress of a sweep: a bar on a terminal, a plain line every tenth otherwise.
fn progress_bar(total: u64) -> impl Fn(u64, u64, u64) + Sync + 'static {
    use std::io::IsTerminal;
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} trials, {msg} ({elapsed}, ETA {eta})",
        ) {
            bar.set_style(style);
        }
        bar
    });
    move |done, total, survived| match &bar {
        Some(b) => {
            b.set_position(done);
            b.set_message(format!("{survived} survived"));
            if done == total {
                b.finish_and_clear();
            }
        }
        None => {
            let step = (total / 10).max(1);
            if done % step == 0 || done == total {
                say(&format!("{done}/{total} trials, {survived} survived"));
            }
        }
    }
}
