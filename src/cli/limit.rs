//! `cubli limit`: the capture limit of each direction of a push-limit sweep, by optimisation
//! on the exact plant, beside the 1-D references.

use std::path::PathBuf;

use crate::error::Error;
use crate::experiment::limit::{self, LimitReport, LimitSettings};
use crate::experiment::sweep::Sweep;

use super::common::{at_least_one, emit, positive_number, say};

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
}

/// The `limit` command.
pub fn run(args: LimitArgs) -> Result<(), Error> {
    let sweep = Sweep::load_with(&args.sweep, false)?;
    let axes = limit::push_axes(&sweep).map_err(|(f, r)| sweep.error_at(&f, &r))?;
    if let Some(only) = &args.directions {
        for d in only {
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
    }
    let settings = LimitSettings {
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
    };
    let out = match args.out {
        Some(out) => out,
        None => {
            let dir = PathBuf::from("runs");
            std::fs::create_dir_all(&dir).map_err(Error::create_output(&dir))?;
            dir.join(format!("{}-limit.json", sweep.name))
        }
    };
    crate::record::file::check_outputs(&sweep.files, &[("--out", out.as_path())])?;
    let started = std::time::Instant::now();
    // Each direction is written as it ends (the whole file replaced at once), so that an
    // interrupted search keeps what it found; the final file lists them in the sweep's order.
    let done = std::sync::Mutex::new(LimitReport::empty(&sweep, &axes, settings));
    // Fail on an unusable path before the search, not after it.
    if let Ok(empty) = done.lock() {
        write(&out, &empty)?;
    }
    let written = std::sync::Mutex::new(Ok(()));
    let progress = |d: &limit::DirectionLimit| {
        say(&format!(
            "{:>7} deg: {:.2} N ({} runs, {:.0} s)",
            crate::format::num(d.azimuth_deg),
            d.optimised_n,
            d.evaluations,
            started.elapsed().as_secs_f64()
        ));
        if let (Ok(mut partial), Ok(mut status)) = (done.lock(), written.lock()) {
            partial.directions.push(d.clone());
            if status.is_ok() {
                *status = write(&out, &partial);
            }
        }
    };
    let report = LimitReport::of(
        &sweep,
        &axes,
        settings,
        args.directions.as_deref(),
        &progress,
    )
    .map_err(Error::Usage)?;
    write(&out, &report)?;
    emit(&report.table().markdown());
    emit(&format!("limits and witnesses: {}\n", out.display()));
    Ok(())
}

/// Writes `report` to `path` whole.
fn write(path: &std::path::Path, report: &LimitReport) -> Result<(), Error> {
    use std::io::Write;
    crate::record::file::write_whole(path, |w| {
        serde_json::to_writer_pretty(&mut *w, report)?;
        writeln!(w)
    })
}
