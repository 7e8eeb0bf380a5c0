//! The rows of `trials.csv`: how they are written, and what makes one trusted when it is read
//! back by `--resume` or `merge`.
//!
//! A row is trusted only when (1) its trial number lies within the sweep (and the shard),
//! (2) its first cells (trial, case, sample, controller, axis values, seed) are exactly the
//! ones the sweep's [`Design`] derives for that number, and (3) its last cell, `check`, is the
//! FNV-1a fingerprint of the sweep's hash and every byte before it. So a row of another sweep,
//! an edited outcome, a row cut or joined with another, or bytes changed on disk are seen; the
//! check is for accidents, not a signature against someone who recomputes it.
//!
//! Columns: `trial`, `case`, `sample`, `controller`, one per axis (its path), `seed`, then the
//! outcome cells (see [`columns`]; `survived` means the run lasted its duration, `success`
//! that the scene's goal was met), `error` (why a trial failed to run, quoted) and `check`.

use super::design::{Design, Trial};
use super::fingerprint;
use super::spec::SweepSpec;

/// The outcome columns of a trial run once.
const TRIAL_COLUMNS: [&str; 14] = [
    "seed",
    "survived",
    "success",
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
];

/// The outcome columns of a limit search.
const LIMIT_COLUMNS: [&str; 5] = ["seed", "limit", "beyond", "runs", "error"];

/// The column names of the `trials.csv` of `spec`.
pub fn columns(spec: &SweepSpec) -> Vec<String> {
    let mut c: Vec<String> = ["trial", "case", "sample", "controller"]
        .map(String::from)
        .to_vec();
    c.extend(spec.axes.iter().map(|a| a.path.clone()));
    let outcome: &[&str] = if spec.limit.is_some() {
        &LIMIT_COLUMNS
    } else {
        &TRIAL_COLUMNS
    };
    c.extend(outcome.iter().map(|s| s.to_string()));
    c.push("check".into());
    c
}

/// The header line of `columns`, with its newline.
pub fn header(columns: &[String]) -> String {
    format!("{}\n", columns.join(","))
}

fn cell(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

/// A reason as one quoted cell: no quote, comma-safe, one line.
fn quoted(why: &str) -> String {
    format!(
        "\"{}\"",
        why.replace('"', "'").replace(['\n', '\r', '\0'], " ")
    )
}

/// Text as one cell: as it is when plain, else quoted as [`quoted`] does.
fn text_cell(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r', '\0']) {
        quoted(text)
    } else {
        text.to_string()
    }
}

/// The first cells of a trial's row: its place, its values and its seed.
fn row_start(trial: &Trial) -> String {
    let mut r = format!(
        "{},{},{},{}",
        trial.index,
        trial.case,
        trial.sample,
        text_cell(&trial.label)
    );
    for v in &trial.values {
        r.push_str(&format!(",{v}"));
    }
    r.push_str(&format!(",{}", trial.seed));
    r
}

/// Ends a row's body with its check cell and a newline.
fn seal(body: String, hash: &str) -> String {
    let check = checksum(hash, &body);
    format!("{body},{check}\n")
}

/// The check cell of a row body (every byte before its last comma).
pub fn checksum(hash: &str, body: &str) -> String {
    format!("{:016x}", fingerprint(&[hash, body]))
}

/// One CSV row of a trial run once; `hash` is the sweep's (hex, as in the manifest).
pub fn trial_row(
    trial: &Trial,
    outcome: &Result<super::TrialOutcome, String>,
    hash: &str,
) -> String {
    let mut r = row_start(trial);
    match outcome {
        Ok(o) => r.push_str(&format!(
            ",{},{},{},{},{},{},{},{},{},{},{},{},",
            o.ending == crate::sim::Ending::Completed,
            o.success,
            o.ending.name(),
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
        Err(why) => r.push_str(&format!(",false,false,failed,,,,,,,,,,{}", quoted(why))),
    }
    seal(r, hash)
}

/// One CSV row of a limit search.
pub fn limit_row(
    trial: &Trial,
    outcome: &Result<super::LimitOutcome, String>,
    hash: &str,
) -> String {
    let mut r = row_start(trial);
    match outcome {
        Ok(o) => r.push_str(&format!(",{},{},{},", cell(o.limit), o.beyond, o.runs)),
        Err(why) => r.push_str(&format!(",,,,{}", quoted(why))),
    }
    seal(r, hash)
}

/// Why a line of `trials.csv` is not a trusted row of the sweep, or its trial number.
pub fn verify(design: &Design, hash: &str, line: &str) -> Result<u64, String> {
    if line.contains('\0') {
        return Err("holds a NUL byte".into());
    }
    let Some((body, check)) = line.rsplit_once(',') else {
        return Err("has a single cell".into());
    };
    let index: u64 = body
        .split(',')
        .next()
        .and_then(|t| t.parse().ok())
        .ok_or_else(|| "does not start with a trial number".to_string())?;
    if index >= design.trials() {
        return Err(format!(
            "names trial {index}, and the sweep has {} (0 to {})",
            design.trials(),
            design.trials() - 1
        ));
    }
    let start = row_start(&design.trial(index));
    if !body.starts_with(&start) || body.as_bytes().get(start.len()) != Some(&b',') {
        return Err(format!(
            "is not trial {index} of this sweep: its case, sample, controller, axis values or \
             seed differ from the ones the sweep gives that number"
        ));
    }
    if check != checksum(hash, body) {
        return Err(format!(
            "trial {index}: its check cell does not match its cells (edited, corrupted, or \
             written by another sweep)"
        ));
    }
    Ok(index)
}

/// Splits a row into cells: commas separate them, except inside a quoted cell (whose quotes
/// are dropped).
pub fn cells(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    let mut inside = false;
    for c in line.chars() {
        match c {
            '"' => inside = !inside,
            ',' if !inside => out.push(std::mem::take(&mut current)),
            c => current.push(c),
        }
    }
    out.push(current);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_cells_keep_their_commas() {
        assert_eq!(
            cells("1,a,\"x, y\",ff"),
            vec!["1", "a", "x, y", "ff"]
                .into_iter()
                .map(String::from)
                .collect::<Vec<_>>()
        );
    }
}
