//! A results folder: its manifest (`sweep.json`, what the rows belong to), every file a sweep
//! or a merge writes there and the checks made before writing them, its owner (`sweep.lock`),
//! its rows read back and verified, and each task's timing (`timing.json`).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use super::design::Shard;
use super::{Sweep, rows};
use crate::error::Error;
use crate::record::lock::FolderLock;

/// What `sweep.json` says of the rows beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's name.
    pub sweep: String,
    /// Fingerprint of the sweep file and its base scene, hex.
    pub hash: String,
    /// Trials in the whole sweep.
    pub trials: u64,
    /// The shard this folder holds.
    pub shard: Shard,
    /// The columns of trials.csv.
    pub columns: Vec<String>,
    /// The grid axes' paths (the ones with a survival rate per value).
    pub grid_axes: Vec<String>,
    /// The sweep file, for the report.
    #[serde(default)]
    pub sweep_file: String,
    /// The path a limit search varies, if the sweep is one.
    #[serde(default)]
    pub limit_path: Option<String>,
    /// The optimised limits the sweep compares its limits with, if it names them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Reference>,
    /// The controller outside the simulator every trial ran with (none: the simulator's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<crate::link::Remote>,
}

/// The optimised limit of each direction (from `cubli limit`), carried in the manifest so that
/// a folder summarises alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// The file, as the sweep names it.
    pub file: String,
    /// The azimuth axis's path.
    pub axis: String,
    /// Per direction: azimuth (deg), optimised limit, 1-D zero yaw, 1-D yaw free (N).
    pub directions: Vec<ReferenceLimit>,
}

/// One direction's limits, N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceLimit {
    /// Degrees from world x.
    pub azimuth_deg: f64,
    /// The optimised 3-D limit.
    pub optimised_n: f64,
    /// The 1-D reference with zero yaw.
    pub zero_yaw_n: f64,
    /// The 1-D reference with the yaw free.
    pub yaw_free_n: f64,
}

impl Reference {
    /// The reference `file` holds (`report`) for the sweep `spec` on its scene `base`, or why
    /// it does not fit: it must be of the same push, computed for the same cube and push (its
    /// basis, see [`crate::experiment::limit::basis`]), hold each direction of the sweep's
    /// azimuth axis once, and every limit in it must be a finite push above zero.
    pub fn of(
        spec: &super::SweepSpec,
        base: &crate::scene::Scene,
        file: &str,
        report: &crate::experiment::limit::LimitReport,
    ) -> Result<Self, String> {
        use crate::experiment::limit;
        let Some(spec_limit) = &spec.limit else {
            return Err("needs a limit search".into());
        };
        if report.path != spec_limit.path {
            return Err(format!(
                "{file} is the limit of `{}`, the sweep searches `{}`",
                report.path, spec_limit.path
            ));
        }
        let Some(push) = limit::push_index(&spec_limit.path) else {
            return Err(format!(
                "the sweep searches `{}`, not a push's magnitude",
                spec_limit.path
            ));
        };
        if report.basis.is_empty() {
            return Err(format!(
                "{file} does not say what it was computed for (supply, current limit, push, \
                 cube); compute it again with `cubli limit SWEEP --out {file}`, which keeps \
                 the directions it holds"
            ));
        }
        let wanted = limit::basis(base, push);
        limit::differs(&report.basis, &wanted)
            .map_err(|why| format!("{file} does not describe this sweep: {why}"))?;
        let touches = |path: &str| {
            wanted.keys().any(|k| {
                k == path
                    || k.strip_prefix(path)
                        .is_some_and(|r| r.starts_with(['.', '[']))
                    || path
                        .strip_prefix(k.as_str())
                        .is_some_and(|r| r.starts_with(['.', '[']))
            })
        };
        if let Some(a) = spec.axes.iter().find(|a| touches(&a.path)) {
            return Err(format!(
                "the axis over `{}` changes what {file} was computed for; a reference holds \
                 for one cube and push",
                a.path
            ));
        }
        check_directions(file, report)?;
        let limit = spec_limit;
        let axis = limit.path.replace(".force.magnitude", ".force.azimuth_deg");
        let Some(values) = spec.axes.iter().find(|a| a.path == axis).map(|a| &a.values) else {
            return Err(format!("needs an axis over `{axis}`"));
        };
        let directions: Vec<ReferenceLimit> = report
            .directions
            .iter()
            .map(|d| ReferenceLimit {
                azimuth_deg: d.azimuth_deg,
                optimised_n: d.optimised_n,
                zero_yaw_n: d.zero_yaw_n,
                yaw_free_n: d.yaw_free_n,
            })
            .collect();
        for k in 0..values.grid_len().unwrap_or(0) {
            let Some(v) = values.grid_value(k).and_then(|v| v.number()) else {
                continue;
            };
            if !directions.iter().any(|d| (d.azimuth_deg - v).abs() < 1e-9) {
                return Err(format!("{file} has no limit for the direction {v} deg"));
            }
        }
        Ok(Self {
            file: file.to_string(),
            axis,
            directions,
        })
    }
}

/// Refuses a reference's directions that are not finite, not above 0 N or listed twice.
fn check_directions(
    file: &str,
    report: &crate::experiment::limit::LimitReport,
) -> Result<(), String> {
    for (k, d) in report.directions.iter().enumerate() {
        let at = |field: &str| format!("{file}: directions[{k}].{field}");
        if !d.azimuth_deg.is_finite() {
            return Err(format!(
                "{}: must be finite, got {}",
                at("azimuth_deg"),
                d.azimuth_deg
            ));
        }
        if !(d.optimised_n.is_finite() && d.optimised_n > 0.0) {
            return Err(format!(
                "{}: must be a push above 0 N, got {}",
                at("optimised_n"),
                d.optimised_n
            ));
        }
        for (field, v) in [("zero_yaw_n", d.zero_yaw_n), ("yaw_free_n", d.yaw_free_n)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "{}: must be a push of 0 N or more, got {v}",
                    at(field)
                ));
            }
        }
        if let Some(j) = (report.directions[..k].iter())
            .position(|e| (e.azimuth_deg - d.azimuth_deg).abs() < 1e-9)
        {
            return Err(format!(
                "{}: {} deg is listed twice (directions[{j}] too)",
                at("azimuth_deg"),
                d.azimuth_deg
            ));
        }
    }
    Ok(())
}

impl Manifest {
    /// The manifest of `sweep`'s `shard`.
    pub fn of(sweep: &super::Sweep, shard: super::design::Shard) -> Self {
        Manifest {
            sweep: sweep.name.clone(),
            hash: format!("{:016x}", sweep.hash),
            trials: sweep.trials(),
            shard,
            columns: super::rows::columns(&sweep.spec),
            grid_axes: sweep.grid_axes(),
            sweep_file: sweep.text.clone(),
            limit_path: sweep.spec.limit.as_ref().map(|l| l.path.clone()),
            reference: sweep.reference.clone(),
            remote: sweep.remote.clone(),
        }
    }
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
    names.extend(picture_names(
        manifest.grid_axes.len(),
        manifest.limit_path.is_some(),
    ));
    names.into_iter().map(|n| dir.join(n)).collect()
}

/// Refuses, before any work, to write over an input or a link to one.
pub(crate) fn check_folder_outputs(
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
pub(crate) fn own(dir: &Path, option: &str) -> Result<FolderLock, Error> {
    std::fs::create_dir_all(dir).map_err(Error::create_output(dir))?;
    FolderLock::exclusive(dir).map_err(|e| Error::Usage(format!("{option} {}: {e}", dir.display())))
}

/// Writes the text of `trials.csv` whole under its name.
pub(crate) fn write_whole(path: &Path, text: &str) -> Result<(), Error> {
    Ok(crate::record::file::write_whole(path, |w| {
        w.write_all(text.as_bytes())
    })?)
}

/// The rows of an existing `trials.csv` that verify as rows of this sweep's shard, by trial,
/// and a note per kind of row that did not.
pub(crate) fn trusted_rows(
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
pub(crate) fn write_rows(
    path: &Path,
    manifest: &Manifest,
    rows: &BTreeMap<u64, String>,
) -> Result<(), Error> {
    let mut text = rows::header(&manifest.columns);
    for line in rows.values() {
        text.push_str(line);
        text.push('\n');
    }
    write_whole(path, &text)
}

/// How long one process took over its trials (summed over its resumed runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskTiming {
    /// The shard the task ran.
    pub shard: Shard,
    /// Trials (searches, for a limit sweep) this process ran, and the wall time they took, s.
    pub trials: u64,
    /// Wall time, s.
    pub seconds: f64,
    /// Trials run at once.
    pub jobs: usize,
    /// Throughput, trials per second.
    pub trials_per_second: f64,
}

impl TaskTiming {
    pub(crate) fn add(&self, trials: u64, seconds: f64, jobs: usize) -> Self {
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

pub(crate) fn rate(trials: u64, seconds: f64) -> f64 {
    if seconds > 0.0 {
        trials as f64 / seconds
    } else {
        0.0
    }
}

/// The tasks' timings and their total: what `summary.json` says to size the next array.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// One entry per task that ran.
    pub tasks: Vec<TaskTiming>,
    /// Trials run over all tasks.
    pub trials: u64,
    /// Summed over the tasks, s (their wall times, which may have overlapped).
    pub task_seconds: f64,
    /// Trials per second of one task, averaged over all trials.
    pub trials_per_task_second: f64,
}

impl Timing {
    pub(crate) fn of(tasks: &[TaskTiming]) -> Self {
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
pub(crate) fn with_timing<T: Serialize>(summary: &T, timing: &Timing) -> serde_json::Value {
    let mut value = serde_json::to_value(summary).unwrap_or_default();
    if let (serde_json::Value::Object(map), Ok(t)) = (&mut value, serde_json::to_value(timing)) {
        map.insert("timing".into(), t);
    }
    value
}

/// The timing a folder's earlier runs left, if it is readable.
pub(crate) fn read_timing(dir: &Path) -> Option<TaskTiming> {
    let text = crate::input::read_text(&dir.join(TIMING_FILE), crate::input::TEXT_LIMIT).ok()?;
    serde_json::from_str(&text).ok()
}

/// A shard folder's timing file.
pub(crate) const TIMING_FILE: &str = "timing.json";

/// Writes `value` as JSON to `path`, whole or not at all.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    Ok(crate::record::file::write_whole(path, |w| {
        writeln!(w, "{text}")
    })?)
}

/// Every picture name a sweep may write, for the output checks made before it starts.
fn picture_names(grid_axes: usize, limit: bool) -> Vec<String> {
    let mut names = vec!["map.png".to_string(), "envelope.png".to_string()];
    let prefix = if limit { "limit" } else { "survival" };
    names.extend((0..grid_axes).map(|k| format!("{prefix}-{k}.png")));
    names
}
