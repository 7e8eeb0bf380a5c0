//! Running a sweep: trials in parallel, each row of `trials.csv` written as soon as every
//! earlier trial of the shard is done (so equal work gives equal bytes), resumable.
//!
//! The output folder holds `sweep.json` (what sweep and shard the rows belong to, written
//! first), `trials.csv` (one row per trial; an interrupted sweep keeps its finished rows) and
//! `summary.json` (written at the end). Columns of `trials.csv`: `trial`, `case`, `sample`,
//! `controller`, one per axis (its path), `seed`, `survived` (true when the run lasted its
//! duration), `ending` (completed, fell, non_finite, failed), `fell_at_s`, `peak_tilt_deg`,
//! `final_tilt_deg`, then for the first disturbance `recovered`, `recovery_time_s`,
//! `recovery_time_0_5deg_s`, then `peak_wheel_speed_rad_s`, `peak_current_a`, `energy_j` (drawn
//! from the supply) and `error` (why a trial failed to run). Empty cells are absent values.

use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use serde::{Deserialize, Serialize};

use super::{Sweep, Trial};
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::model::frames;
use crate::record::Summary;
use crate::record::metrics::MetricsObserver;
use crate::record::recovery::Recovery;
use crate::sim::{self, Ending};

/// Which part of the trials a process runs: every `count`-th trial from `index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with 0 <= I < N.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (such as 0/4), got {text:?}"))?;
        let parse = |s: &str, what: &str| {
            s.trim()
                .parse::<i128>()
                .map_err(|_| format!("{what} in {text:?} must be a whole number, got {s:?}"))
        };
        let (i, n) = (parse(i, "I")?, parse(n, "N")?);
        if n < 1 || n > u64::MAX as i128 {
            return Err(format!("N must be at least 1, got {n}"));
        }
        if i < 0 || i >= n {
            return Err(format!("I must be within 0 to N - 1 = {}, got {i}", n - 1));
        }
        Ok(Shard {
            index: i as u64,
            count: n as u64,
        })
    }

    /// The trials of this shard.
    pub fn trials(&self, total: u64) -> impl Iterator<Item = u64> + '_ {
        (self.index..total).step_by(self.count as usize)
    }
}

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

/// Searches a trial's case for the largest value of the limit's path survived, by bisection.
pub fn run_search(sweep: &Sweep, trial: &Trial) -> Result<LimitOutcome, String> {
    let Some(limit) = &sweep.spec.limit else {
        return Err("the sweep has no limit".into());
    };
    let mut runs = 0;
    let mut survives = |v: f64| -> Result<bool, String> {
        runs += 1;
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
    let (mut lo, mut hi) = (limit.low, limit.high);
    while hi - lo > limit.tolerance {
        let mid = 0.5 * (lo + hi);
        if survives(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(LimitOutcome {
        limit: Some(lo),
        beyond: false,
        runs,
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
        Ok(TrialOutcome {
            ending: outcome.ending.name(),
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

/// Runs a trial again, recording it to `dir/trial-N.rrd` (the same seed gives the same run).
fn record_trial(sweep: &Sweep, trial: &Trial, dir: &Path) -> Result<(), String> {
    use crate::experiment::{RecordingRequest, RunRequest, run_scene};
    use crate::record::file::Naming;
    use crate::record::viewer::Live;
    let scene = sweep.scene(trial)?;
    let request = RunRequest {
        plant: sweep.spec.plant,
        controller: Some(trial.controller),
        recording: Some(RecordingRequest {
            save: dir.join(format!("trial-{}.rrd", trial.index)),
            naming: Naming::Replace,
            live: Live::None,
            log_every: 1,
            ghost: None,
            realtime: false,
        }),
        ..RunRequest::default()
    };
    let report = run_scene(&scene, &request).map_err(|e| e.to_string())?;
    match report.recording_failure {
        Some(why) => Err(why),
        None => Ok(()),
    }
}

/// The column names of a sweep's `trials.csv`.
pub fn columns(sweep: &Sweep) -> Vec<String> {
    let mut c: Vec<String> = ["trial", "case", "sample", "controller"]
        .map(String::from)
        .to_vec();
    c.extend(sweep.spec.axes.iter().map(|a| a.path.clone()));
    if sweep.spec.limit.is_some() {
        c.extend(["seed", "limit", "beyond", "runs", "error"].map(String::from));
        return c;
    }
    c.extend(
        [
            "seed",
            "survived",
            "ending",
            "fell_at_s",
            "peak_tilt_deg",
            "final_tilt_deg",
            "recovered",
            "recovery_time_s",
            "recovery_time_0_5deg_s",
            "peak_wheel_speed_rad_s",
            "peak_current_a",
            "energy_j",
            "error",
        ]
        .map(String::from),
    );
    c
}

fn cell(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

/// The first cells of a row: the trial's place, its values and seed.
fn row_start(trial: &Trial) -> String {
    let mut r = format!(
        "{},{},{},{}",
        trial.index,
        trial.case,
        trial.sample,
        trial.controller.name()
    );
    for v in &trial.values {
        r.push_str(&format!(",{v}"));
    }
    r.push_str(&format!(",{}", trial.seed));
    r
}

/// One CSV row of a limit search.
pub fn limit_row(trial: &Trial, outcome: &Result<LimitOutcome, String>) -> String {
    let mut r = row_start(trial);
    match outcome {
        Ok(o) => r.push_str(&format!(",{},{},{},", cell(o.limit), o.beyond, o.runs)),
        Err(why) => {
            let quoted = why.replace('"', "'").replace(['\n', '\r'], " ");
            r.push_str(&format!(",,,,\"{quoted}\""));
        }
    }
    r.push('\n');
    r
}

/// One CSV row of a trial.
pub fn row(trial: &Trial, outcome: &Result<TrialOutcome, String>) -> String {
    let mut r = row_start(trial);
    match outcome {
        Ok(o) => r.push_str(&format!(
            ",{},{},{},{},{},{},{},{},{},{},{},",
            o.ending == "completed",
            o.ending,
            cell(o.fell_at_s),
            o.peak_tilt_deg,
            o.final_tilt_deg,
            o.recovered.map(|b| b.to_string()).unwrap_or_default(),
            cell(o.recovery_time_s),
            cell(o.recovery_time_0_5deg_s),
            o.peak_wheel_speed_rad_s,
            o.peak_current_a,
            o.energy_j
        )),
        Err(why) => {
            let quoted = why.replace('"', "'").replace(['\n', '\r'], " ");
            r.push_str(&format!(",false,failed,,,,,,,,,,\"{quoted}\""));
        }
    }
    r.push('\n');
    r
}

/// How to run a sweep.
pub struct SweepOptions {
    pub jobs: usize,
    pub out: PathBuf,
    pub shard: Shard,
    pub resume: bool,
    /// Record each trial that fell (or went non-finite) to DIR/failures/trial-N.rrd.
    pub record_failures: bool,
    /// Called after each row with (rows done, rows of the shard, survived so far).
    pub progress: Box<dyn Fn(u64, u64, u64) + Sync>,
}

/// The trial numbers already in `trials.csv` (a cut-off last line is dropped from the file).
fn finished_rows(path: &Path) -> Result<Vec<u64>, std::io::Error> {
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)?;
    let mut text = String::new();
    file.read_to_string(&mut text)?;
    let complete = text.rfind('\n').map(|i| i + 1).unwrap_or(0);
    if complete < text.len() {
        file.set_len(complete as u64)?;
    }
    file.seek(std::io::SeekFrom::End(0))?;
    Ok(text[..complete]
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse().ok())
        .collect())
}

/// Writes `summary.json`, the plots and `report.html` beside `trials.csv` in `dir` and returns
/// the summary.
pub fn summarise(dir: &Path, manifest: &Manifest) -> Result<super::summary::Summarised, Error> {
    let trials = dir.join("trials.csv");
    let rows = super::summary::Rows::read(&trials).map_err(|source| Error::WriteOutput {
        path: trials.clone(),
        source,
    })?;
    if let Some(path) = &manifest.limit_path {
        let limits =
            super::summary::LimitSummary::of(&manifest.sweep, path, &rows, &manifest.grid_axes);
        write_json(&dir.join("summary.json"), &limits)?;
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
    write_json(&dir.join("summary.json"), &summary)?;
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

/// Runs the sweep's shard into `options.out`; returns its manifest.
pub fn run(sweep: &Sweep, options: &SweepOptions) -> Result<Manifest, Error> {
    let out = &options.out;
    let manifest = Manifest {
        sweep: sweep.name.clone(),
        hash: format!("{:016x}", sweep.hash),
        trials: sweep.trials(),
        shard: options.shard,
        columns: columns(sweep),
        grid_axes: sweep.grid_axes(),
        sweep_file: sweep.text.clone(),
        limit_path: sweep.spec.limit.as_ref().map(|l| l.path.clone()),
    };
    let usage = |why: String| Error::Usage(format!("--out {}: {why}", out.display()));
    let trials_path = out.join("trials.csv");
    let manifest_path = out.join("sweep.json");
    let mut done: Vec<u64> = Vec::new();
    if trials_path.exists() {
        if !options.resume {
            return Err(usage(
                "holds the results of a sweep; pass --resume to continue them, or choose \
                 another folder"
                    .into(),
            ));
        }
        let existing: Manifest = std::fs::read_to_string(&manifest_path)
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
        done = finished_rows(&trials_path).map_err(|source| Error::WriteOutput {
            path: trials_path.clone(),
            source,
        })?;
    } else {
        std::fs::create_dir_all(out).map_err(|source| Error::CreateOutput {
            path: out.clone(),
            source,
        })?;
        write_json(&manifest_path, &manifest)?;
        std::fs::write(&trials_path, format!("{}\n", manifest.columns.join(","))).map_err(
            |source| Error::WriteOutput {
                path: trials_path.clone(),
                source,
            },
        )?;
    }
    let done: std::collections::HashSet<u64> = done.into_iter().collect();
    let todo: Vec<u64> = options
        .shard
        .trials(sweep.trials())
        .filter(|i| !done.contains(i))
        .collect();
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&trials_path)
        .map_err(|source| Error::WriteOutput {
            path: trials_path.clone(),
            source,
        })?;
    let total = todo.len() as u64;
    let failures = out.join("failures");
    if options.record_failures {
        std::fs::create_dir_all(&failures).map_err(|source| Error::CreateOutput {
            path: failures.clone(),
            source,
        })?;
    }
    let failures = &failures;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(|e| Error::Usage(format!("--jobs: {e}")))?;
    let (send, receive) = mpsc::channel::<(usize, String, bool)>();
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
                            let _ = send.send((k, limit_row(&trial, &found), ok));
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
                        let _ = send.send((k, row(&trial, &outcome), survived));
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
    Ok(manifest)
}

/// Joins the shards in `dirs` into `out`: their manifests must agree, and every trial must be
/// there exactly once. Writes `trials.csv` (in trial order), `sweep.json` and `summary.json`.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
) -> Result<(Manifest, super::summary::Summarised), Error> {
    let usage = |why: String| Error::Usage(why);
    let mut manifest: Option<Manifest> = None;
    let mut rows: BTreeMap<u64, (String, PathBuf)> = BTreeMap::new();
    let mut header = String::new();
    for dir in dirs {
        let read = |name: &str| {
            std::fs::read_to_string(dir.join(name))
                .map_err(|e| usage(format!("{}: cannot read {name}: {e}", dir.display())))
        };
        let m: Manifest = serde_json::from_str(&read("sweep.json")?)
            .map_err(|e| usage(format!("{}: sweep.json: {e}", dir.display())))?;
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
        let mut lines = text.lines();
        header = lines.next().unwrap_or_default().to_string();
        for line in lines.filter(|l| !l.is_empty()) {
            let Some(index) = line.split(',').next().and_then(|t| t.parse::<u64>().ok()) else {
                return Err(usage(format!(
                    "{}: a row without a trial number",
                    dir.display()
                )));
            };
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
        .collect();
    if !missing.is_empty() {
        let first: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(usage(format!(
            "{} of {} trials are missing (the first: {}); run the missing shards (or --resume \
             them) before merging",
            missing.len(),
            manifest.trials,
            first.join(", ")
        )));
    }
    manifest.shard = Shard::WHOLE;
    std::fs::create_dir_all(out).map_err(|source| Error::CreateOutput {
        path: out.to_path_buf(),
        source,
    })?;
    let trials = out.join("trials.csv");
    let mut file =
        crate::record::file::AtomicFile::create(&trials).map_err(|source| Error::CreateOutput {
            path: trials.clone(),
            source,
        })?;
    let mut write = || -> std::io::Result<()> {
        let w = file.writer()?;
        writeln!(w, "{header}")?;
        for (line, _) in rows.values() {
            writeln!(w, "{line}")?;
        }
        file.commit()
    };
    write().map_err(|source| Error::WriteOutput {
        path: trials.clone(),
        source,
    })?;
    write_json(&out.join("sweep.json"), &manifest)?;
    let summary = summarise(out, &manifest)?;
    Ok((manifest, summary))
}
