//! Joining the shards of a sweep into one results folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use super::design::Shard;
use super::rows;
use crate::error::Error;
use crate::record::lock::FolderLock;

use super::folder::*;
use super::report::summarise;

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
        let (m, design) = shard_manifest(dir)?;
        let bad = |why: String| usage(format!("{}: {why}", dir.display()));
        if let Some(first) = &manifest {
            same_sweep(first, &m, dir)?;
        }
        let text = crate::input::read_text(&dir.join("trials.csv"), crate::input::TABLE_LIMIT)
            .map_err(|e| usage(format!("{}: cannot read trials.csv: {e}", dir.display())))?;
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

/// Refuses a shard of another sweep than the first folder's, or whose trials ran on other
/// controllers (the simulator's, a board, a process): either way its rows are not this sweep's.
fn same_sweep(first: &Manifest, m: &Manifest, dir: &Path) -> Result<(), Error> {
    let ran = |r: &Option<crate::link::Remote>| match r {
        Some(r) => format!("with {}", r.describe()),
        None => "with the simulator's controllers".to_string(),
    };
    if first.remote != m.remote {
        return Err(Error::Usage(format!(
            "{} ran its trials {}, the first folder {}: refusing to merge the results of \
             different controllers",
            dir.display(),
            ran(&m.remote),
            ran(&first.remote)
        )));
    }
    if first.hash != m.hash || first.trials != m.trials || first.columns != m.columns {
        return Err(Error::Usage(format!(
            "{} holds another sweep ({} {}) than the first folder ({} {})",
            dir.display(),
            m.sweep,
            m.hash,
            first.sweep,
            first.hash
        )));
    }
    Ok(())
}

/// A shard folder's manifest, checked to describe its own sweep file, and the numbering of
/// that sweep's trials.
fn shard_manifest(dir: &Path) -> Result<(Manifest, super::Design), Error> {
    let bad = |why: String| Error::Usage(format!("{}: {why}", dir.display()));
    let text = crate::input::read_text(&dir.join("sweep.json"), crate::input::TEXT_LIMIT)
        .map_err(|e| bad(format!("cannot read sweep.json: {e}")))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| bad(format!("sweep.json: {e}")))?;
    let mut spec: super::SweepSpec = crate::scene::read_ron(&m.sweep_file, "sweep.json")
        .map_err(|e| bad(format!("sweep.json: its sweep file does not parse: {e}")))?;
    let design = super::Design::new(&spec)
        .map_err(|(f, r)| bad(format!("sweep.json: its sweep file's {f} {r}")))?;
    let design = match &m.remote {
        Some(r) => super::design_on(&mut spec, design, r),
        None => design,
    };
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
    Ok((m, design))
}
