//! What the commands share: flag groups, value parsers, the scene loader, the work admission
//! and the few lines every command writes.

use std::path::{Path, PathBuf};

use clap::ValueEnum;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::experiment::{self, RecordingRequest, budget};
use crate::plant::PlantKind;
use crate::record::file::Naming;
use crate::record::viewer::{DEFAULT_URL, Live};
use crate::scene;

#[derive(Clone, Copy, ValueEnum)]
pub enum PlantArg {
    /// The cube and its wheels as a rapier3d-f64 multibody.
    Rapier,
    /// The cube as one rapier3d-f64 body with its wheels as rotors inside it (fast contact).
    RapierRigid,
    /// The exact rigid-body equations, RK4.
    Exact,
    /// The paper's Lagrangian model (eq. 11, corrected), RK4.
    Paper,
}

impl From<PlantArg> for PlantKind {
    fn from(p: PlantArg) -> Self {
        match p {
            PlantArg::Rapier => PlantKind::Rapier,
            PlantArg::RapierRigid => PlantKind::RapierRigid,
            PlantArg::Exact => PlantKind::Exact,
            PlantArg::Paper => PlantKind::Paper,
        }
    }
}

/// A controller kind named on the command line: fuzzy-pid (the paper's fuzzy self-tuning
/// PID), pid (a PID per attitude axis), lqr (discrete LQR on the linearised exact model),
/// open-loop (the scene's voltages), or a kind registered by the program.
#[derive(Clone, Copy)]
pub struct ControllerArg(ControllerKind);

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        c.0
    }
}

/// Parses `--controller` (the jump-up is a scene's controller, not one to swap in).
pub fn controller_arg(s: &str) -> Result<ControllerArg, String> {
    match ControllerKind::parse(s) {
        Some(ControllerKind::JumpUp) | None => {
            let mut known = vec!["fuzzy-pid", "pid", "lqr", "turn", "open-loop"];
            known.extend(crate::control::registry::kinds().map(|k| k.0));
            Err(format!("expected one of {}", known.join(", ")))
        }
        Some(k) => Ok(ControllerArg(k)),
    }
}

/// Where the Rerun recording goes. By default every run is recorded to
/// runs/<scene>-<UTC time>.rrd; `rerun FILE` opens it.
#[derive(clap::Args)]
pub struct RerunArgs {
    /// Write the recording here instead of runs/<scene>-<UTC time>.rrd.
    #[arg(long, value_name = "FILE")]
    pub save: Option<PathBuf>,
    /// Start a Rerun viewer (`rerun` on PATH) and stream the run to it as well.
    #[arg(long, conflicts_with = "connect")]
    pub spawn: bool,
    /// Stream to a Rerun viewer already running (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_URL,
          value_parser = viewer_url)]
    pub connect: Option<String>,
    /// Record nothing.
    #[arg(long, conflicts_with_all = ["save", "spawn", "connect"])]
    pub no_rerun: bool,
    /// Record every N-th step only.
    #[arg(long, value_name = "N", default_value_t = 1, allow_negative_numbers = true,
          value_parser = at_least_one)]
    pub log_every: u64,
}

impl RerunArgs {
    /// The recording request, or `None` with --no-rerun. The default folder runs/ is created.
    pub fn request(
        &self,
        scene_name: &str,
        suffix: &str,
    ) -> Result<Option<RecordingRequest>, Error> {
        if self.no_rerun {
            return Ok(None);
        }
        let asked = if self.save.is_some() {
            "--save"
        } else if self.spawn {
            "--spawn"
        } else if self.connect.is_some() {
            "--connect"
        } else {
            "the run's recording to runs/ (the default)"
        };
        crate::record::viewer::require(asked)
            .map_err(|why| Error::Usage(format!("{why}, or pass --no-rerun to record nothing")))?;
        let (save, naming) = match &self.save {
            Some(p) => (p.clone(), Naming::Replace),
            None => {
                let dir = PathBuf::from("runs");
                std::fs::create_dir_all(&dir).map_err(Error::create_output(&dir))?;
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

    /// The outputs to check before the run: `--csv` when given, and `--save`.
    pub fn outputs<'a>(&'a self, csv: &'a Option<PathBuf>) -> Vec<(&'static str, &'a Path)> {
        csv.iter()
            .map(|p| ("--csv", p.as_path()))
            .chain(self.save.as_deref().map(|p| ("--save", p)))
            .collect()
    }
}

/// A whole number of at least 1 (a count of steps).
pub fn at_least_one(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= u64::MAX as i128 => Ok(n as u64),
        Ok(n) if n < 1 => Err(format!("must be at least 1, got {n}")),
        Ok(n) => Err(format!("must be at most {}, got {n}", u64::MAX)),
        Err(_) => Err(format!("must be a whole number of at least 1, got {s:?}")),
    }
}

/// A whole number from 0 to 2^64 - 1.
pub fn whole_number(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if (0..=u64::MAX as i128).contains(&n) => Ok(n as u64),
        Ok(n) if n < 0 => Err(format!("must not be negative, got {n}")),
        Ok(n) => Err(format!("must be at most {}, got {n}", u64::MAX)),
        Err(_) => Err(format!("must be a whole number, got {s:?}")),
    }
}

/// A whole number of at least 2 (a budget of runs).
pub fn at_least_two(s: &str) -> Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 2 && n <= usize::MAX as i128 => Ok(n as usize),
        Ok(n) => Err(format!("must be at least 2 runs, got {n}")),
        Err(_) => Err(format!("must be a whole number of at least 2, got {s:?}")),
    }
}

/// A finite positive number.
pub fn positive_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("must be a finite number above 0, got {x}")),
        Err(_) => Err(format!("must be a number above 0, got {s:?}")),
    }
}

/// `T,FORCE_N,DURATION_S[,AZIMUTH_DEG]`: a horizontal push at the top vertex.
pub fn push_arg(s: &str) -> Result<crate::sim::DisturbanceSpec, String> {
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
    crate::sim::checked_push(v[0], v[1], v[2], v[3])
}

/// `I/N`: a shard of a sweep.
pub fn shard_arg(s: &str) -> Result<crate::experiment::sweep::Shard, String> {
    crate::experiment::sweep::Shard::parse(s)
}

/// A viewer URL with a host and port.
pub fn viewer_url(s: &str) -> Result<String, String> {
    crate::record::viewer::viewer_address(s).map(|_| s.to_string())
}

#[derive(Clone, Copy, ValueEnum)]
pub enum SurfaceOutput {
    Kp,
    Ki,
    Kd,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DefuzzArg {
    Centroid,
    Sampled,
    WeightedAverage,
}

/// What a controller process is sent each step (`--input`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InputArg {
    /// The measured state (input 0).
    State,
    /// The fused IMU reading and the wheel speeds (input 1).
    Imu,
    /// The sensors' counts (input 2).
    Counts,
}

/// A controller outside the simulator, in the loop.
#[derive(clap::Args, Default)]
pub struct RemoteArgs {
    /// Processor in the loop: run this firmware ELF on an emulated STM32F405 (QEMU's
    /// netduinoplus2) as the controller, in lockstep.
    #[arg(long, value_name = "FIRMWARE.elf", group = "remote")]
    pub pil: Option<PathBuf>,
    /// Hardware in the loop: the firmware on a board at this serial device (default 115200
    /// baud).
    #[arg(long, value_name = "DEVICE[,BAUD]", group = "remote")]
    pub pil_serial: Option<String>,
    /// Software in the loop: start this command (through the shell) and speak the step
    /// protocol over its standard input and output.
    #[arg(long, value_name = "COMMAND", group = "remote")]
    pub controller_process: Option<String>,
    /// With --controller-process: what the process is sent each step, as a board is: the
    /// `state` (protocol input 0, the default: the host's estimate with `sensors`), the fused
    /// `imu` reading (input 1) or the sensors' `counts` (input 2, what a firmware reads).
    #[arg(long, value_enum, requires = "controller_process")]
    pub input: Option<InputArg>,
    /// With --pil or --pil-serial: the board leaves its telemetry (errors, gains, its stack's
    /// depth) out of its replies, for the shortest frames on a real board's link. On `run`,
    /// every controller's signals and telemetry are left out of the outputs.
    #[arg(long)]
    pub no_telemetry: bool,
}

impl RemoteArgs {
    /// [`RemoteArgs::remote`] for a single run, where `--no-telemetry` also leaves the
    /// signals of any controller out of the outputs: the peer, and whether to.
    pub fn for_run(&self) -> Result<(Option<crate::link::Remote>, bool), Error> {
        let remote = self.peer()?;
        let remote = match remote {
            Some(r @ (crate::link::Remote::Emulated(..) | crate::link::Remote::Serial(..)))
                if self.no_telemetry =>
            {
                Some(r.without_telemetry())
            }
            other => other,
        };
        Ok((remote, self.no_telemetry))
    }

    /// The controller asked for: a missing ELF or device is bad input (exit 2), a missing
    /// emulator a failure (exit 1).
    pub fn remote(&self) -> Result<Option<crate::link::Remote>, Error> {
        let remote = self.peer()?;
        if !self.no_telemetry {
            return Ok(remote);
        }
        match remote {
            Some(r @ (crate::link::Remote::Emulated(..) | crate::link::Remote::Serial(..))) => {
                Ok(Some(r.without_telemetry()))
            }
            _ => Err(Error::Usage(
                "--no-telemetry: only with --pil or --pil-serial (a board's replies)".into(),
            )),
        }
    }

    /// The peer named, its telemetry asked for.
    fn peer(&self) -> Result<Option<crate::link::Remote>, Error> {
        use crate::link::Remote;
        if let Some(elf) = &self.pil {
            if !elf.is_file() {
                return Err(Error::Usage(format!(
                    "--pil: {} is not a file (build the firmware: see docs/board.md, Processor in the loop)",
                    elf.display()
                )));
            }
            crate::link::check_emulator()?;
            crate::link::check_firmware(elf)
                .map_err(|why| Error::Usage(format!("--pil: {}: {why}", elf.display())))?;
            return Ok(Some(Remote::Emulated(elf.clone(), Default::default())));
        }
        if let Some(arg) = &self.pil_serial {
            let remote = Remote::serial(arg).map_err(Error::Usage)?;
            if let Remote::Serial(dev, _, _) = &remote
                && !dev.exists()
            {
                return Err(Error::Usage(format!(
                    "--pil-serial: {} does not exist",
                    dev.display()
                )));
            }
            return Ok(Some(remote));
        }
        if let Some(cmd) = &self.controller_process
            && cmd.trim().is_empty()
        {
            return Err(Error::Usage(
                "--controller-process: the command is empty".into(),
            ));
        }
        let input = match self.input {
            None | Some(InputArg::State) => crate::link::StepInput::State,
            Some(InputArg::Imu) => crate::link::StepInput::Imu,
            Some(InputArg::Counts) => crate::link::StepInput::Counts,
        };
        Ok(self
            .controller_process
            .clone()
            .map(|cmd| Remote::Process(cmd, input)))
    }
}

/// Work that would take long or write much.
#[derive(clap::Args)]
pub struct LargeArgs {
    /// Go ahead with work estimated to take over 30 minutes, to write over 10 GB or to hold
    /// over 8 GB in memory (refused otherwise, with the estimate).
    #[arg(long)]
    pub allow_large: bool,
}

/// Writes to standard output; a closed pipe (e.g. `| head`) ends the output quietly.
pub fn emit(text: &str) {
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
pub fn disturbance_line(d: &crate::record::DisturbanceOutcome) -> String {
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
pub fn say(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{text}");
}

pub fn note(text: &str) {
    say(&format!("note: {text}"));
}

/// Fields of the scene set from the command line.
#[derive(clap::Args, Clone, Default)]
pub struct SetArgs {
    /// Set a field of the scene, by its path, to a RON value (repeatable; in order):
    /// `--set params.rm=1.7`, `--set initial.attitude_deg=(1.0,0.0,0.0)`,
    /// `--set controller.q_wheel=0.001`. Checked as the scene file is; every output says it
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<crate::experiment::overrides::Override>,
}

/// The label a sweep's fingerprint takes for `set` (empty: nothing set).
pub fn set_label(set: &SetArgs) -> String {
    let all: Vec<String> = set.set.iter().map(|o| o.to_string()).collect();
    if all.is_empty() {
        String::new()
    } else {
        format!("set {}", all.join(" "))
    }
}

/// A sweep file's sweep with `--set` on its base scene.
pub fn sweep_with_set(
    sweep: crate::experiment::sweep::Sweep,
    set: &SetArgs,
) -> Result<crate::experiment::sweep::Sweep, Error> {
    let overrides = set.set.clone();
    let sweep = sweep.rebased(
        |base| crate::experiment::overrides::apply(base, &overrides),
        &set_label(set),
    )?;
    for (p, v) in sweep.base.set() {
        note(&format!("set {p} = {v} on the base scene"));
    }
    Ok(sweep)
}

/// Reads the scene (or the embedded default) and prints its warnings.
pub fn load(path: Option<&Path>) -> Result<scene::Scene, Error> {
    load_for(path, None, &SetArgs::default())
}

/// [`load`] with the duration (s) the command line gives instead of the scene's and its
/// `--set` fields.
pub fn load_for(
    path: Option<&Path>,
    duration: Option<f64>,
    set: &SetArgs,
) -> Result<scene::Scene, Error> {
    let scene = scene::load_with_duration(path, duration)?;
    let scene = crate::experiment::overrides::apply(scene, &set.set)?;
    for w in scene.warnings() {
        say(&format!("warning: {w}"));
    }
    for (p, v) in scene.set() {
        note(&format!("set {p} = {v}"));
    }
    Ok(scene)
}

/// Refuses the work up front when it is too large (unless allowed), else notes a long one.
pub fn admit(work: &budget::Work, large: &LargeArgs) -> Result<(), Error> {
    if let Some(text) = work.admit(large.allow_large)? {
        note(&text);
    }
    Ok(())
}

/// A run's summary as text: the summary, its goal, its disturbances and its files.
pub fn print_text(report: &crate::experiment::RunReport, csv: Option<&Path>) {
    emit(&report.summary.to_string());
    emit(&format!("goal:           {}\n", report.verdict.reason));
    for d in &report.disturbances {
        emit(&disturbance_line(d));
    }
    if let Some(link) = &report.link {
        emit(&format!("link:           {link}\n"));
    }
    if let Some(path) = csv {
        emit(&format!("trajectory:     {}\n", path.display()));
    }
    if let Some(path) = &report.recording {
        emit(&format!("recording:      {}\n", path.display()));
        if path.is_file() {
            emit(&format!("open it with:   rerun {}\n", path.display()));
        }
    }
}

/// The cores this process may use.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
