//! Command line of the cubli simulator: parses arguments, calls the library, maps errors to
//! messages and exit codes (2 for bad input, 1 for a failed run).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use cubli::control::ControllerKind;
use cubli::control::Defuzz;
use cubli::error::Error;
use cubli::experiment::{self, RecordingRequest, RunRequest, budget, compare, surface, tune};
use cubli::plant::PlantKind;
use cubli::record::file::{self, Naming};
use cubli::record::viewer::{DEFAULT_URL, Live};
use cubli::scene;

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

#[derive(Clone, Copy, ValueEnum)]
enum PlantArg {
    /// The cube and its wheels as a rapier3d-f64 multibody.
    Rapier,
    /// The exact rigid-body equations, RK4.
    Exact,
    /// The paper's Lagrangian model (eq. 11, corrected), RK4.
    Paper,
}

impl From<PlantArg> for PlantKind {
    fn from(p: PlantArg) -> Self {
        match p {
            PlantArg::Rapier => PlantKind::Rapier,
            PlantArg::Exact => PlantKind::Exact,
            PlantArg::Paper => PlantKind::Paper,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ControllerArg {
    /// The paper's fuzzy self-tuning PID.
    FuzzyPid,
    /// A PID per attitude axis.
    Pid,
    /// Discrete LQR on the linearised exact model, with wheel-speed feedback.
    Lqr,
    /// The scene's open-loop voltages.
    OpenLoop,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::FuzzyPid => ControllerKind::FuzzyPid,
            ControllerArg::Pid => ControllerKind::Pid,
            ControllerArg::Lqr => ControllerKind::Lqr,
            ControllerArg::OpenLoop => ControllerKind::OpenLoop,
        }
    }
}

/// Where the Rerun recording goes. By default every run is recorded to
/// runs/<scene>-<UTC time>.rrd; `rerun FILE` opens it.
#[derive(clap::Args)]
struct RerunArgs {
    /// Write the recording here instead of runs/<scene>-<UTC time>.rrd.
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
    /// Start a Rerun viewer (`rerun` on PATH) and stream the run to it as well.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Stream to a Rerun viewer already running (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_URL,
          value_parser = viewer_url)]
    connect: Option<String>,
    /// Record nothing.
    #[arg(long, conflicts_with_all = ["save", "spawn", "connect"])]
    no_rerun: bool,
    /// Record every N-th step only.
    #[arg(long, value_name = "N", default_value_t = 1, allow_negative_numbers = true,
          value_parser = at_least_one)]
    log_every: u64,
}

impl RerunArgs {
    /// The recording request, or `None` with --no-rerun. The default folder runs/ is created.
    fn request(&self, scene_name: &str, suffix: &str) -> Result<Option<RecordingRequest>, Error> {
        if self.no_rerun {
            return Ok(None);
        }
        let (save, naming) = match &self.save {
            Some(p) => (p.clone(), Naming::Replace),
            None => {
                let dir = PathBuf::from("runs");
                std::fs::create_dir_all(&dir).map_err(|source| Error::CreateOutput {
                    path: dir.clone(),
                    source,
                })?;
                let stem = format!("{scene_name}{suffix}-{}", experiment::utc_stamp());
                (dir.join(format!("{stem}.rrd")), Naming::Fresh)
            }
        };
        let live = if self.spawn {
            Live::Spawn
        } else if let Some(url) = &self.connect {
            Live::Connect(url.clone())
        } else {
            Live::None
        };
        Ok(Some(RecordingRequest {
            save,
            naming,
            live,
            log_every: self.log_every,
            ghost: None,
            realtime: false,
        }))
    }

    /// The --save option as an output to check, when given.
    fn output(&self) -> Option<(&'static str, &Path)> {
        self.save.as_deref().map(|p| ("--save", p))
    }
}

/// A whole number of at least 1 (a count of steps).
fn at_least_one(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= u64::MAX as i128 => Ok(n as u64),
        Ok(n) if n < 1 => Err(format!("must be at least 1, got {n}")),
        Ok(n) => Err(format!("must be at most {}, got {n}", u64::MAX)),
        Err(_) => Err(format!("must be a whole number of at least 1, got {s:?}")),
    }
}

/// A whole number from 0 to 2^64 - 1.
fn whole_number(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if (0..=u64::MAX as i128).contains(&n) => Ok(n as u64),
        Ok(n) if n < 0 => Err(format!("must not be negative, got {n}")),
        Ok(n) => Err(format!("must be at most {}, got {n}", u64::MAX)),
        Err(_) => Err(format!("must be a whole number, got {s:?}")),
    }
}

/// A whole number of at least 2 (a budget of runs).
fn at_least_two(s: &str) -> Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 2 && n <= usize::MAX as i128 => Ok(n as usize),
        Ok(n) => Err(format!("must be at least 2 runs, got {n}")),
        Err(_) => Err(format!("must be a whole number of at least 2, got {s:?}")),
    }
}

/// A finite positive number.
fn positive_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("must be a finite number above 0, got {x}")),
        Err(_) => Err(format!("must be a number above 0, got {s:?}")),
    }
}

/// `T,FORCE_N,DURATION_S[,AZIMUTH_DEG]`: a horizontal push at the top vertex.
fn push_arg(s: &str) -> Result<cubli::sim::DisturbanceSpec, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if !(3..=4).contains(&parts.len()) {
        return Err(format!(
            "expected T,FORCE_N,DURATION_S[,AZIMUTH_DEG] (3 or 4 numbers), got {s:?}"
        ));
    }
    let mut v = [0.0; 4];
    for (k, (p, name)) in parts
        .iter()
        .zip(["T", "FORCE_N", "DURATION_S", "AZIMUTH_DEG"])
        .enumerate()
    {
        v[k] = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{name} must be a finite number, got {p:?}"))?;
    }
    if v[0] < 0.0 {
        return Err(format!("T must not be negative, got {}", v[0]));
    }
    if v[2] <= 0.0 {
        return Err(format!("DURATION_S must be above 0, got {}", v[2]));
    }
    Ok(cubli::sim::disturbance::horizontal_push(
        v[0], v[1], v[2], v[3],
    ))
}

/// `I/N`: a shard of a sweep.
fn shard_arg(s: &str) -> Result<cubli::experiment::sweep::run::Shard, String> {
    cubli::experiment::sweep::run::Shard::parse(s)
}

/// A viewer URL with a host and port.
fn viewer_url(s: &str) -> Result<String, String> {
    cubli::record::viewer::sinks::viewer_address(s).map(|_| s.to_string())
}

#[derive(Clone, Copy, ValueEnum)]
enum SurfaceOutput {
    Kp,
    Ki,
    Kd,
}

#[derive(Clone, Copy, ValueEnum)]
enum DefuzzArg {
    Centroid,
    Sampled,
    WeightedAverage,
}

/// Work that would take long or write much.
#[derive(clap::Args)]
struct LargeArgs {
    /// Go ahead with work estimated to take over 30 minutes, to write over 10 GB or to hold
    /// over 8 GB in memory (refused otherwise, with the estimate).
    #[arg(long)]
    allow_large: bool,
}

/// The `sweep` command's arguments.
#[derive(clap::Args)]
struct SweepArgs {
    /// Sweep file (RON; see README).
    sweep: PathBuf,
    /// Trials run at once (default, and at most: the machine's cores).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = at_least_one)]
    jobs: Option<u64>,
    /// Output folder (default runs/<sweep>-<UTC time>/).
    #[arg(long, value_name = "DIR", conflicts_with = "trial")]
    out: Option<PathBuf>,
    /// Run shard I of N only (I from 0 to N - 1: a job array's index): whole cases, the same
    /// number for each shard.
    #[arg(long, value_name = "I/N", allow_hyphen_values = true, value_parser = shard_arg,
          conflicts_with = "trial")]
    shard: Option<cubli::experiment::sweep::run::Shard>,
    /// Continue the sweep whose results are in --out: rows that verify are kept, the others
    /// and the missing trials are run.
    #[arg(long, requires = "out")]
    resume: bool,
    /// Record each trial that fell to DIR/failures/trial-N.rrd (and its trajectory to
    /// trial-N.csv), to watch in Rerun.
    #[arg(long, conflicts_with = "trial")]
    record_failures: bool,
    /// Run trial N alone again (its number in trials.csv) and print its summary.
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = whole_number)]
    trial: Option<u64>,
    /// With --trial: write its Rerun recording here.
    #[arg(long, value_name = "FILE", requires = "trial")]
    save: Option<PathBuf>,
    /// With --trial: write its trajectory, one row per step, to this CSV file.
    #[arg(long, value_name = "FILE", requires = "trial")]
    csv: Option<PathBuf>,
    #[command(flatten)]
    large: LargeArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and print a summary (final attitude, largest tilt, floor contact).
    ///
    /// A fall is a result: the run stops when a vertex reaches the floor and exits 0.
    Run {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Plant to use instead of the scene's own.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        /// Simulated time in seconds instead of the scene's own.
        #[arg(long, value_name = "S", allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Controller to use instead of the scene's own (settings from the scene if it has
        /// them, else the built-in tuned defaults).
        #[arg(long, value_enum)]
        controller: Option<ControllerArg>,
        /// Write the trajectory, one row per step, to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        #[command(flatten)]
        rerun: RerunArgs,
        /// Also run this plant with the same voltages and draw it as a translucent ghost.
        #[arg(long, value_enum, value_name = "PLANT")]
        ghost: Option<PlantArg>,
        /// Pace the run to the wall clock (for watching it live).
        #[arg(long)]
        realtime: bool,
        /// Push the cube: a horizontal force of FORCE_N newtons fixed in the world at
        /// AZIMUTH_DEG from world x towards world y (default 0), at the top vertex, on the
        /// steps that start in [T, T + DURATION_S). Repeatable.
        #[arg(long, value_name = "T,FORCE_N,DURATION_S[,AZIMUTH_DEG]", value_parser = push_arg,
              allow_hyphen_values = true)]
        push: Vec<cubli::sim::DisturbanceSpec>,
        /// Print the summary as one JSON object on standard output, and nothing else there.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// Run a scene on the Rapier plant, replay its voltages into the exact and paper models,
    /// and print their largest differences and the invariant drifts of each plant.
    Crosscheck {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Write the three trajectories side by side to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Keep going after a vertex reaches the floor (no plant models the floor).
        #[arg(long)]
        through_floor: bool,
        /// Run the scene's controller on every plant instead of replaying the Rapier plant's
        /// voltages (open-loop replay of a balancing run diverges: upright is unstable).
        #[arg(long)]
        closed_loop: bool,
        #[command(flatten)]
        rerun: RerunArgs,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// Time a scene with and without the Rerun recording (every step logged).
    Bench {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Simulated time in seconds instead of the scene's own.
        #[arg(
            long,
            value_name = "S",
            default_value_t = 10.0,
            allow_negative_numbers = true
        )]
        duration: f64,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// Run a scene once per controller and print a markdown table of measures for each:
    /// settling, overshoot, steady-state error, IAE, ITAE, wheel speeds, voltage, energy.
    Compare {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Controllers to compare, comma-separated.
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["fuzzy-pid", "pid", "lqr"])]
        controllers: Vec<ControllerArg>,
        /// Plant to use instead of the scene's own.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// Tune a controller's gains on a scene with Nelder-Mead (objective: ITAE of the attitude
    /// errors plus penalties on overshoot, voltage saturation and falls; see README) and
    /// print the best settings as RON to paste into the scene.
    Tune {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Controller to tune (starting from the scene's settings for it).
        #[arg(long, value_enum)]
        controller: ControllerArg,
        /// Number of runs of the scene the search may spend (at least 2).
        #[arg(long, default_value_t = 400, allow_negative_numbers = true,
              value_parser = at_least_two)]
        budget: usize,
        /// Plant to use instead of the scene's own.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        /// Start from the built-in hand-set settings instead of the scene's.
        #[arg(long)]
        from_defaults: bool,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// The control surface of one fuzzy output over (e, ec) in [-6, 6] x [-6, 6], like
    /// MATLAB's gensurf.
    Surface {
        /// Which correction: kp, ki or kd.
        #[arg(long, value_enum)]
        output: SurfaceOutput,
        /// Defuzzifier: centroid (exact), sampled (MATLAB's 101-point sum) or weighted-average
        /// (the paper's eq. 12).
        #[arg(long, value_enum, default_value = "centroid")]
        defuzz: DefuzzArg,
        /// Grid spacing on both inputs (positive).
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true,
              value_parser = positive_number)]
        step: f64,
        /// A rule file instead of the paper's embedded assets/fuzzy-pid.ron.
        #[arg(long, value_name = "FILE")]
        rules: Option<PathBuf>,
        /// Write columns e, ec, value to this CSV file instead of printing a coarse table.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        #[command(flatten)]
        large: LargeArgs,
    },
    /// Run a sweep: trials of a scene over axes of its fields, for each controller, in
    /// parallel, into DIR/trials.csv (a row per trial as it finishes), DIR/summary.json.
    Sweep(SweepArgs),
    /// Draw the paper's figures from run CSVs (`run --csv`): each run's attitude and wheel
    /// speeds against time, and with several runs their tilts together.
    Plot {
        /// Trajectory CSVs.
        #[arg(required = true)]
        csvs: Vec<PathBuf>,
        /// Folder for the PNGs.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Join the shards of a sweep (folders written by `sweep --shard`) into one result.
    Merge {
        /// The shards' folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Folder for the joined trials.csv, sweep.json and summary.json.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Validate a scene and print it with every parameter resolved.
    Check {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    remove_temporaries_on_signal();
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            say(&format!("error: {e}"));
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP: removes this process's temporary files and exits with
/// 128 + the signal. Finished outputs, and files of earlier runs, are untouched.
fn remove_temporaries_on_signal() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let (n, _held) = file::remove_temporaries();
            say(&format!(
                "\ninterrupted: {n} unfinished output file{} removed; finished files are untouched",
                if n == 1 { "" } else { "s" }
            ));
            std::process::exit(128 + signal);
        }
    });
}

/// Writes to standard output; a closed pipe (e.g. `| head`) ends the output quietly.
fn emit(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if out
        .write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .is_err()
    {
        std::process::exit(0);
    }
}

/// One line of the summary for a disturbance: whether the run reached it, and which of the
/// two recovery criteria it met.
fn disturbance_line(d: &cubli::record::recovery::DisturbanceOutcome) -> String {
    let head = format!("disturbance:    {} at {:.3} s: ", d.label, d.start_s);
    if !d.reached {
        return format!("{head}not reached: the run had ended (the cube had fallen) before it\n");
    }
    let band = |t: Option<f64>, what: &str| match t {
        Some(t) => format!("back within {what} after {t:.3} s"),
        None => format!("never back within {what} to stay"),
    };
    let verdict = if d.recovered {
        "recovered (within 0.5 deg at the end)"
    } else {
        "not recovered (not within 0.5 deg at the end)"
    };
    format!(
        "{head}{verdict}; {}, {}; peak error {:.3} deg, tilt {:.3} deg, wheel {:.1} rad/s, \
         current {:.2} A\n",
        band(d.recovery_time_0_5deg_s, "0.5 deg"),
        band(d.recovery_time_s, "2 % of its peak"),
        d.peak_error_deg,
        d.peak_tilt_deg,
        d.peak_wheel_speed_rad_s,
        d.peak_current_a
    )
}

/// Writes a line to standard error; a closed stderr (`2>&1 | head`) is not a reason to fail.
fn say(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{text}");
}

fn note(text: &str) {
    say(&format!("note: {text}"));
}

/// Reads the scene (or the embedded default) and prints its warnings.
fn load(path: Option<&Path>) -> Result<scene::Scene, Error> {
    load_for(path, None)
}

/// [`load`] with the duration (s) the command line gives instead of the scene's.
fn load_for(path: Option<&Path>, duration: Option<f64>) -> Result<scene::Scene, Error> {
    let scene = scene::load_with_duration(path, duration)?;
    for w in &scene.warnings {
        say(&format!("warning: {w}"));
    }
    Ok(scene)
}

/// Refuses the work up front when it is too large (unless allowed), else notes a long one.
fn admit(work: &budget::Work, large: &LargeArgs) -> Result<(), Error> {
    if let Some(text) = work.admit(large.allow_large)? {
        note(&text);
    }
    Ok(())
}

/// The disk a recording will take, for the estimate.
fn recording_work(request: &Option<RecordingRequest>, rows: u64) -> budget::Work {
    match request {
        Some(r) => budget::Work::default().recording(&r.save, rows.div_ceil(r.log_every)),
        None => budget::Work::default(),
    }
}

/// The cores this process may use.
fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The `sweep` command.
fn run_sweep(args: SweepArgs) -> Result<(), Error> {
    use cubli::experiment::sweep::{Sweep, run};
    let sweep = Sweep::load(&args.sweep)?;
    for w in &sweep.base.warnings {
        say(&format!("warning: {w}"));
    }
    if let Some(index) = args.trial {
        return rerun_trial(&sweep, index, args.save.as_deref(), args.csv.as_deref());
    }
    let shard = args.shard.unwrap_or(run::Shard::WHOLE);
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", sweep.name, experiment::utc_stamp()))
    });
    let cores = cores();
    let jobs = match args.jobs {
        Some(j) if j as usize > cores => {
            note(&format!(
                "--jobs {j} is more than the {cores} cores here; running {cores} trials at once"
            ));
            cores
        }
        Some(j) => j as usize,
        None => cores,
    };
    let count = sweep.design().shard_len(shard);
    let per_trial = sweep.trial_seconds();
    let work = budget::Work::seconds_of(
        &format!(
            "{count} trials of up to {} each on {jobs} cores",
            budget::duration_text(per_trial)
        ),
        per_trial * count as f64 / jobs as f64,
    )
    .advising(
        "Cut the axes' values or `samples`, shorten `duration`, enlarge `dt`, or spread the \
         trials over a job array (--shard I/N)",
    );
    admit(&work, &args.large)?;
    say(&format!(
        "sweep {}: {} trials ({} cases x {} controllers){} on {jobs} jobs into {}",
        sweep.source,
        count,
        sweep.cells() * sweep.samples(),
        sweep.spec.controllers.len(),
        if shard == run::Shard::WHOLE {
            String::new()
        } else {
            format!(", shard {}/{}", shard.index, shard.count)
        },
        out.display()
    ));
    let bar = progress_bar(count);
    let options = run::SweepOptions {
        jobs,
        out: out.clone(),
        shard,
        resume: args.resume,
        record_failures: args.record_failures,
        progress: Box::new(bar),
    };
    let ran = run::run(&sweep, &options)?;
    for n in &ran.notes {
        note(&format!("--resume: trials.csv: {n}"));
    }
    let t = &ran.timing;
    say(&format!(
        "ran {} trials in {:.1} s on {} jobs: {:.2} trials/s",
        t.trials, t.seconds, t.jobs, t.trials_per_second
    ));
    emit(&ran.summary.to_string());
    emit(&format!("\nresults: {}\n", out.display()));
    Ok(())
}

/// `sweep --trial N`: one trial run again, as `run` would run its scene.
fn rerun_trial(
    sweep: &cubli::experiment::sweep::Sweep,
    index: u64,
    save: Option<&Path>,
    csv: Option<&Path>,
) -> Result<(), Error> {
    if index >= sweep.trials() {
        return Err(Error::Usage(format!(
            "--trial {index}: the sweep has {} trials (0 to {})",
            sweep.trials(),
            sweep.trials() - 1
        )));
    }
    let trial = sweep.trial(index);
    let values: Vec<String> = sweep
        .spec
        .axes
        .iter()
        .zip(&trial.values)
        .map(|(a, v)| format!("{} = {v}", a.path))
        .collect();
    emit(&format!(
        "trial {index} of {}: case {}, sample {}, {}, seed {}{}{}\n",
        sweep.source,
        trial.case,
        trial.sample,
        trial.controller.name(),
        trial.seed,
        if values.is_empty() { "" } else { "; " },
        values.join(", ")
    ));
    let report = cubli::experiment::sweep::run::rerun_trial(sweep, &trial, save, csv)?;
    emit(&report.summary.to_string());
    emit(&format!("goal:           {}\n", report.verdict.reason));
    for d in &report.disturbances {
        emit(&disturbance_line(d));
    }
    if let Some(path) = csv {
        emit(&format!("trajectory:     {}\n", path.display()));
    }
    if let Some(path) = &report.recording {
        emit(&format!("recording:      {}\n", path.display()));
    }
    match report.recording_failure {
        Some(why) => Err(Error::Recording(why)),
        None => Ok(()),
    }
}

/// Progress of a sweep: a bar on a terminal, a plain line every tenth otherwise.
fn progress_bar(total: u64) -> impl Fn(u64, u64, u64) + Sync + 'static {
    use std::io::IsTerminal;
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} trials, {msg} ({elapsed}, ETA {eta})",
        ) {
            bar.set_style(style);
        }
        bar
    });
    move |done, total, survived| match &bar {
        Some(b) => {
            b.set_position(done);
            b.set_message(format!("{survived} survived"));
            if done == total {
                b.finish_and_clear();
            }
        }
        None => {
            let step = (total / 10).max(1);
            if done % step == 0 || done == total {
                say(&format!("{done}/{total} trials, {survived} survived"));
            }
        }
    }
}

fn dispatch(command: Command) -> Result<(), Error> {
    match command {
        Command::Run {
            scene,
            plant,
            duration,
            controller,
            csv,
            rerun,
            ghost,
            realtime,
            push,
            json,
            large,
        } => {
            let scene = load_for(scene.as_deref(), duration)?;
            if let Some(p) = push.iter().find(|p| p.start() >= scene.spec.duration) {
                return Err(Error::Usage(format!(
                    "--push starts at {} s, at or after the end of the run ({} s)",
                    p.start(),
                    scene.spec.duration
                )));
            }
            let outputs: Vec<(&str, &Path)> = csv
                .iter()
                .map(|p| ("--csv", p.as_path()))
                .chain(rerun.output())
                .collect();
            file::check_outputs(&scene.files, &outputs)?;
            if rerun.no_rerun && ghost.is_some() {
                note(
                    "--ghost is ignored with --no-rerun: the ghost is drawn only in the recording",
                );
            }
            if rerun.no_rerun && realtime {
                note("--realtime is ignored with --no-rerun: it paces the recording's live view");
            }
            let mut recording = rerun.request(&scene.name(), "")?;
            if let Some(r) = recording.as_mut() {
                r.ghost = ghost.map(Into::into);
                r.realtime = realtime;
            }
            let kind = plant.map(Into::into).unwrap_or(scene.spec.plant);
            let spec = scene.controller_spec(controller.map(Into::into));
            let rows = scene.steps() + 1;
            let mut work = budget::Work::runs(&scene, kind, &spec, 1);
            if let Some(g) = ghost {
                work = work.and(budget::Work::runs(
                    &scene,
                    g.into(),
                    &cubli::control::ControllerSpec::default(),
                    1,
                ));
            }
            if let Some(path) = &csv {
                work = work.writing("the CSV", path, budget::csv_bytes(rows));
            }
            admit(&work.and(recording_work(&recording, rows)), &large)?;
            let request = RunRequest {
                plant: Some(kind),
                duration: None,
                controller: controller.map(Into::into),
                csv: csv.clone(),
                recording,
                disturbances: push,
            };
            let controller_text = if spec == cubli::control::ControllerSpec::default() {
                "no controller (open loop at 0 V)".to_string()
            } else {
                spec.kind().name().to_string()
            };
            if !json {
                emit(&format!(
                    "scene {} on the {} plant under {controller_text}\n",
                    scene.source,
                    kind.name(),
                ));
            }
            let report = experiment::run_scene(&scene, &request)?;
            for n in &report.notices {
                note(n);
            }
            if json {
                emit(&report.to_json(&scene, kind, spec.kind(), csv.as_deref()));
                emit("\n");
            } else {
                emit(&report.summary.to_string());
                emit(&format!("goal:           {}\n", report.verdict.reason));
                for d in &report.disturbances {
                    emit(&disturbance_line(d));
                }
                if let Some(path) = &csv {
                    emit(&format!("trajectory:     {}\n", path.display()));
                }
                if let Some(path) = &report.recording {
                    emit(&format!("recording:      {}\n", path.display()));
                    if path.is_file() {
                        emit(&format!("open it with:   rerun {}\n", path.display()));
                    }
                }
            }
            if let Some(e) = report.non_finite {
                return Err(e);
            }
            match report.recording_failure {
                Some(why) => Err(Error::Recording(why)),
                None => Ok(()),
            }
        }
        Command::Crosscheck {
            scene,
            csv,
            through_floor,
            closed_loop,
            rerun,
            large,
        } => {
            let scene = load(scene.as_deref())?;
            let outputs: Vec<(&str, &Path)> = csv
                .iter()
                .map(|p| ("--csv", p.as_path()))
                .chain(rerun.output())
                .collect();
            file::check_outputs(&scene.files, &outputs)?;
            let rows = scene.steps() + 1;
            let spec = scene.controller_spec(None);
            let mut work = PlantKind::ALL
                .iter()
                .map(|k| budget::Work::runs(&scene, *k, &spec, 1))
                .fold(budget::Work::default(), budget::Work::and)
                .holding(
                    "the three trajectories",
                    3 * rows * std::mem::size_of::<cubli::sim::StepRecord>() as u64,
                );
            if let Some(path) = &csv {
                work = work.writing("the CSV", path, budget::csv_bytes(rows) * 3);
            }
            let recording = rerun.request(&scene.name(), "-crosscheck")?;
            admit(&work.and(recording_work(&recording, rows)), &large)?;
            if let Some(path) = &csv {
                // Fail on an unusable path before the run, not after it.
                drop(
                    file::Pending::create(path, Naming::Replace).map_err(|source| {
                        Error::CreateOutput {
                            path: path.clone(),
                            source,
                        }
                    })?,
                );
            }
            let drive = if closed_loop {
                experiment::Drive::ClosedLoop
            } else {
                experiment::Drive::Replay
            };
            emit(&format!("# crosscheck of {}\n\n", scene.source));
            let check = experiment::crosscheck(&scene, !through_floor, drive)?;
            emit(&check.to_string());
            if let Some(path) = &csv {
                check.write_csv(path)?;
                emit(&format!("\ntrajectories: {}\n", path.display()));
            }
            if let Some(r) = recording {
                let (saved, notices) = check.record(&r)?;
                for n in &notices {
                    note(n);
                }
                emit(&format!(
                    "recording:    {0}\nopen it with: rerun {0}\n",
                    saved.display()
                ));
            }
            match check.non_finite() {
                Some(e) => Err(e),
                None => Ok(()),
            }
        }
        Command::Bench {
            scene,
            duration,
            large,
        } => {
            let scene = load_for(scene.as_deref(), Some(duration))?;
            let spec = scene.controller_spec(None);
            let work = budget::Work::runs(&scene, scene.spec.plant, &spec, 2)
                .recording(&std::env::temp_dir().join("bench.rrd"), scene.steps() + 1);
            admit(&work, &large)?;
            emit(&experiment::bench::bench(&scene)?.to_string());
            Ok(())
        }
        Command::Compare {
            scene,
            controllers,
            plant,
            large,
        } => {
            let scene = load(scene.as_deref())?;
            let kind = plant.map(Into::into).unwrap_or(scene.spec.plant);
            let kinds: Vec<ControllerKind> = controllers.into_iter().map(Into::into).collect();
            let work = kinds
                .iter()
                .map(|k| budget::Work::runs(&scene, kind, &scene.controller_spec(Some(*k)), 1))
                .fold(budget::Work::default(), budget::Work::and);
            admit(&work, &large)?;
            let results = compare::compare(&scene, kind, &kinds)?;
            let mut text = format!("# {} on the {} plant\n\n", scene.source, kind.name());
            text += &compare::Overview(&results).to_string();
            for r in &results {
                text += "\n";
                text += &compare::Table(r).to_string();
            }
            emit(&text);
            match results.iter().find_map(|r| r.non_finite()) {
                Some(e) => Err(e),
                None => Ok(()),
            }
        }
        Command::Tune {
            scene,
            controller,
            budget: runs,
            plant,
            from_defaults,
            large,
        } => {
            let scene = load(scene.as_deref())?;
            let kind = plant.map(Into::into).unwrap_or(scene.spec.plant);
            let spec = scene.controller_spec(Some(controller.into()));
            admit(
                &budget::Work::runs(&scene, kind, &spec, runs as u64 + 1),
                &large,
            )?;
            let bar = indicatif::ProgressBar::new(runs as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, best cost {msg} ({elapsed})",
            ) {
                bar.set_style(style);
            }
            let result = tune::tune(
                &scene,
                controller.into(),
                kind,
                runs,
                from_defaults,
                &|n, best| {
                    bar.set_position(n as u64);
                    bar.set_message(format!("{best:.5}"));
                },
            )?;
            bar.finish_and_clear();
            let best = scene::to_ron(&result.spec);
            let eval = compare::evaluate(&scene, kind, &result.spec)?;
            emit(&format!(
                "# tuned {} on {} ({} plant): cost {:.5} from {:.5} in {} runs\n\n{best}\n\n{}",
                ControllerKind::from(controller).name(),
                scene.source,
                kind.name(),
                result.cost,
                result.initial_cost,
                result.evaluations,
                compare::Table(&eval)
            ));
            Ok(())
        }
        Command::Surface {
            output,
            defuzz,
            step,
            rules,
            csv,
            large,
        } => {
            let inputs: Vec<PathBuf> = rules.iter().cloned().collect();
            let outputs: Vec<(&str, &Path)> = csv.iter().map(|p| ("--csv", p.as_path())).collect();
            file::check_outputs(&inputs, &outputs)?;
            let engine = match &rules {
                Some(p) => scene::load_rules(p)?,
                None => cubli::control::FuzzyEngine::paper(),
            };
            let defuzz = match defuzz {
                DefuzzArg::Centroid => Defuzz::Centroid,
                DefuzzArg::Sampled => Defuzz::Sampled(101),
                DefuzzArg::WeightedAverage => Defuzz::WeightedAverage,
            };
            let cells = surface::Surface::cells(&engine, step).map_err(Error::Usage)?;
            let mut work = budget::Work::inferences(cells, defuzz);
            if let Some(path) = &csv {
                work = work.writing("the CSV", path, cells * 40);
            }
            admit(&work, &large)?;
            let k = output as usize;
            let grid = surface::Surface::compute(&engine, k, defuzz, step).map_err(Error::Usage)?;
            match csv {
                Some(path) => {
                    grid.write_csv(&path)?;
                    emit(&format!("surface: {}\n", path.display()));
                }
                None => emit(&grid.table(2.0)),
            }
            Ok(())
        }
        Command::Sweep(args) => run_sweep(args),
        Command::Plot { csvs, out } => {
            std::fs::create_dir_all(&out).map_err(|source| Error::CreateOutput {
                path: out.clone(),
                source,
            })?;
            let outputs = cubli::experiment::plot_runs::outputs(&csvs, &out);
            let named: Vec<(&str, &Path)> =
                outputs.iter().map(|p| ("--out", p.as_path())).collect();
            file::check_outputs(&csvs, &named)?;
            for p in cubli::experiment::plot_runs::plot(&csvs, &out)? {
                emit(&format!("figure: {}\n", p.display()));
            }
            Ok(())
        }
        Command::Merge { shards, out } => {
            if out.join("trials.csv").exists() || out.join("sweep.json").exists() {
                return Err(Error::Usage(format!(
                    "--out {}: holds results already; choose another folder",
                    out.display()
                )));
            }
            let (_, summary) = cubli::experiment::sweep::run::merge(&shards, &out)?;
            emit(&summary.to_string());
            emit(&format!("\nresults: {}\n", out.display()));
            Ok(())
        }
        Command::Check { scene } => {
            let scene = load(scene.as_deref())?;
            // The plant and every controller the scene names must be buildable.
            cubli::plant::build(scene.spec.plant, &scene.plant_config())?;
            for spec in std::iter::once(&scene.spec.controller).chain(&scene.spec.alternatives) {
                scene.build_controller(spec)?;
            }
            emit(&format!("# {} is valid; resolved:\n", scene.source));
            let text = scene::to_ron(&scene.spec);
            emit(&format!("{text}\n"));
            Ok(())
        }
    }
}
