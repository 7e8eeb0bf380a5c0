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

use serde::{Deserialize, Serialize};

pub use super::design::Shard;
use super::{Sweep, Trial, rows};
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::model::frames;
use crate::record::Summary;
use crate::record::lock::FolderLock;
use crate::record::metrics::MetricsObserver;
use crate::record::recovery::Recovery;
use crate::sim::{self, Ending};

/// What `sweep.json` says of the rows beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub sweep: String,
    /// Fingerprint of the sweep file and its base scene, hex.
    pub hash: String,
    pub trials: u64,
    pub shard: Shard,
    pub columns: Vec<String>,
    /// The grid axes' paths (the ones with a survival rate per value).
    pub grid_axes: Vec<String>,
    /// The sweep file, for the report.
    #[serde(default)]
    pub sweep_file: String,
    /// The path a limit search varies, if the sweep is one.
    #[serde(default)]
    pub limit_path: Option<String>,
}

/// How a trial went.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOutcome {
    pub ending: &'static str,
    /// Whether the scene's goal was met ([`crate::record::goal`]).
    pub success: bool,
    pub fell_at_s: Option<f64>,
    pub peak_tilt_deg: f64,
    pub final_tilt_deg: f64,
    pub recovered: Option<bool>,
    pub recovery_time_s: Option<f64>,
    pub recovery_time_0_5deg_s: Option<f64>,
    pub peak_wheel_speed_rad_s: f64,
    pub peak_current_a: f64,
    pub energy_j: f64,
}

/// Runs one trial; a trial whose scene is invalid, or that panics, fails with its reason.
pub fn run_trial(sweep: &Sweep, trial: &Trial) -> Result<TrialOutcome, String> {
    run_trial_at(sweep, trial, None)
}

/// What a limit search found.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitOutcome {
    /// The largest value survived (`None` if not even `low` is).
    pub limit: Option<f64>,
    /// Whether `high` itself is survived (the limit lies beyond the search).
    pub beyond: bool,
    /// Runs spent.
    pub runs: u64,
}

/// The most runs one limit search takes: `low`, `high`, then one per halving of the interval
/// down to the tolerance (the search also stops when the midpoint no longer moves).
pub fn search_runs(limit: &super::spec::LimitSpec) -> u64 {
    let halvings = ((limit.high - limit.low) / limit.tolerance).log2().ceil();
    2 + if halvings.is_finite() && halvings > 0.0 {
        (halvings as u64).min(1100)
    } else {
        0
    }
}

/// Searches a trial's case for the largest value of the limit's path survived, by bisection.
pub fn run_search(sweep: &Sweep, trial: &Trial) -> Result<LimitOutcome, String> {
    let Some(limit) = &sweep.spec.limit else {
        return Err("the sweep has no limit".into());
    };
    let runs = std::cell::Cell::new(0u64);
    let survives = |v: f64| -> Result<bool, String> {
        runs.set(runs.get() + 1);
        Ok(run_trial_at(sweep, trial, Some(v))?.ending == "completed")
    };
    if !survives(limit.low)? {
        return Ok(LimitOutcome {
            limit: None,
            beyond: false,
            runs: 1,
        });
    }
    if survives(limit.high)? {
        return Ok(LimitOutcome {
            limit: Some(limit.high),
            beyond: true,
            runs: 2,
        });
    }
    let budget = search_runs(limit);
    let (mut lo, mut hi) = (limit.low, limit.high);
    while hi - lo > limit.tolerance && runs.get() < budget {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if survives(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(LimitOutcome {
        limit: Some(lo),
        beyond: false,
        runs: runs.get(),
    })
}

/// One trial with the limit's path at `limit` (if any).
fn run_trial_at(sweep: &Sweep, trial: &Trial, limit: Option<f64>) -> Result<TrialOutcome, String> {
    let scene = sweep.scene_with(trial, limit)?;
    let spec = scene.controller_spec(Some(trial.controller));
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut rig = rig::build(
            &scene,
            &RigRequest {
                plant: sweep.spec.plant,
                controller: Some(spec),
                ..RigRequest::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let mut summary = Summary {
            balance: scene.balance(),
            ..Summary::default()
        };
        let mut recovery = Recovery::new(&rig.disturbances.events, &scene.spec.reference)
            .on(&scene.model, scene.balance());
        let mut metrics = MetricsObserver::new(
            &scene.truth,
            &scene.spec.reference,
            rig.options.steps,
            rig.options.dt,
        )
        .on(scene.balance());
        let outcome = sim::run(&mut rig, &mut [&mut summary, &mut recovery, &mut metrics])
            .map_err(|e| e.to_string())?;
        let m = metrics.metrics(None);
        let first = recovery.outcomes().into_iter().next();
        let last = summary.last.unwrap_or(outcome.final_state);
        let stages: Vec<&str> = summary.phases.iter().map(|p| p.1).collect();
        let verdict = scene.goal(trial.controller).judge(
            outcome.ending,
            crate::record::goal::final_error_deg(
                &scene.truth,
                scene.balance(),
                &scene.spec.reference,
                &last,
            ),
            &stages,
        );
        Ok(TrialOutcome {
            ending: outcome.ending.name(),
            success: verdict.success,
            fell_at_s: match outcome.ending {
                Ending::Fell { t } => Some(t),
                _ => None,
            },
            peak_tilt_deg: frames::to_deg(summary.max_balance_error),
            final_tilt_deg: frames::to_deg(summary.balance.error(&scene.truth, &last)),
            recovered: first.as_ref().map(|d| d.recovered),
            recovery_time_s: first.as_ref().and_then(|d| d.recovery_time_s),
            recovery_time_0_5deg_s: first.as_ref().and_then(|d| d.recovery_time_0_5deg_s),
            peak_wheel_speed_rad_s: summary.max_wheel_speed,
            peak_current_a: m.peak_current,
            energy_j: m.energy,
        })
    }));
    match outcome {
        Ok(result) => result,
        Err(payload) => Err(format!(
            "panicked: {}",
            payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default()
        )),
    }
}

/// Runs a trial again with a recording (`save`) and its trajectory (`csv`): the same seed
/// gives the same run. Both outputs are checked against the sweep's inputs first.
pub fn rerun_trial(
    sweep: &Sweep,
    trial: &Trial,
    save: Option<&Path>,
    csv: Option<&Path>,
) -> Result<crate::experiment::RunReport, Error> {
    use crate::experiment::{RecordingRequest, RunRequest, run_scene};
    use crate::record::file::Naming;
    use crate::record::viewer::Live;
    let outputs: Vec<(&str, &Path)> = save
        .map(|p| ("--save", p))
        .into_iter()
        .chain(csv.map(|p| ("--csv", p)))
        .collect();
    crate::record::file::check_outputs(&sweep.files, &outputs)?;
    let scene = sweep.scene(trial).map_err(Error::Usage)?;
    let request = RunRequest {
        plant: sweep.spec.plant,
        controller: Some(trial.controller),
        csv: csv.map(Path::to_path_buf),
        recording: save.map(|save| RecordingRequest {
            save: save.to_path_buf(),
            naming: Naming::Replace,
            live: Live::None,
            log_every: 1,
            ghost: None,
            realtime: false,
        }),
        ..RunRequest::default()
    };
    run_scene(&scene, &request)
}

/// Records a fallen trial again to `dir/trial-N.rrd` and `dir/trial-N.csv`.
fn record_trial(sweep: &Sweep, trial: &Trial, dir: &Path) -> Result<(), String> {
    let save = dir.join(format!("trial-{}.rrd", trial.index));
    let csv = dir.join(format!("trial-{}.csv", trial.index));
    let report = rerun_trial(sweep, trial, Some(&save), Some(&csv)).map_err(|e| e.to_string())?;
    match report.recording_failure {
        Some(why) => Err(why),
        None => Ok(()),
    }
}

/// How to run a sweep.
pub struct SweepOptions {
    pub jobs: usize,
    pub out: PathBuf,
    pub shard: Shard,
    pub resume: bool,
    /// Record each trial that fell (or went non-finite) to DIR/failures/trial-N.rrd and .csv.
    pub record_failures: bool,
    /// Called after each row with (rows done, rows of the shard, survived so far).
    pub progress: Box<dyn Fn(u64, u64, u64) + Sync>,
}

/// What a run of a sweep's shard did.
pub struct Ran {
    pub manifest: Manifest,
    /// The summary of every row in the folder (written, with the report, before the folder
    /// is let go).
    pub summary: super::summary::Summarised,
    /// This folder's timing, its earlier runs included.
    pub timing: TaskTiming,
    /// What the user should be told: rows dropped on resume and why, a repaired header.
    pub notes: Vec<String>,
}

/// The files a sweep or a merge writes in `dir` (every name it may write).
pub fn outputs(dir: &Path, manifest: &Manifest) -> Vec<PathBuf> {
    let mut names: Vec<String> = [
        "sweep.json",
        "trials.csv",
        "summary.json",
        "report.html",
        TIMING_FILE,
    ]
    .map(String::from)
    .to_vec();
    names.push(crate::record::lock::LOCK_FILE.into());
    names.extend(super::report::picture_names(
        manifest.grid_axes.len(),
        manifest.limit_path.is_some(),
    ));
    names.into_iter().map(|n| dir.join(n)).collect()
}

/// Refuses, before any work, to write over an input or a link to one.
fn check_folder_outputs(
    inputs: &[PathBuf],
    dir: &Path,
    manifest: &Manifest,
    option: &str,
) -> Result<(), Error> {
    if !dir.exists() {
        return Ok(());
    }
    if !dir.is_dir() {
        return Err(Error::Usage(format!(
            "{option} {}: is not a folder",
            dir.display()
        )));
    }
    let files = outputs(dir, manifest);
    let named: Vec<(&str, &Path)> = files.iter().map(|p| (option, p.as_path())).collect();
    crate::record::file::check_outputs(inputs, &named)?;
    Ok(())
}

/// Creates `dir` if needed and takes its lock.
fn own(dir: &Path, option: &str) -> Result<FolderLock, Error> {
    std::fs::create_dir_all(dir).map_err(|source| Error::CreateOutput {
        path: dir.to_path_buf(),
        source,
    })?;
    FolderLock::exclusive(dir).map_err(|e| Error::Usage(format!("{option} {}: {e}", dir.display())))
}

/// Writes the text of `trials.csv` whole under its name.
fn write_whole(path: &Path, text: &str) -> Result<(), Error> {
    let mut file =
        crate::record::file::AtomicFile::create(path).map_err(|source| Error::CreateOutput {
            path: path.to_path_buf(),
            source,
        })?;
    let mut write = || -> std::io::Result<()> {
        file.writer()?.write_all(text.as_bytes())?;
        file.commit()
    };
    write().map_err(|source| Error::WriteOutput {
        path: path.to_path_buf(),
        source,
    })
}

/// The rows of an existing `trials.csv` that verify as rows of this sweep's shard, by trial,
/// and a note per kind of row that did not.
fn trusted_rows(
    sweep: &Sweep,
    manifest: &Manifest,
    path: &Path,
) -> Result<(BTreeMap<u64, String>, Vec<String>), Error> {
    let bytes = crate::input::read_bytes(path, crate::input::TABLE_LIMIT)
        .map_err(|e| Error::Usage(format!("--out: cannot read {}: {e}", path.display())))?;
    let mut notes = Vec::new();
    let complete = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if complete < bytes.len() {
        notes.push("dropped a cut-off last line".to_string());
    }
    let mut lines = bytes[..complete].split(|b| *b == b'\n');
    let header = rows::header(&manifest.columns);
    match lines.next() {
        Some(h) if h == header.trim_end().as_bytes() => {}
        Some(_) if complete > 0 => notes.push("its header was not this sweep's; rewrote it".into()),
        _ => notes.push("it had no complete header; wrote it".into()),
    }
    let mut kept = BTreeMap::new();
    let mut dropped: Vec<(usize, String)> = Vec::new();
    for (k, line) in lines.enumerate() {
        let number = k + 2;
        if line.is_empty() {
            continue;
        }
        let verdict = std::str::from_utf8(line)
            .map_err(|_| "is not UTF-8 text".to_string())
            .and_then(|l| {
                let index = rows::verify(sweep.design(), &manifest.hash, l)?;
                if !sweep.design().in_shard(index, manifest.shard) {
                    return Err(format!(
                        "trial {index} is not of shard {}/{}",
                        manifest.shard.index, manifest.shard.count
                    ));
                }
                if kept.contains_key(&index) {
                    return Err(format!("repeats trial {index}"));
                }
                Ok((index, l.to_string()))
            });
        match verdict {
            Ok((index, l)) => {
                kept.insert(index, l);
            }
            Err(why) => dropped.push((number, why)),
        }
    }
    if !dropped.is_empty() {
        let shown: Vec<String> = dropped
            .iter()
            .take(8)
            .map(|(n, why)| format!("line {n} {why}"))
            .collect();
        notes.push(format!(
            "dropped {} row{} that did not verify, to run again: {}{}",
            dropped.len(),
            if dropped.len() == 1 { "" } else { "s" },
            shown.join("; "),
            if dropped.len() > 8 { "; ..." } else { "" }
        ));
    }
    Ok((kept, notes))
}

/// Writes the header and `rows` (in trial order) as `trials.csv`.
fn write_rows(path: &Path, manifest: &Manifest, rows: &BTreeMap<u64, String>) -> Result<(), Error> {
    let mut text = rows::header(&manifest.columns);
    for line in rows.values() {
        text.push_str(line);
        text.push('\n');
    }
    write_whole(path, &text)
}

/// Writes `summary.json`, the plots and `report.html` beside `trials.csv` in `dir` and returns
/// the summary.
pub fn summarise(
    dir: &Path,
    manifest: &Manifest,
    tasks: &[TaskTiming],
) -> Result<super::summary::Summarised, Error> {
    let timing = Timing::of(tasks);
    let trials = dir.join("trials.csv");
    let rows = super::summary::Rows::read(&trials).map_err(|source| Error::WriteOutput {
        path: trials.clone(),
        source,
    })?;
    if let Some(path) = &manifest.limit_path {
        let limits =
            super::summary::LimitSummary::of(&manifest.sweep, path, &rows, &manifest.grid_axes);
        write_json(&dir.join("summary.json"), &with_timing(&limits, &timing))?;
        let pictures = super::report::limit_plots(dir, manifest, &limits)?;
        super::report::html(
            dir,
            &limits.sweep,
            limits.searches,
            &super::report::limit_tables(&limits),
            &pictures,
            Some(&manifest.sweep_file),
        )?;
        return Ok(super::summary::Summarised::Limits(limits));
    }
    let summary = super::summary::SweepSummary::of(&manifest.sweep, &rows, &manifest.grid_axes);
    write_json(&dir.join("summary.json"), &with_timing(&summary, &timing))?;
    let pictures = super::report::plots(dir, manifest, &rows, &summary)?;
    super::report::html(
        dir,
        &summary.sweep,
        summary.trials,
        &super::report::survival_tables(&summary),
        &pictures,
        Some(&manifest.sweep_file),
    )?;
    Ok(super::summary::Summarised::Survival(summary))
}

/// How long one process took over its trials (summed over its resumed runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskTiming {
    pub shard: Shard,
    /// Trials (searches, for a limit sweep) this process ran, and the wall time they took, s.
    pub trials: u64,
    pub seconds: f64,
    /// Trials run at once.
    pub jobs: usize,
    pub trials_per_second: f64,
}

impl TaskTiming {
    fn add(&self, trials: u64, seconds: f64, jobs: usize) -> Self {
        let (trials, seconds) = (self.trials + trials, self.seconds + seconds);
        Self {
            shard: self.shard,
            trials,
            seconds,
            jobs,
            trials_per_second: rate(trials, seconds),
        }
    }
}

fn rate(trials: u64, seconds: f64) -> f64 {
    if seconds > 0.0 {
        trials as f64 / seconds
    } else {
        0.0
    }
}

/// The tasks' timings and their total: what `summary.json` says to size the next array.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub tasks: Vec<TaskTiming>,
    pub trials: u64,
    /// Summed over the tasks, s (their wall times, which may have overlapped).
    pub task_seconds: f64,
    /// Trials per second of one task, averaged over all trials.
    pub trials_per_task_second: f64,
}

impl Timing {
    fn of(tasks: &[TaskTiming]) -> Self {
        let trials = tasks.iter().map(|t| t.trials).sum();
        let task_seconds = tasks.iter().map(|t| t.seconds).sum();
        Self {
            tasks: tasks.to_vec(),
            trials,
            task_seconds,
            trials_per_task_second: rate(trials, task_seconds),
        }
    }
}

/// `summary` as JSON with the timing beside its fields.
fn with_timing<T: Serialize>(summary: &T, timing: &Timing) -> serde_json::Value {
    let mut value = serde_json::to_value(summary).unwrap_or_default();
    if let (serde_json::Value::Object(map), Ok(t)) = (&mut value, serde_json::to_value(timing)) {
        map.insert("timing".into(), t);
    }
    value
}

/// The timing a folder's earlier runs left, if it is readable.
fn read_timing(dir: &Path) -> Option<TaskTiming> {
    let text = crate::input::read_text(&dir.join(TIMING_FILE), crate::input::TEXT_LIMIT).ok()?;
    serde_json::from_str(&text).ok()
}

/// A shard folder's timing file.
const TIMING_FILE: &str = "timing.json";

/// Writes `value` as JSON to `path`, whole or not at all.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    let mut file =
        crate::record::file::AtomicFile::create(path).map_err(|source| Error::CreateOutput {
            path: path.to_path_buf(),
            source,
        })?;
    let mut write = || -> std::io::Result<()> {
        writeln!(file.writer()?, "{text}")?;
        file.commit()
    };
    write().map_err(|source| Error::WriteOutput {
        path: path.to_path_buf(),
        source,
    })
}

/// Runs the sweep's shard into `options.out`; returns its manifest and what to tell the user.
pub fn run(sweep: &Sweep, options: &SweepOptions) -> Result<Ran, Error> {
    let out = &options.out;
    let manifest = Manifest {
        sweep: sweep.name.clone(),
        hash: format!("{:016x}", sweep.hash),
        trials: sweep.trials(),
        shard: options.shard,
        columns: rows::columns(&sweep.spec),
        grid_axes: sweep.grid_axes(),
        sweep_file: sweep.text.clone(),
        limit_path: sweep.spec.limit.as_ref().map(|l| l.path.clone()),
    };
    let usage = |why: String| Error::Usage(format!("--out {}: {why}", out.display()));
    check_folder_outputs(&sweep.files, out, &manifest, "--out")?;
    let failures = out.join("failures");
    if options.record_failures
        && let Ok(dir) = std::fs::canonicalize(&failures)
        && let Some(input) = sweep.files.iter().find(|f| {
            std::fs::canonicalize(f)
                .ok()
                .and_then(|f| f.parent().map(|p| p == dir))
                .unwrap_or(false)
        })
    {
        return Err(usage(format!(
            "its failures/ folder holds an input of the sweep ({}); --record-failures would \
             write beside it: move it or choose another folder",
            input.display()
        )));
    }
    let _lock = own(out, "--out")?;
    let trials_path = out.join("trials.csv");
    let manifest_path = out.join("sweep.json");
    let mut notes = Vec::new();
    let mut kept = BTreeMap::new();
    if trials_path.exists() || manifest_path.exists() {
        if !options.resume {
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
        if existing != manifest {
            return Err(usage(format!(
                "holds results of another sweep or shard ({} {} shard {}/{}); refusing to \
                 resume them as {} shard {}/{}",
                existing.sweep,
                existing.hash,
                existing.shard.index,
                existing.shard.count,
                manifest.sweep,
                options.shard.index,
                options.shard.count
            )));
        }
        if trials_path.exists() {
            let (rows, found) = trusted_rows(sweep, &manifest, &trials_path)?;
            kept = rows;
            notes.extend(found);
        }
    } else {
        write_json(&manifest_path, &manifest)?;
    }
    write_rows(&trials_path, &manifest, &kept)?;
    let todo: Vec<u64> = sweep
        .design()
        .shard_trials(options.shard)
        .filter(|i| !kept.contains_key(i))
        .collect();
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&trials_path)
        .map_err(|source| Error::WriteOutput {
            path: trials_path.clone(),
            source,
        })?;
    let total = todo.len() as u64;
    if options.record_failures {
        std::fs::create_dir_all(&failures).map_err(|source| Error::CreateOutput {
            path: failures.clone(),
            source,
        })?;
    }
    let failures = &failures;
    let hash = &manifest.hash;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(|e| Error::Usage(format!("--jobs: {e}")))?;
    let (send, receive) = mpsc::channel::<(usize, String, bool)>();
    let started = std::time::Instant::now();
    let written = std::thread::scope(|scope| -> std::io::Result<()> {
        let todo = &todo;
        scope.spawn(move || {
            pool.install(|| {
                use rayon::prelude::*;
                todo.par_iter()
                    .enumerate()
                    .for_each_with(send, |send, (k, index)| {
                        let trial = sweep.trial(*index);
                        if sweep.spec.limit.is_some() {
                            let found = run_search(sweep, &trial);
                            let ok = matches!(&found, Ok(f) if f.limit.is_some());
                            let _ = send.send((k, rows::limit_row(&trial, &found, hash), ok));
                            return;
                        }
                        let outcome = run_trial(sweep, &trial);
                        let survived = matches!(&outcome, Ok(o) if o.ending == "completed");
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
                        let _ = send.send((k, rows::trial_row(&trial, &outcome, hash), survived));
                    });
            });
        });
        // Rows in trial order, each as soon as every earlier one is done.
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
    written.map_err(|source| Error::WriteOutput {
        path: trials_path.clone(),
        source,
    })?;
    let seconds = started.elapsed().as_secs_f64();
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
    let timing = earlier.add(total, seconds, options.jobs);
    write_json(&out.join(TIMING_FILE), &timing)?;
    let summary = summarise(out, &manifest, std::slice::from_ref(&timing))?;
    Ok(Ran {
        manifest,
        notes,
        summary,
        timing,
    })
}

/// Joins the shards in `dirs` into `out`. Each shard's rows are verified against the sweep
/// its manifest carries (place, values, seed, check cell, shard) and every trial must be there
/// exactly once; anything else is refused with the folder, line and trial. Writes
/// `trials.csv` (in trial order), `sweep.json`, `summary.json`, the report and pictures.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
) -> Result<(Manifest, super::summary::Summarised), Error> {
    let usage = |why: String| Error::Usage(why);
    let mut manifest: Option<Manifest> = None;
    let mut rows: BTreeMap<u64, (String, PathBuf)> = BTreeMap::new();
    let mut inputs = Vec::new();
    let mut timings = Vec::new();
    let mut locks = Vec::new();
    for dir in dirs {
        locks.push(FolderLock::shared(dir).map_err(|e| usage(format!("{}: {e}", dir.display())))?);
        let read = |name: &str| {
            crate::input::read_text(&dir.join(name), crate::input::TABLE_LIMIT)
                .map_err(|e| usage(format!("{}: cannot read {name}: {e}", dir.display())))
        };
        let m: Manifest = serde_json::from_str(&read("sweep.json")?)
            .map_err(|e| usage(format!("{}: sweep.json: {e}", dir.display())))?;
        let bad = |why: String| usage(format!("{}: {why}", dir.display()));
        let spec: super::SweepSpec = crate::scene::read_ron(&m.sweep_file, "sweep.json")
            .map_err(|e| bad(format!("sweep.json: its sweep file does not parse: {e}")))?;
        let design = super::Design::new(&spec)
            .map_err(|(f, r)| bad(format!("sweep.json: its sweep file's {f} {r}")))?;
        if m.trials != design.trials()
            || m.columns != rows::columns(&spec)
            || m.shard.count == 0
            || m.shard.index >= m.shard.count
        {
            return Err(bad(
                "sweep.json does not describe its own sweep file (trials, columns or shard \
                 edited); refusing to merge it"
                    .into(),
            ));
        }
        if let Some(first) = &manifest
            && (first.hash != m.hash || first.trials != m.trials || first.columns != m.columns)
        {
            return Err(usage(format!(
                "{} holds another sweep ({} {}) than the first folder ({} {})",
                dir.display(),
                m.sweep,
                m.hash,
                first.sweep,
                first.hash
            )));
        }
        let text = read("trials.csv")?;
        inputs.push(dir.join("sweep.json"));
        inputs.push(dir.join("trials.csv"));
        inputs.push(dir.join(TIMING_FILE));
        timings.extend(read_timing(dir));
        if !text.is_empty() && !text.ends_with('\n') {
            return Err(bad(
                "trials.csv ends in a cut-off row; --resume that shard first".into(),
            ));
        }
        let mut lines = text.lines();
        if lines.next() != Some(rows::header(&m.columns).trim_end()) {
            return Err(bad(
                "trials.csv: its header is not the sweep's own; refusing to merge it".into(),
            ));
        }
        for (k, line) in lines.enumerate() {
            let at = |why: String| bad(format!("trials.csv line {}: {why}", k + 2));
            let index = rows::verify(&design, &m.hash, line).map_err(|why| {
                at(format!(
                    "{why}; refusing to merge it (--resume the shard to run it again)"
                ))
            })?;
            if !design.in_shard(index, m.shard) {
                return Err(at(format!(
                    "trial {index} is not of its shard {}/{}",
                    m.shard.index, m.shard.count
                )));
            }
            if let Some((_, other)) = rows.insert(index, (line.to_string(), dir.clone())) {
                return Err(usage(format!(
                    "trial {index} is in both {} and {}: refusing to merge doubled trials",
                    other.display(),
                    dir.display()
                )));
            }
        }
        manifest.get_or_insert(m);
    }
    let Some(mut manifest) = manifest else {
        return Err(usage("merge needs at least one shard folder".into()));
    };
    let missing: Vec<u64> = (0..manifest.trials)
        .filter(|i| !rows.contains_key(i))
        .take(10)
        .collect();
    if !missing.is_empty() {
        let count = manifest.trials - rows.len() as u64;
        let first: Vec<String> = missing.iter().map(|i| i.to_string()).collect();
        return Err(usage(format!(
            "{count} of {} trials are missing (the first: {}); run the missing shards (or \
             --resume them) before merging",
            manifest.trials,
            first.join(", ")
        )));
    }
    manifest.shard = Shard::WHOLE;
    check_folder_outputs(&inputs, out, &manifest, "--out")?;
    let _lock = own(out, "--out")?;
    let trials = out.join("trials.csv");
    let mut text = rows::header(&manifest.columns);
    for (line, _) in rows.values() {
        text.push_str(line);
        text.push('\n');
    }
    write_whole(&trials, &text)?;
    write_json(&out.join("sweep.json"), &manifest)?;
    let summary = summarise(out, &manifest, &timings)?;
    drop(locks);
    Ok((manifest, summary))
}
