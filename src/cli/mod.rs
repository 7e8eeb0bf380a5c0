//! The command line: one `Args` struct and one file per command, the flag groups they share
//! in `common`, and `dispatch`, which hands each command to its file.

mod bench;
mod check;
mod common;
mod compare;
mod crosscheck;
mod limit;
mod merge;
mod plot;
mod run;
mod surface;
mod sweep;
mod tune;

use clap::{Parser, Subcommand};

use cubli::error::Error;

pub use common::say;

/// Simulator of a cube that balances on one corner with three reaction wheels.
///
/// Scenes are RON files (see scenes/); every field has a default equal to the paper's Table 1.
/// Without a SCENE argument, the embedded scenes/paper-balance.ron is used.
#[derive(Parser)]
#[command(name = "cubli", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a scene and print a summary (final attitude, largest tilt, floor contact).
    ///
    /// A fall is a result: the run stops when a vertex reaches the floor and exits 0.
    Run(run::RunArgs),
    /// Run a scene on the Rapier plant, replay its voltages into the exact and paper models,
    /// and print their largest differences and the invariant drifts of each plant.
    Crosscheck(crosscheck::CrosscheckArgs),
    /// Time a scene with and without the Rerun recording (every step logged).
    Bench(bench::BenchArgs),
    /// Run a scene once per controller and print a markdown table of measures for each:
    /// settling, overshoot, steady-state error, IAE, ITAE, wheel speeds, voltage, energy.
    Compare(compare::CompareArgs),
    /// Tune a controller's gains on a scene with Nelder-Mead (objective: ITAE of the attitude
    /// errors plus penalties on overshoot, voltage saturation and falls; see README) and
    /// print the best settings as RON to paste into the scene.
    Tune(tune::TuneArgs),
    /// The control surface of one fuzzy output over (e, ec) in [-6, 6] x [-6, 6], like
    /// MATLAB's gensurf.
    Surface(surface::SurfaceArgs),
    /// Run a sweep: trials of a scene over axes of its fields, for each controller, in
    /// parallel, into DIR/trials.csv (a row per trial as it finishes), DIR/summary.json.
    Sweep(sweep::SweepArgs),
    /// Draw the paper's figures from run CSVs (`run --csv`): each run's attitude and wheel
    /// speeds against time, and with several runs their tilts together.
    Plot(plot::PlotArgs),
    /// Join the shards of a sweep (folders written by `sweep --shard`) into one result.
    Merge(merge::MergeArgs),
    /// Validate a scene and print it with every parameter resolved.
    Check(check::CheckArgs),
    /// The capture limit of each direction of a push-limit sweep: the largest push some
    /// admissible voltage history survives, by optimisation on the exact plant (L-BFGS over
    /// piecewise-constant volts, then the LQR; a bisection on the push), beside the 1-D
    /// references; writes the limits and their voltage histories as JSON.
    Limit(limit::LimitArgs),
}

/// Runs a command.
pub fn dispatch(command: Command) -> Result<(), Error> {
    match command {
        Command::Run(args) => run::run(args),
        Command::Crosscheck(args) => crosscheck::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Surface(args) => surface::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Check(args) => check::run(args),
        Command::Limit(args) => limit::run(args),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
