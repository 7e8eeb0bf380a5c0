//! Up-front estimates of what a command will cost in time, disk and memory, so that work that
//! would take hours, fill the disk or exhaust memory is refused before it starts, with the
//! estimate, unless the user asks to go ahead (`--allow-large`).
//!
//! The costs per step are measured on the reference machine (2 cores; `cubli bench` and the
//! criterion benchmark `step`) and rounded up: an estimate errs long.

use std::path::{Path, PathBuf};

use crate::control::{ControllerKind, ControllerSpec, Defuzz};
use crate::error::Error;
use crate::experiment::RecordingRequest;
use crate::link::Remote;
use crate::plant::PlantKind;
use crate::scene::Scene;

/// Work estimated to take longer than this is refused, s.
pub const MAX_SECONDS: f64 = 30.0 * 60.0;
/// Work estimated to take longer than this is announced, s.
pub const NOTE_SECONDS: f64 = 60.0;
/// Output larger than this is refused, bytes.
pub const MAX_DISK_BYTES: u64 = 10_000_000_000;
/// Memory held larger than this is refused, bytes.
pub const MAX_MEMORY_BYTES: u64 = 8_000_000_000;

/// Bytes of one recorded step in a Rerun recording (every series, the cube, wheels, arrows).
pub const RECORDING_BYTES_PER_ROW: u64 = 900;
/// Time to record one step to Rerun, s.
pub const RECORDING_SECONDS_PER_ROW: f64 = 16e-6;
/// Bytes of one CSV row (30 columns of shortest round-trip decimals).
pub const CSV_BYTES_PER_ROW: u64 = 600;

/// Cost of one step of a plant, s (on the floor the exact plant sub-steps its contacts).
fn plant_step_seconds(kind: PlantKind, substeps: usize, floor: bool) -> f64 {
    match kind {
        PlantKind::Rapier => 2.5e-6 + 4.5e-6 * substeps as f64,
        PlantKind::RapierRigid => 3.5e-6 + 2.0e-6 * substeps as f64,
        PlantKind::Exact if floor => 0.3e-6 + 1.2e-6 * substeps as f64,
        PlantKind::Exact => 0.6e-6,
        PlantKind::Paper => 0.6e-6,
    }
}

/// Cost of one fuzzy inference of the three corrections for one axis, s.
fn inference_seconds(defuzz: Defuzz) -> f64 {
    match defuzz {
        Defuzz::Centroid => 2.5e-6,
        Defuzz::WeightedAverage => 0.3e-6,
        Defuzz::Table(_) => 0.03e-6,
        // Each sample evaluates the clipped output sets of three outputs.
        Defuzz::Sampled(n) => 0.3e-6 + 3.0 * 10e-9 * n as f64,
    }
}

/// Cost of one controller update, s.
fn controller_step_seconds(spec: &ControllerSpec) -> f64 {
    match spec {
        ControllerSpec::FuzzyPid(s) => 0.3e-6 + 3.0 * inference_seconds(s.defuzz),
        ControllerSpec::Lqr(_) | ControllerSpec::Turn(_) | ControllerSpec::Nonlinear(_) => 0.2e-6,
        ControllerSpec::Pid(_) | ControllerSpec::OpenLoop(_) => 0.1e-6,
        ControllerSpec::JumpUp(_) | ControllerSpec::Fall(_) | ControllerSpec::Walk(_) => 3.0e-6,
        // Unknown: taken as a fuzzy PID's, the costliest built-in law.
        ControllerSpec::Custom(_) => 3.0e-6,
    }
}

/// Time of one step's exchange with a controller outside the simulator, s, rounded up: a
/// board at a serial port is bound by its baud rate (a step frame and its reply at 10 bits a
/// byte, 8N1, the largest of each) and a USB adapter's latency; QEMU's emulated USART takes the bytes one per turn
/// of its main loop (2 to 12 ms an exchange, whatever the computation); a process answers
/// over pipes in tens of microseconds.
pub fn exchange_seconds(remote: &Remote) -> f64 {
    use cubli_protocol::message::{Reply, Step};
    use cubli_protocol::{HEADER, TRAILER};
    let bytes = (2 * (HEADER + TRAILER) + Step::MAX + Reply::MAX) as f64;
    match remote {
        Remote::Emulated(..) => 12e-3,
        Remote::Serial(_, baud, _) => bytes * 10.0 / f64::from(*baud) + 1e-3,
        Remote::Process(..) => 100e-6,
        Remote::InProcess(_) => 20e-6,
    }
}

/// The exchanges of `runs` runs of `scene` with `remote` (one per control step).
pub fn link(scene: &Scene, remote: Option<&Remote>, runs: u64) -> Work {
    let Some(remote) = remote else {
        return Work::default();
    };
    let exchanges = (scene.steps() / scene.spec.control_every.max(1)) as f64 * runs as f64;
    let each = exchange_seconds(remote);
    Work::seconds_of(
        &format!(
            "{exchanges} exchanges with {} (~{} ms each)",
            remote.describe(),
            crate::format::num(each * 1e3)
        ),
        exchanges * each,
    )
}

/// Bytes of a recording of `rows` rows.
pub fn recording_bytes(rows: u64) -> u64 {
    rows.saturating_mul(RECORDING_BYTES_PER_ROW)
}

/// Bytes of a trajectory CSV of `rows` rows.
pub fn csv_bytes(rows: u64) -> u64 {
    rows.saturating_mul(CSV_BYTES_PER_ROW)
}

/// What a command is estimated to cost.
#[derive(Debug, Clone, Default)]
pub struct Work {
    seconds: f64,
    /// What takes the time, for the message.
    doing: Vec<String>,
    /// (what, folder, bytes) of each output.
    writes: Vec<(String, PathBuf, u64)>,
    /// (what, bytes) held in memory.
    holds: Vec<(String, u64)>,
    /// How to make the work smaller, for the refusal; the default speaks of one run.
    advice: Option<String>,
}

impl Work {
    /// `runs` runs of the scene on `plant` under `spec`.
    pub fn runs(scene: &Scene, plant: PlantKind, spec: &ControllerSpec, runs: u64) -> Self {
        let steps = scene.steps() as f64 * runs as f64;
        let floor = scene.spec.support.is_floating();
        let per_step =
            plant_step_seconds(plant, scene.spec.substeps, floor) + controller_step_seconds(spec);
        let substepped = plant.is_rapier() || (floor && plant == PlantKind::Exact);
        let substeps = if substepped {
            format!(" x {} substeps", scene.spec.substeps)
        } else {
            String::new()
        };
        let runs_text = if runs == 1 {
            String::new()
        } else {
            format!("{runs} runs of ")
        };
        Self {
            seconds: steps * per_step,
            doing: vec![format!(
                "{runs_text}{} steps{substeps} on the {} plant under {} (~{:.1} us a step)",
                scene.steps(),
                plant.name(),
                spec.kind().name(),
                per_step * 1e6
            )],
            ..Self::default()
        }
    }

    /// `cells` fuzzy inferences of one output.
    pub fn inferences(cells: u64, defuzz: Defuzz) -> Self {
        Self {
            seconds: cells as f64 * inference_seconds(defuzz),
            doing: vec![format!("{cells} fuzzy inferences")],
            ..Self::default()
        }
    }

    /// Work of `seconds` s, described as `what`.
    pub fn seconds_of(what: &str, seconds: f64) -> Self {
        Self {
            seconds,
            doing: vec![what.to_string()],
            ..Self::default()
        }
    }

    /// Both pieces of work.
    pub fn and(mut self, other: Work) -> Self {
        self.seconds += other.seconds;
        self.doing.extend(other.doing);
        self.writes.extend(other.writes);
        self.holds.extend(other.holds);
        self.advice = self.advice.or(other.advice);
        self
    }

    /// Adds an output of `bytes` written to `path`.
    pub fn writing(mut self, what: &str, path: &Path, bytes: u64) -> Self {
        let folder = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        self.writes.push((what.to_string(), folder, bytes));
        self
    }

    /// Adds a Rerun recording of `rows` rows to `path`: its time and its size.
    pub fn recording(mut self, path: &Path, rows: u64) -> Self {
        self.seconds += rows as f64 * RECORDING_SECONDS_PER_ROW;
        self.doing.push(format!("recording {rows} steps"));
        self.writing("the recording", path, recording_bytes(rows))
    }

    /// Replaces the advice of the refusal (what the command can cut).
    pub fn advising(mut self, advice: &str) -> Self {
        self.advice = Some(advice.to_string());
        self
    }

    /// Adds `bytes` held in memory.
    pub fn holding(mut self, what: &str, bytes: u64) -> Self {
        self.holds.push((what.to_string(), bytes));
        self
    }

    /// Estimated wall time, s.
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Refuses the work when it is estimated too large and `allow_large` is false; returns a
    /// note for the user when it is long (or large and allowed).
    pub fn admit(&self, allow_large: bool) -> Result<Option<String>, Error> {
        let mut too_large = Vec::new();
        if self.seconds > MAX_SECONDS {
            too_large.push(format!(
                "it would take about {} ({})",
                duration_text(self.seconds),
                self.doing.join(", ")
            ));
        }
        for (what, folder, bytes) in &self.writes {
            let free = free_bytes(folder);
            if *bytes > MAX_DISK_BYTES || free.is_some_and(|f| *bytes > f) {
                too_large.push(format!(
                    "{what} would take about {}{}",
                    bytes_text(*bytes),
                    free.map(|f| format!(" of the {} free in {}", bytes_text(f), folder.display()))
                        .unwrap_or_default()
                ));
            }
        }
        let held: u64 = self.holds.iter().map(|h| h.1).sum();
        if held > MAX_MEMORY_BYTES {
            let what: Vec<&str> = self.holds.iter().map(|h| h.0.as_str()).collect();
            too_large.push(format!(
                "{} would hold about {} in memory",
                what.join(" and "),
                bytes_text(held)
            ));
        }
        if !too_large.is_empty() && !allow_large {
            let advice = self.advice.as_deref().unwrap_or(
                "Shorten the run (`duration`), enlarge `dt`, record less (--log-every, \
                 --no-rerun)",
            );
            return Err(Error::TooLarge(format!(
                "refusing to start: {}. {advice} or pass --allow-large to go ahead",
                too_large.join("; ")
            )));
        }
        if !too_large.is_empty() {
            return Ok(Some(format!(
                "going ahead with large work (--allow-large): {}",
                too_large.join("; ")
            )));
        }
        Ok((self.seconds > NOTE_SECONDS)
            .then(|| format!("this will take about {}", duration_text(self.seconds))))
    }
}

/// The disk and time of a Rerun recording of `rows` rows, if one is asked.
pub fn recording(request: Option<&RecordingRequest>, rows: u64) -> Work {
    match request {
        Some(r) => Work::default().recording(&r.save, rows.div_ceil(r.log_every)),
        None => Work::default(),
    }
}

/// `run`: the scene on `plant` under `spec` (or `remote`), a ghost plant driven by the same
/// volts, the CSV and the recording.
pub fn single_run(
    scene: &Scene,
    plant: PlantKind,
    spec: &ControllerSpec,
    remote: Option<&Remote>,
    ghost: Option<PlantKind>,
    csv: Option<&Path>,
    record: Option<&RecordingRequest>,
) -> Work {
    let rows = scene.steps() + 1;
    let mut work = Work::runs(scene, plant, spec, 1).and(link(scene, remote, 1));
    if let Some(g) = ghost {
        work = work.and(Work::runs(scene, g, &ControllerSpec::default(), 1));
    }
    if let Some(path) = csv {
        work = work.writing("the CSV", path, csv_bytes(rows));
    }
    work.and(recording(record, rows))
}

/// `crosscheck`: the scene on every plant, their trajectories held for the comparison, the
/// side-by-side CSV and the recording.
pub fn crosscheck(
    scene: &Scene,
    spec: &ControllerSpec,
    csv: Option<&Path>,
    record: Option<&RecordingRequest>,
) -> Work {
    let rows = scene.steps() + 1;
    let mut work = PlantKind::ALL
        .iter()
        .map(|k| Work::runs(scene, *k, spec, 1))
        .fold(Work::default(), Work::and)
        .holding(
            "the three trajectories",
            3 * rows * std::mem::size_of::<crate::sim::StepRecord>() as u64,
        );
    if let Some(path) = csv {
        work = work.writing("the CSV", path, csv_bytes(rows) * 3);
    }
    work.and(recording(record, rows))
}

/// `bench`: two runs of the scene, one recorded to a temporary file.
pub fn bench(scene: &Scene) -> Work {
    Work::runs(scene, scene.spec.plant, &scene.controller_spec(None), 2)
        .recording(&std::env::temp_dir().join("bench.rrd"), scene.steps() + 1)
}

/// `compare`: one run per controller (each on the board `remote` names), and one more for a
/// controller process.
pub fn compare(
    scene: &Scene,
    plant: PlantKind,
    controllers: &[ControllerKind],
    remote: Option<&Remote>,
) -> Work {
    let (board, process) = match remote {
        Some(r @ Remote::Process(..)) => (None, Some(r)),
        r => (r, None),
    };
    controllers
        .iter()
        .map(|k| Work::runs(scene, plant, &scene.controller_spec(Some(*k)), 1))
        .fold(Work::default(), Work::and)
        .and(link(scene, board, controllers.len() as u64))
        .and(link(scene, process, 1))
}

/// A sweep's `trials`, each taking at most `per_trial` s, on `jobs` cores.
pub fn sweep(trials: u64, per_trial: f64, jobs: usize) -> Work {
    Work::seconds_of(
        &format!(
            "{trials} trials of up to {} each on {jobs} cores",
            duration_text(per_trial)
        ),
        per_trial * trials as f64 / jobs as f64,
    )
    .advising(
        "Cut the axes' values or `samples`, shorten `duration`, enlarge `dt`, or spread the \
         trials over a job array (--shard I/N)",
    )
}

/// Free bytes on the file system of `folder`, if it can be asked.
fn free_bytes(folder: &Path) -> Option<u64> {
    let st = rustix::fs::statvfs(folder).ok()?;
    Some(st.f_bavail.saturating_mul(st.f_frsize))
}

/// "3.2 h", "12 min", "40 s".
pub fn duration_text(seconds: f64) -> String {
    if seconds >= 2.0 * 86_400.0 {
        format!("{:.1} days", seconds / 86_400.0)
    } else if seconds >= 3600.0 {
        format!("{:.1} h", seconds / 3600.0)
    } else if seconds >= 60.0 {
        format!("{:.0} min", seconds / 60.0)
    } else {
        format!("{seconds:.0} s")
    }
}

/// "850 GB", "12.3 MB".
pub fn bytes_text(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}
