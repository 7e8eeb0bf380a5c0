//! Running a sweep: trials in parallel, each row of `trials.csv` written as soon as every
//! earlier trial of the shard is done (so equal work gives equal bytes), resumable.
//!
//! The output folder holds `sweep.json` (what sweep and shard the rows belong to, written
//! first), `trials.csv` (one row per trial, see [`super::rows`]; an interrupted sweep keeps its
//! finished rows), `summary.json`, `report.html` and the pictures (written at the end), and
//! `sweep.lock`, held by the one process that writes the folder. Before any work, every file
//! the sweep will write is checked not to be one of its inputs or a link to one. On `--resume`
//! every row is verified against the sweep; rows that fail are dropped and their trials run
//! again, and the file ends sorted by trial.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use super::design::Shard;
use super::folder::{
    Manifest, TIMING_FILE, TaskTiming, check_folder_outputs, own, read_timing, trusted_rows,
    write_json, write_rows,
};
use super::report::summarise;
use super::trial::{record_trial, run_search, run_trial};
use super::{Sweep, rows};
use crate::error::Error;
use crate::sim::Ending;

/// How to run a sweep.
pub struct SweepOptions {
    /// Trials run at once (threads).
    pub jobs: usize,
    /// The results folder.
    pub out: PathBuf,
    /// The shard to run.
    pub shard: Shard,
    /// Go on from the trusted rows already in the folder.
    pub resume: bool,
    /// Record each trial that fell (or went non-finite) to DIR/failures/trial-N.rrd and .csv.
    pub record_failures: bool,
    /// Called after each row with (rows done, rows of the shard, survived so far).
    pub progress: Box<dyn Fn(u64, u64, u64) + Sync>,
    /// Set from outside to stop: no trial starts after it, the rows finished in order are
    /// kept (a later `resume` goes on from them) and the run returns [`Error::Interrupted`].
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a run of a sweep's shard did.
pub struct Ran {
    /// What the folder holds.
    pub manifest: Manifest,
    /// The summary of every row in the folder (written, with the report, before the folder
    /// is let go).
    pub summary: super::summary::Summarised,
    /// This folder's timing, its earlier runs included.
    pub timing: TaskTiming,
    /// What the user should be told: rows dropped on resume and why, a repaired header.
    pub notes: Vec<String>,
}

/// Runs the sweep's shard into `options.out`; returns its manifest and what to tell the user.
pub fn run(sweep: &Sweep, options: &SweepOptions) -> Result<Ran, Error> {
    let out = &options.out;
    let manifest = Manifest::of(sweep, options.shard);
    check_folder_outputs(&sweep.files, out, &manifest, "--out")?;
    if options.record_failures {
        check_failures_folder(sweep, out)?;
    }
    let _lock = own(out, "--out")?;
    let (kept, notes) = open_rows(sweep, &manifest, out, options.resume)?;
    let todo: Vec<u64> = sweep
        .design()
        .shard_trials(options.shard)
        .filter(|i| !kept.contains_key(i))
        .collect();
    let started = std::time::Instant::now();
    write_trials(sweep, options, &manifest, &todo)?;
    let seconds = started.elapsed().as_secs_f64();
    let trials_path = out.join("trials.csv");
    // Trials run again after kept rows of later trials: put every row back in trial order.
    if let (Some(first), Some((last, _))) = (todo.first(), kept.last_key_value())
        && first < last
    {
        let (all, _) = trusted_rows(sweep, &manifest, &trials_path)?;
        write_rows(&trials_path, &manifest, &all)?;
    }
    let earlier = read_timing(out)
        .filter(|t| t.shard == options.shard)
        .unwrap_or(TaskTiming {
            shard: options.shard,
            trials: 0,
            seconds: 0.0,
            jobs: options.jobs,
            trials_per_second: 0.0,
        });
    let timing = earlier.add(todo.len() as u64, seconds, options.jobs);
    write_json(&out.join(TIMING_FILE), &timing)?;
    let summary = summarise(out, &manifest, std::slice::from_ref(&timing))?;
    Ok(Ran {
        manifest,
        notes,
        summary,
        timing,
    })
}

/// Refuses to record failures beside an input that lives in `out/failures/`.
fn check_failures_folder(sweep: &Sweep, out: &Path) -> Result<(), Error> {
    let Ok(dir) = std::fs::canonicalize(out.join("failures")) else {
        return Ok(());
    };
    let inside = |f: &PathBuf| {
        std::fs::canonicalize(f)
            .ok()
            .and_then(|f| f.parent().map(|p| p == dir))
            .unwrap_or(false)
    };
    match sweep.files.iter().find(|f| inside(f)) {
        Some(input) => Err(Error::Usage(format!(
            "--out {}: its failures/ folder holds an input of the sweep ({}); \
             --record-failures would write beside it: move it or choose another folder",
            out.display(),
            input.display()
        ))),
        None => Ok(()),
    }
}

/// Starts `trials.csv` in `out` afresh, or on `resume` keeps the rows that verify (the header
/// rewritten from the manifest); returns the kept rows by trial and what to tell the user.
fn open_rows(
    sweep: &Sweep,
    manifest: &Manifest,
    out: &Path,
    resume: bool,
) -> Result<(BTreeMap<u64, String>, Vec<String>), Error> {
    let usage = |why: String| Error::Usage(format!("--out {}: {why}", out.display()));
    let trials_path = out.join("trials.csv");
    let manifest_path = out.join("sweep.json");
    let mut notes = Vec::new();
    let mut kept = BTreeMap::new();
    if trials_path.exists() || manifest_path.exists() {
        if !resume {
            return Err(usage(
                "holds the results of a sweep; pass --resume to continue them, or choose \
                 another folder"
                    .into(),
            ));
        }
        let existing: Manifest = crate::input::read_text(&manifest_path, crate::input::TEXT_LIMIT)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| usage("has trials.csv but no readable sweep.json".into()))?;
        if existing != *manifest {
            return Err(usage(format!(
                "holds results of another sweep or shard ({} {} shard {}/{}); refusing to \
                 resume them as {} shard {}/{}",
                existing.sweep,
                existing.hash,
                existing.shard.index,
                existing.shard.count,
                manifest.sweep,
                manifest.shard.index,
                manifest.shard.count
            )));
        }
        if trials_path.exists() {
            let (rows, found) = trusted_rows(sweep, manifest, &trials_path)?;
            kept = rows;
            notes.extend(found);
        }
    } else {
        write_json(&manifest_path, manifest)?;
    }
    write_rows(&trials_path, manifest, &kept)?;
    Ok((kept, notes))
}

/// Runs the trials `todo` in parallel and appends their rows to `trials.csv` in trial order,
/// each as soon as every earlier one is done.
fn write_trials(
    sweep: &Sweep,
    options: &SweepOptions,
    manifest: &Manifest,
    todo: &[u64],
) -> Result<(), Error> {
    let trials_path = options.out.join("trials.csv");
    let write_error = Error::write_output(&trials_path);
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&trials_path)
        .map_err(write_error)?;
    let failures = options.out.join("failures");
    if options.record_failures {
        std::fs::create_dir_all(&failures).map_err(Error::create_output(&failures))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(|e| Error::Usage(format!("--jobs: {e}")))?;
    let total = todo.len() as u64;
    let (send, receive) = mpsc::channel::<(usize, String, bool)>();
    let written = std::thread::scope(|scope| -> std::io::Result<()> {
        scope.spawn(|| {
            pool.install(|| {
                use rayon::prelude::*;
                todo.par_iter()
                    .enumerate()
                    .for_each_with(send, |send, (k, index)| {
                        if stopped(options) {
                            return;
                        }
                        let (row, ok) =
                            trial_row(sweep, options, &manifest.hash, &failures, *index);
                        let _ = send.send((k, row, ok));
                    });
            });
        });
        let mut pending = BTreeMap::new();
        let (mut next, mut survived) = (0usize, 0u64);
        for (k, text, ok) in receive {
            pending.insert(k, (text, ok));
            while let Some((text, ok)) = pending.remove(&next) {
                file.write_all(text.as_bytes())?;
                survived += u64::from(ok);
                next += 1;
                (options.progress)(next as u64, total, survived);
            }
        }
        file.flush()
    });
    written.map_err(write_error)?;
    if stopped(options) {
        return Err(Error::Interrupted(format!(
            "the rows finished in order are kept in {}",
            trials_path.display()
        )));
    }
    Ok(())
}

fn stopped(options: &SweepOptions) -> bool {
    (options.stop.as_ref()).is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
}

/// Runs trial `index` (a search, in a limit sweep) and returns its row and whether it
/// survived; a fallen trial is recorded again when asked.
fn trial_row(
    sweep: &Sweep,
    options: &SweepOptions,
    hash: &str,
    failures: &Path,
    index: u64,
) -> (String, bool) {
    let trial = sweep.trial(index);
    if sweep.spec.limit.is_some() {
        let found = run_search(sweep, &trial);
        let ok = matches!(&found, Ok(f) if f.limit.is_some());
        return (rows::limit_row(&trial, &found, hash), ok);
    }
    let outcome = run_trial(sweep, &trial);
    let survived = matches!(&outcome, Ok(o) if o.ending == Ending::Completed);
    if options.record_failures
        && !survived
        && outcome.is_ok()
        && let Err(why) = record_trial(sweep, &trial, failures)
    {
        let _ = writeln!(
            std::io::stderr(),
            "note: trial {} could not be recorded: {why}",
            trial.index
        );
    }
    (rows::trial_row(&trial, &outcome, hash), survived)
}
