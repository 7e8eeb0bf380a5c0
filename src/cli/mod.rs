//! The command line: one `Args` struct and one file per command, the flag groups they share
//! in `common`, and `dispatch`, which hands each command to its file. [`main`] is the
//! binary's; a program of its own controllers calls [`main_with`] with their registry, and has
//! the whole command line with them.

mod bench;
mod check;
mod common;
mod compare;
mod crosscheck;
mod learn_jump;
mod limit;
mod merge;
mod motor;
mod plot;
mod run;
mod surface;
mod sweep;
mod tune;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::control::registry::{self, Registry};
use crate::error::Error;
use crate::record::file;

use common::say;

/// The `cubli` command line on this process's arguments: parses them, runs the command and
/// maps its error to a message and an exit code (2 for bad input, 1 for a failed run).
pub fn main() -> ExitCode {
    main_with(Registry::new())
}

/// [`main`] with the controller kinds of `registry` beside the built-in ones: `--controller
/// NAME`, `Custom(name: "NAME", ...)` in scenes, sweeps, compare, tune and recordings take
/// them. Call it once, from `main`.
///
/// ```no_run
/// use cubli::control::registry::Registry;
/// # fn build(_: &(), _: &cubli::control::registry::Context)
/// #     -> Result<Box<dyn cubli::control::Controller>, String> { unimplemented!() }
/// fn main() -> std::process::ExitCode {
///     cubli::cli::main_with(Registry::new().register("my-pd", "a PD on the tilt", build))
/// }
/// ```
pub fn main_with(registry: Registry) -> ExitCode {
    ExitCode::from(run_with(registry, std::env::args_os()) as u8)
}

/// The command line on `args` (the program's name first) with the kinds of `registry`, as
/// the binary runs it; returns the exit code. For a program that is not `cubli` itself but
/// hands its arguments on (the Python package's `cubli` command), once per process: it takes
/// over SIGINT, SIGTERM and SIGHUP, and clap ends the process on `--help` and bad usage.
pub fn run_with<I, T>(registry: Registry, args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    if registry::install(registry).is_err() {
        say("error: the controller registry was installed twice; call main_with once");
        return 1;
    }
    remove_temporaries_on_signal();
    let cli = Cli::parse_from(args);
    match dispatch(cli.command) {
        Ok(()) => 0,
        Err(e) => {
            say(&format!("error: {e}"));
            e.exit_code()
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP: removes this process's temporary files, ends the emulators
/// and controller processes it started, and exits with
/// 128 + the signal. Finished outputs, and files of earlier runs, are untouched.
fn remove_temporaries_on_signal() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let (n, _held) = file::remove_temporaries();
            crate::link::end_peers();
            say(&format!(
                "\ninterrupted: {n} unfinished output file{} removed; finished files are untouched",
                if n == 1 { "" } else { "s" }
            ));
            std::process::exit(128 + signal);
        }
    });
}

/// Simulator of a cube that balances on one corner with three reaction wheels.
///
/// Scenes are RON files (see scenes/); every field has a default equal to the paper's Table 1.
/// Without a SCENE argument, the embedded scenes/paper-balance.ron is used.
#[derive(Parser)]
#[command(name = "cubli", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
    /// errors plus penalties on overshoot, voltage saturation and falls; see docs/controllers.md) and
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
    /// Learn a jump-up's wheel speeds over trials: after each, every stage that did not hold
    /// has its speed scaled by the root of the energy it needed over what it got; a line a
    /// trial; writes the scene with the learnt speeds.
    LearnJump(learn_jump::LearnJumpArgs),
    /// A DC motor's torque constant Kt, back-EMF constant Kb and resistance Rm from two of its
    /// datasheet figures at one supply (no-load speed, stall torque, stall current), and the
    /// scene's `params` line.
    Motor(motor::MotorArgs),
}

/// Runs a command.
fn dispatch(command: Command) -> Result<(), Error> {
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
        Command::LearnJump(args) => learn_jump::run(args),
        Command::Motor(args) => motor::run(args),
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
