//! One scene on one plant, with optional CSV output and a summary.

use std::path::PathBuf;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::model::Balance;
use crate::model::frames;
use crate::plant::PlantKind;
use crate::record::file::Naming;
use crate::record::recovery::{DisturbanceOutcome, Recovery};
use crate::record::signals::{SignalStats, SignalSummary};
use crate::record::viewer::{
    FileRequest, Ghost, GhostSource, Live, RecorderOptions, RerunRecorder,
};
use crate::record::{CsvRecorder, Summary};
use crate::scene::Scene;
use crate::sim::goal;
use crate::sim::{self, DisturbanceSpec, Ending, Observer};

/// Where a run's Rerun recording goes.
#[derive(Debug, Clone)]
pub struct RecordingRequest {
    /// The .rrd file to write.
    pub save: PathBuf,
    /// Whether `save` may replace a file (a name the user gave) or takes a free variant of it
    /// (a name the program chose).
    pub naming: Naming,
    /// A live viewer to stream to as well.
    pub live: Live,
    /// Record every n-th step.
    pub log_every: u64,
    /// Draw this plant, driven by the same voltages, as a translucent ghost.
    pub ghost: Option<PlantKind>,
    /// Pace the run to the wall clock.
    pub realtime: bool,
}

impl RecordingRequest {
    /// Every step to the file `save` (replaced if it exists), no viewer, no ghost.
    pub fn file(save: &std::path::Path) -> Self {
        Self {
            save: save.to_path_buf(),
            naming: Naming::Replace,
            live: Live::None,
            log_every: 1,
            ghost: None,
            realtime: false,
        }
    }
}

/// What to run and where to write it.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    /// Plant to use instead of the scene's own.
    pub plant: Option<PlantKind>,
    /// Duration to use instead of the scene's own, s.
    pub duration: Option<f64>,
    /// Controller to use instead of the scene's own.
    pub controller: Option<ControllerKind>,
    /// Trajectory CSV to write.
    pub csv: Option<PathBuf>,
    /// Rerun recording; `None` records nothing.
    pub recording: Option<RecordingRequest>,
    /// Disturbances added to the scene's (`--push`).
    pub disturbances: Vec<DisturbanceSpec>,
    /// A controller outside the simulator (`--pil`, `--pil-serial`, `--controller-process`).
    pub remote: Option<crate::link::Remote>,
    /// Leave the controller's signals and telemetry out of every output (`--no-telemetry`).
    pub quiet: bool,
}

/// What a run produced.
pub struct RunReport {
    /// What the run measured.
    pub summary: Summary,
    /// Whether the scene's goal was met.
    pub verdict: goal::Verdict,
    /// How the cube took each disturbance.
    pub disturbances: Vec<DisturbanceOutcome>,
    /// The finished Rerun recording.
    pub recording: Option<PathBuf>,
    /// What the user should be told about the live view.
    pub notices: Vec<String>,
    /// Why the recording could not be finished, if it could not.
    pub recording_failure: Option<String>,
    /// The run went non-finite, or its controller outside the simulator failed: the error to
    /// end with, after the summary (of the run up to its last recorded state) is shown.
    pub non_finite: Option<Error>,
    /// What the link to a controller outside the simulator counted.
    pub link: Option<crate::link::LinkStats>,
    /// The controller's signals over the run.
    pub signals: SignalStats,
}

/// Runs the scene and returns its summary. A fall is a result, not an error; a non-finite
/// state is reported in [`RunReport::non_finite`], and the CSV keeps the rows written before it.
pub fn run_scene(scene: &Scene, request: &RunRequest) -> Result<RunReport, Error> {
    run_scene_with(scene, request, None, &mut [])
}

/// A controller the library does not build (a Python callable, say), with the sensor it reads
/// through where it is not the scene's (the sensors' counts).
pub struct Swapped {
    /// The controller.
    pub controller: Box<dyn crate::control::Controller>,
    /// Its sensor; the scene's when `None`.
    pub sensor: Option<Box<dyn crate::sim::Sensor>>,
}

impl From<Box<dyn crate::control::Controller>> for Swapped {
    fn from(controller: Box<dyn crate::control::Controller>) -> Self {
        Self {
            controller,
            sensor: None,
        }
    }
}

/// [`run_scene`] with the scene's controller (and sensor) replaced by `swapped` when given,
/// and `extra` observing every step beside the run's own recorders (an observer's error stops
/// the run and is returned).
pub fn run_scene_with(
    scene: &Scene,
    request: &RunRequest,
    swapped: Option<Swapped>,
    extra: &mut [&mut dyn Observer],
) -> Result<RunReport, Error> {
    let scene = match request.duration {
        Some(d) => scene.with_duration(d).map_err(Error::Usage)?,
        None => scene.clone(),
    };
    let kind = request.plant.unwrap_or(scene.spec.plant);
    let spec = scene.controller_spec(request.controller);
    let ghost = request.recording.as_ref().and_then(|r| r.ghost);
    let mut rig = rig::build(
        &scene,
        &RigRequest {
            plant: Some(kind),
            controller: Some(spec.clone()),
            ghosts: ghost.into_iter().collect(),
            extra_disturbances: request.disturbances.clone(),
            remote: request.remote.clone(),
            ..RigRequest::default()
        },
    )?;
    fit(&mut rig, swapped, request.quiet);
    let channels = rig.controller.channels();
    let csv = request.csv.as_ref();
    let mut csv = (csv.map(|p| CsvRecorder::create(p, &channels).map_err(Error::create_output(p))))
        .transpose()?;
    let mut signals = SignalStats::new(&channels);
    let mut recorder = recorder(&scene, request, &spec, &rig)?;
    let mut summary = Summary {
        balance: scene.balance(),
        sensing: scene.spec.sensors.is_some(),
        balance_from: (scene.spec.duration / 2.0).min(1.0),
        ..Summary::default()
    };
    let mut recovery = Recovery::new(&rig.disturbances.events, &scene.spec.reference)
        .on(&scene.model, scene.balance());
    let result = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut summary, &mut recovery, &mut signals];
        if let Some(c) = csv.as_mut() {
            observers.push(c);
        }
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        for o in extra.iter_mut() {
            observers.push(&mut **o);
        }
        sim::run(&mut rig, &mut observers)
    };
    let outcome = result.map_err(|source| Error::WriteOutput {
        path: request
            .csv
            .clone()
            .or_else(|| request.recording.as_ref().map(|r| r.save.clone()))
            .unwrap_or_default(),
        source,
    })?;
    let (recording, mut notices, recording_failure) = match recorder {
        Some(r) => (r.saved, r.notices, r.failure),
        None => (None, vec![], None),
    };
    if let Some(n) = current_note(&scene, summary.max_current) {
        notices.push(n);
    }
    let non_finite = match outcome.ending {
        Ending::NonFinite { t, step, culprit } => Some(Error::NonFinite {
            t,
            step,
            culprit,
            kept: request.csv.clone(),
        }),
        _ => super::lost(&rig, outcome.ending),
    };
    let link = rig.link.as_ref().map(|l| l.stats());
    let last = summary.last.unwrap_or(outcome.final_state);
    let stages: Vec<&str> = summary.phases.iter().map(|p| p.1.name()).collect();
    let verdict = scene.goal(spec.kind()).judge(
        outcome.ending,
        goal::final_error_deg(&scene.truth, scene.balance(), &scene.spec.reference, &last),
        &stages,
        summary.track.steps_at_s.len(),
    );
    Ok(RunReport {
        verdict,
        summary,
        signals,
        disturbances: recovery.outcomes(),
        recording,
        notices,
        recording_failure,
        non_finite,
        link,
    })
}

/// Puts the `swapped` controller and sensor into `rig`, and with `quiet` leaves its signals
/// and telemetry out of the record.
fn fit(rig: &mut crate::sim::Rig, swapped: Option<Swapped>, quiet: bool) {
    if let Some(s) = swapped {
        rig.controller = s.controller;
        if let Some(sensor) = s.sensor {
            rig.sensor = sensor;
        }
    }
    if quiet {
        let placeholder = Box::new(crate::control::OpenLoop::new(Default::default()));
        let loud = std::mem::replace(&mut rig.controller, placeholder);
        rig.controller = Box::new(Quiet(loud));
    }
}

/// A controller with its signals and telemetry left out of the record (`--no-telemetry`): it
/// commands as it would.
struct Quiet(Box<dyn crate::control::Controller>);

impl crate::control::Controller for Quiet {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn update(&mut self, measured: &crate::model::CubeState, dt: f64) -> crate::control::Command {
        self.0.update(measured, dt)
    }
    fn drivers(&self) -> crate::control::Drivers {
        self.0.drivers()
    }
    fn phase(&self) -> Option<crate::control::Phase> {
        self.0.phase()
    }
    fn fault(&self) -> Option<String> {
        self.0.fault()
    }
    fn signals(&self) -> crate::control::Signals {
        crate::control::Signals::default()
    }
}

/// A current above which a run with no driver limit is told it asks more than a cube's
/// drivers give, A.
const UNLIMITED_CURRENT_NOTE_A: f64 = 20.0;

/// The note for a run that drew over [`UNLIMITED_CURRENT_NOTE_A`] with no current limit in
/// its scene: the tuned gains assume an unlimited current, and a newcomer takes it for what a
/// cube can do.
fn current_note(scene: &Scene, peak_a: f64) -> Option<String> {
    (scene.truth.params.i_max.is_none() && peak_a > UNLIMITED_CURRENT_NOTE_A).then(|| {
        format!(
            "{}: the motors drew up to {} A; the scene sets no driver current limit (params.i_max), \
             and real drivers give some 5 to 20 A (scenes/paper-balance-10a.ron runs through 10 A)",
            scene.source(),
            crate::format::num(peak_a)
        )
    })
}

/// The Rerun recorder a request asks for, with the ghosts it draws.
fn recorder(
    scene: &Scene,
    request: &RunRequest,
    spec: &crate::control::ControllerSpec,
    rig: &crate::sim::Rig,
) -> Result<Option<RerunRecorder>, Error> {
    (request.recording.as_ref())
        .map(|r| rerun_recorder(scene, r, spec.kind(), rig))
        .transpose()
}

/// The recorder of a run of `scene` on `rig` under `controller`, with the layout every run
/// has: the cube, its wheels, the controller's internals and the disturbances, the estimate
/// and a ghost where there are.
pub fn rerun_recorder(
    scene: &Scene,
    r: &RecordingRequest,
    controller: ControllerKind,
    rig: &crate::sim::Rig,
) -> Result<RerunRecorder, Error> {
    let mut ghosts = match r.ghost {
        Some(g) => vec![Ghost {
            kind: Some(g),
            source: GhostSource::Stepped(0),
        }],
        None => vec![],
    };
    if scene.spec.sensors.is_some() {
        ghosts.push(Ghost::estimate());
    }
    let options = RecorderOptions {
        log_every: r.log_every,
        realtime: r.realtime,
        with_controller: controller != ControllerKind::OpenLoop,
        measured: !scene.spec.sensor.is_ideal() || scene.spec.sensors.is_some(),
        disturbances: rig.disturbances.events.clone(),
        floating: scene.spec.support.is_floating(),
        raw: scene.spec.sensors.is_some(),
        released_at_s: (scene.spec.initial.held_s > 0.0).then_some(scene.spec.initial.held_s),
        channels: rig.controller.channels(),
        properties: properties(scene, rig, controller),
    };
    RerunRecorder::new(
        &scene.truth,
        scene.spec.reference,
        options,
        Some(FileRequest {
            path: &r.save,
            naming: r.naming,
        }),
        &r.live,
        ghosts,
    )
    .map_err(Error::create_output(&r.save))
}

/// A run's recording properties: its scene, the fields set on the command line (`--set`), its
/// plant and controller.
fn properties(
    scene: &Scene,
    rig: &crate::sim::Rig,
    controller: ControllerKind,
) -> Vec<(String, String)> {
    let set: Vec<String> = scene
        .set()
        .iter()
        .map(|(p, v)| format!("{p} = {v}"))
        .collect();
    let controller = match &rig.link {
        Some(_) => rig.controller.name().to_string(),
        None => controller.name().to_string(),
    };
    vec![
        ("scene".into(), scene.source().to_string()),
        (
            "set".into(),
            if set.is_empty() {
                "nothing".into()
            } else {
                set.join("; ")
            },
        ),
        ("plant".into(), rig.plant.kind().name().into()),
        ("controller".into(), controller),
    ]
}

/// The summary as `--json` prints it: one object, SI units and degrees as named.
#[derive(Debug, serde::Serialize)]
pub struct JsonSummary<'a> {
    /// Where the scene came from.
    pub scene: &'a str,
    /// The plant that ran.
    pub plant: &'static str,
    /// What computed the command: the simulator's controller by kind, or the process, the
    /// emulated board or the board that ran (see [`crate::link::Remote::label`]).
    pub controller: &'a str,
    /// "completed", "fell", "at_rest" or "non_finite".
    pub ending: &'static str,
    /// The scene's fields set from the command line (`--set`): (path, value as typed).
    pub set: &'a [(String, String)],
    /// When a held start was let go (`initial.held_s`), s; null for a free start.
    pub released_at_s: Option<f64>,
    /// Whether the scene's goal was met, and the rule (`goal`, with why it failed).
    pub success: bool,
    /// The goal, as written.
    pub goal: &'a str,
    /// When the cube fell, s; null if it did not.
    pub fell_at_s: Option<f64>,
    /// Where it went non-finite: time, step and what.
    pub non_finite: Option<(f64, u64, String)>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Tilt at the end, deg.
    pub final_tilt_deg: f64,
    /// Largest tilt, deg.
    pub peak_tilt_deg: f64,
    /// "corner" or "edge A" (B, C): what the controller balances.
    pub balance: String,
    /// Distance from that balance (tilt for the corner, |theta| for an edge), deg.
    pub final_balance_error_deg: f64,
    /// Largest distance from the balance, deg.
    pub peak_balance_error_deg: f64,
    /// Position of the corner O at the end (world, m): zero off the floor.
    pub final_position_m: [f64; 3],
    /// On the floor: the first new contact after the start (t in s), and the body's rate then,
    /// rad/s (none if the cube kept its first contacts).
    pub landing_at_s: Option<f64>,
    /// The body's rate at that contact, rad/s.
    pub landing_rate_rad_s: Option<f64>,
    /// The body's rate when it first lay on a face after a start on its corner or an edge,
    /// rad/s.
    pub face_landing_rate_rad_s: Option<f64>,
    /// On the floor: what the cube stands on at the end (corner, edge, face, nothing).
    pub support_end: Option<&'static str>,
    /// On the floor: the centre of mass's position over the floor at the end (x, y in W), m.
    pub floor_xy_m: Option<[f64; 2]>,
    /// On the floor: the centre's path length over the floor, m.
    pub distance_m: Option<f64>,
    /// A walk: the steps done (each the cube still on a new face).
    pub steps_done: Option<usize>,
    /// A walk: when each step was done, s.
    pub step_times_s: Option<Vec<f64>>,
    /// When a supervisory controller (the jump-up) entered each stage: (t in s, stage).
    pub stages: Vec<(f64, &'static str)>,
    /// With real sensing (`sensors`): RMS and peak angle between the true and the estimated
    /// vertical, deg; null with the ideal state.
    pub estimation_rms_deg: Option<f64>,
    /// Peak estimation angle, deg.
    pub estimation_peak_deg: Option<f64>,
    /// RMS distance from the balance (tilt on the corner) from min(1 s, half the run) on, deg;
    /// null with the ideal state.
    pub balance_rms_tilt_deg: Option<f64>,
    /// Largest wheel speed, rad/s.
    pub peak_wheel_speed_rad_s: f64,
    /// Largest |applied volts|, V.
    pub peak_volts: f64,
    /// Largest |E - E0 - W_motor - W_external|, J (null if non-finite).
    pub energy_residual_j: f64,
    /// Each disturbance and how the cube came through it.
    pub disturbances: &'a [DisturbanceOutcome],
    /// The CSV written, if any.
    pub csv: Option<String>,
    /// The Rerun recording written, if any.
    pub recording: Option<String>,
    /// The controller's signals (a law's telemetry, a peer's channels): each one's last value,
    /// extremes and NaN count.
    pub signals: &'a [SignalSummary],
    /// What the link to a controller outside the simulator counted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<crate::link::LinkStats>,
}

impl RunReport {
    /// The report as one JSON object; `controller` names what computed the command.
    pub fn to_json(
        &self,
        scene: &Scene,
        plant: PlantKind,
        controller: &str,
        csv: Option<&std::path::Path>,
    ) -> String {
        let s = &self.summary;
        let outcome = s.outcome.as_ref();
        let ending = outcome.map(|o| o.ending).unwrap_or(Ending::Completed);
        let last = s.last.or(outcome.map(|o| o.final_state));
        let on_floor = scene.spec.support.is_floating();
        let walk = s.balance == Balance::Floor;
        let json = JsonSummary {
            scene: &scene.source,
            plant: plant.name(),
            controller,
            ending: ending.name(),
            set: scene.set(),
            released_at_s: (scene.spec.initial.held_s > 0.0).then_some(scene.spec.initial.held_s),
            success: self.verdict.success,
            goal: &self.verdict.reason,
            fell_at_s: match ending {
                Ending::Fell { t } => Some(t),
                _ => None,
            },
            non_finite: match ending {
                Ending::NonFinite { t, step, culprit } => Some((t, step, culprit.to_string())),
                _ => None,
            },
            duration_s: last.map(|l| l.t).unwrap_or(0.0),
            final_tilt_deg: last.map(|l| frames::to_deg(l.tilt())).unwrap_or(f64::NAN),
            peak_tilt_deg: frames::to_deg(s.max_tilt),
            balance: match s.balance {
                Balance::Corner => "corner".into(),
                Balance::Edge(w) => format!("edge {}", w.name()),
                Balance::Face(w) => format!("face {}", w.name()),
                Balance::Floor => "floor".into(),
            },
            final_balance_error_deg: frames::to_deg(s.last_balance_error),
            peak_balance_error_deg: frames::to_deg(s.max_balance_error),
            final_position_m: last.map(|l| l.position.into()).unwrap_or_default(),
            landing_at_s: s.landing.map(|l| l.0),
            landing_rate_rad_s: s.landing.map(|l| l.1),
            face_landing_rate_rad_s: s.face_landing.map(|l| l.1),
            support_end: s
                .contacts
                .filter(|c| c.0 > 0 || c.1 > 0)
                .map(|c| crate::record::summary::support_of(c.1)),
            floor_xy_m: on_floor.then_some(s.track.last_xy),
            distance_m: on_floor.then_some(s.track.distance_m),
            steps_done: walk.then_some(s.track.steps_at_s.len()),
            step_times_s: walk.then(|| s.track.steps_at_s.clone()),
            stages: s.phases.iter().map(|(t, p)| (*t, p.name())).collect(),
            estimation_rms_deg: s.estimation().map(|e| frames::to_deg(e.0)),
            estimation_peak_deg: s.estimation().map(|e| frames::to_deg(e.1)),
            balance_rms_tilt_deg: s.estimation().and(s.balance_rms()).map(frames::to_deg),
            peak_wheel_speed_rad_s: s.max_wheel_speed,
            peak_volts: s.max_volts,
            energy_residual_j: s.max_energy_residual,
            disturbances: &self.disturbances,
            csv: csv.map(|p| p.display().to_string()),
            recording: self.recording.as_ref().map(|p| p.display().to_string()),
            signals: self.signals.summaries(),
            link: self.link,
        };
        serde_json::to_string_pretty(&json).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// A file name stamp of the current UTC time, `YYYYMMDDTHHMMSSZ`.
pub fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}
