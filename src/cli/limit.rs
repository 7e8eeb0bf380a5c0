//! `cubli limit`: the capture limit of each direction of a push-limit sweep, by optimisation
//! on the exact plant, beside the 1-D references.

use std::path::PathBuf;

use crate::error::Error;
use crate::experiment::limit::{self, LimitReport, LimitSettings};
use crate::experiment::sweep::{Sweep, optimised};

use super::common::{LargeArgs, admit, at_least_one, cores, emit, positive_number, say};

/// What takes over after the pieces.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum TailArg {
    /// The scene's LQR, tilt first.
    Lqr,
    /// The same behind the recovery law.
    Recovery,
}

/// The `limit` command's arguments.
#[derive(clap::Args)]
pub struct LimitArgs {
    /// A limit sweep over one push's magnitude with one axis, its azimuth
    /// (scenes/sweeps/push-limit.ron).
    pub sweep: PathBuf,
    /// Write the limits and their witnesses (volts per piece) to this JSON file (default
    /// runs/<sweep>-limit.json).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Only these directions (degrees, comma-separated; each must be one of the sweep's).
    #[arg(
        long,
        value_name = "DEG,...",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub directions: Option<Vec<f64>>,
    /// Pieces of constant volts from the push's first step.
    #[arg(long, value_name = "N", default_value_t = LimitSettings::default().pieces as u64,
          value_parser = at_least_one)]
    pub pieces: u64,
    /// Length of a piece, ms.
    #[arg(long, value_name = "MS", default_value_t = LimitSettings::default().piece_s * 1e3,
          value_parser = positive_number)]
    pub piece_ms: f64,
    /// Starts tried per push (the last witness, then the yaw-free and zero-yaw forms, then
    /// perturbations).
    #[arg(long, value_name = "N", default_value_t = LimitSettings::default().starts as u64,
          value_parser = at_least_one)]
    pub starts: u64,
    /// L-BFGS iterations per start.
    #[arg(long, value_name = "N", default_value_t = LimitSettings::default().iterations,
          value_parser = at_least_one)]
    pub iterations: u64,
    /// What takes over after the pieces: `lqr` (the scene's, tilt first) or `recovery` (the
    /// same behind the recovery law with its defaults).
    #[arg(long, value_enum, default_value_t = TailArg::Lqr)]
    pub tail: TailArg,
    /// Bisection tolerance on the push, N.
    #[arg(long, value_name = "N", default_value_t = LimitSettings::default().tolerance_n,
          value_parser = positive_number)]
    pub tolerance: f64,
    /// Print each push tried (one line per bisection step), besides each direction's end.
    #[arg(long, short)]
    pub verbose: bool,
    #[command(flatten)]
    pub large: LargeArgs,
    #[command(flatten)]
    pub set: super::common::SetArgs,
}

/// The `limit` command.
/// Refuses `--directions` that are not the sweep's.
fn check_directions(
    args: &LimitArgs,
    sweep: &Sweep,
    axes: &optimised::PushAxes,
) -> Result<(), Error> {
    for d in args.directions.iter().flatten() {
        if !axes.directions.iter().any(|(a, _)| (a - d).abs() < 1e-9) {
            return Err(Error::Usage(format!(
                "--directions: {d} is not a direction of {} ({})",
                sweep.source,
                axes.directions
                    .iter()
                    .map(|(a, _)| crate::format::num(*a))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(())
}

/// The search's settings from the flags.
fn settings_of(args: &LimitArgs) -> LimitSettings {
    LimitSettings {
        pieces: args.pieces as usize,
        piece_s: args.piece_ms * 1e-3,
        starts: args.starts as usize,
        iterations: args.iterations,
        tolerance_n: args.tolerance,
        tail: match args.tail {
            TailArg::Lqr => limit::Tail::Lqr,
            TailArg::Recovery => limit::Tail::Recovery,
        },
        ..LimitSettings::default()
    }
}

/// `--out`, or runs/<sweep>-limit.json (the folder made).
fn out_path(args: &LimitArgs, sweep: &Sweep) -> Result<PathBuf, Error> {
    match &args.out {
        Some(out) => Ok(out.clone()),
        None => {
            let dir = PathBuf::from("runs");
            std::fs::create_dir_all(&dir).map_err(Error::create_output(&dir))?;
            Ok(dir.join(format!("{}-limit.json", sweep.name)))
        }
    }
}

pub fn run(args: LimitArgs) -> Result<(), Error> {
    let sweep = super::common::sweep_with_set(Sweep::load_with(&args.sweep, false)?, &args.set)?;
    let axes = optimised::push_axes(&sweep).map_err(|(f, r)| sweep.error_at(&f, &r))?;
    check_directions(&args, &sweep, &axes)?;
    let settings = settings_of(&args);
    optimised::check_settings(&sweep, &axes, &settings)
        .map_err(|(flag, rule)| Error::Usage(format!("{flag}: {rule}")))?;
    let out = out_path(&args, &sweep)?;
    crate::record::file::check_outputs(&sweep.files, &[("--out", out.as_path())])?;
    let fresh = LimitReport::empty(&sweep, &axes, settings);
    let kept = kept_directions(&out, &fresh)?;
    let wanted = |az: f64| {
        (args.directions.as_ref()).is_none_or(|o| o.iter().any(|x| (x - az).abs() < 1e-9))
    };
    let todo = axes
        .directions
        .iter()
        .filter(|(az, _)| wanted(*az) && !kept.iter().any(|k| (k.azimuth_deg - az).abs() < 1e-9))
        .count();
    admit(
        &optimised::work(&sweep, &axes, &settings, todo, cores()),
        &args.large,
    )?;
    say(&format!(
        "limit of {}: {todo} directions to search{} on up to {} cores into {}",
        sweep.source,
        if kept.is_empty() {
            String::new()
        } else {
            format!(", {} kept from {}", kept.len(), out.display())
        },
        cores(),
        out.display()
    ));
    let started = std::time::Instant::now();
    // Each direction is written as it ends (the whole file replaced at once, never with fewer
    // directions than it held), so that an interrupted search keeps what it found and a
    // second run goes on from it; the final file lists them in the sweep's order.
    let done = std::sync::Mutex::new(LimitReport {
        directions: kept.clone(),
        ..fresh
    });
    let written = std::sync::Mutex::new(Ok(()));
    let direction = |d: &limit::DirectionLimit| {
        say(&format!(
            "{:>7} deg: {:.2} N ({} runs, {:.0} s)",
            crate::format::num(d.azimuth_deg),
            d.optimised_n,
            d.evaluations,
            started.elapsed().as_secs_f64()
        ));
        if let (Ok(mut partial), Ok(mut status)) = (done.lock(), written.lock()) {
            partial.directions.push(d.clone());
            partial.sort(&axes);
            if status.is_ok() {
                *status = write(&out, &partial);
            }
        }
    };
    let tried = |az: f64, f: f64, caught: bool| {
        say(&format!(
            "{:>7} deg: {} N {} ({:.0} s)",
            crate::format::num(az),
            crate::format::num(f),
            if caught { "caught" } else { "not caught" },
            started.elapsed().as_secs_f64()
        ));
    };
    let progress = optimised::Progress {
        direction: &direction,
        tried: args
            .verbose
            .then_some(&tried as &(dyn Fn(f64, f64, bool) + Sync)),
    };
    let report = LimitReport::of(
        &sweep,
        &axes,
        settings,
        args.directions.as_deref(),
        &kept,
        progress,
    )
    .map_err(Error::Usage)?;
    if let Ok(status) = written.into_inner() {
        status?;
    }
    write(&out, &report)?;
    emit(&report.table().markdown());
    emit(&format!("limits and witnesses: {}\n", out.display()));
    Ok(())
}

/// The directions a result already at `out` holds that the search `fresh` goes on from: none
/// when there is no file; an error, before any work, when it holds something else (another
/// search, other settings, another cube), which only a result at least as complete may
/// replace.
fn kept_directions(
    out: &std::path::Path,
    fresh: &LimitReport,
) -> Result<Vec<limit::DirectionLimit>, Error> {
    if !out.is_file() {
        return Ok(Vec::new());
    }
    let refuse = |why: String| {
        Error::Usage(format!(
            "--out {}: {why}; it is replaced only by a result of the same search, which goes \
             on from it: choose another file, or remove this one",
            out.display()
        ))
    };
    let text = crate::input::read_text(out, crate::input::TABLE_LIMIT)
        .map_err(|e| refuse(format!("cannot be read ({e})")))?;
    let old: LimitReport = serde_json::from_str(&text).map_err(|e| {
        refuse(format!(
            "holds something other than a `cubli limit` result ({e})"
        ))
    })?;
    old.continues_as(fresh)
        .map_err(|why| refuse(format!("holds a limit search that differs: {why}")))?;
    Ok(old.directions)
}

/// Writes `report` to `path` whole.
fn write(path: &std::path::Path, report: &LimitReport) -> Result<(), Error> {
    use std::io::Write;
    crate::record::file::write_whole(path, |w| {
        serde_json::to_writer_pretty(&mut *w, report)?;
        writeln!(w)
    })?;
    Ok(())
}
