//! One trial: run once, searched for a limit, or run again with its recording and trajectory.

use std::path::Path;

use super::{Sweep, Trial};
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::model::frames;
use crate::record::Summary;
use crate::record::metrics::MetricsObserver;
use crate::record::recovery::Recovery;
use crate::sim::{self, Ending};

/// How a trial went.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOutcome {
    /// How the run ended.
    pub ending: Ending,
    /// Whether the scene's goal was met (the scene field `goal`).
    pub success: bool,
    /// When it fell, s.
    pub fell_at_s: Option<f64>,
    /// Largest tilt, deg.
    pub peak_tilt_deg: f64,
    /// Tilt at the end, deg.
    pub final_tilt_deg: f64,
    /// Whether the last disturbance was recovered from; none without disturbances.
    pub recovered: Option<bool>,
    /// Recovery time (2 % of the peak), s.
    pub recovery_time_s: Option<f64>,
    /// Recovery time (0.5 deg), s.
    pub recovery_time_0_5deg_s: Option<f64>,
    /// Largest wheel speed, rad/s.
    pub peak_wheel_speed_rad_s: f64,
    /// Largest motor current, A.
    pub peak_current_a: f64,
    /// Motor energy used, J.
    pub energy_j: f64,
}

/// Runs one trial; a trial whose scene is invalid, or that panics, fails with its reason.
pub fn run_trial(sweep: &Sweep, trial: &Trial) -> Result<TrialOutcome, String> {
    run_trial_at(sweep, trial, None)
}

/// What a limit search found.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitOutcome {
    /// The largest value survived (`None` if not even `low` is).
    pub limit: Option<f64>,
    /// Whether `high` itself is survived (the limit lies beyond the search).
    pub beyond: bool,
    /// Runs spent.
    pub runs: u64,
}

/// The most runs one limit search takes: `low`, `high`, then one per halving of the interval
/// down to the tolerance (the search also stops when the midpoint no longer moves).
pub fn search_runs(limit: &super::spec::LimitSpec) -> u64 {
    let halvings = ((limit.high - limit.low) / limit.tolerance).log2().ceil();
    2 + if halvings.is_finite() && halvings > 0.0 {
        (halvings as u64).min(1100)
    } else {
        0
    }
}

/// Searches a trial's case for the largest value of the limit's path survived, by bisection.
pub fn run_search(sweep: &Sweep, trial: &Trial) -> Result<LimitOutcome, String> {
    let Some(limit) = &sweep.spec.limit else {
        return Err("the sweep has no limit".into());
    };
    let runs = std::cell::Cell::new(0u64);
    let survives = |v: f64| -> Result<bool, String> {
        runs.set(runs.get() + 1);
        Ok(run_trial_at(sweep, trial, Some(v))?.ending == Ending::Completed)
    };
    if !survives(limit.low)? {
        return Ok(LimitOutcome {
            limit: None,
            beyond: false,
            runs: 1,
        });
    }
    if survives(limit.high)? {
        return Ok(LimitOutcome {
            limit: Some(limit.high),
            beyond: true,
            runs: 2,
        });
    }
    let budget = search_runs(limit);
    let (mut lo, mut hi) = (limit.low, limit.high);
    while hi - lo > limit.tolerance && runs.get() < budget {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if survives(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(LimitOutcome {
        limit: Some(lo),
        beyond: false,
        runs: runs.get(),
    })
}

/// One trial with the limit's path at `limit` (if any).
pub(crate) fn run_trial_at(
    sweep: &Sweep,
    trial: &Trial,
    limit: Option<f64>,
) -> Result<TrialOutcome, String> {
    let scene = sweep.scene_with(trial, limit)?;
    let spec = scene.controller_spec(Some(trial.controller));
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut rig = rig::build(
            &scene,
            &RigRequest {
                plant: sweep.spec.plant,
                controller: Some(spec),
                remote: sweep.remote.clone(),
                ..RigRequest::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let mut summary = Summary {
            balance: scene.balance(),
            ..Summary::default()
        };
        let mut recovery = Recovery::new(&rig.disturbances.events, &scene.spec.reference)
            .on(&scene.model, scene.balance());
        let mut metrics = MetricsObserver::new(
            &scene.truth,
            &scene.spec.reference,
            rig.options.steps,
            rig.options.dt,
        )
        .on(scene.balance());
        let outcome = sim::run(&mut rig, &mut [&mut summary, &mut recovery, &mut metrics])
            .map_err(|e| e.to_string())?;
        if let Some(e) = crate::experiment::lost(&rig, outcome.ending) {
            return Err(e.to_string());
        }
        let m = metrics.metrics(None);
        let first = recovery.outcomes().into_iter().next();
        let last = summary.last.unwrap_or(outcome.final_state);
        let stages: Vec<&str> = summary.phases.iter().map(|p| p.1.name()).collect();
        let verdict = scene.goal(trial.controller).judge(
            outcome.ending,
            crate::sim::goal::final_error_deg(
                &scene.truth,
                scene.balance(),
                &scene.spec.reference,
                &last,
            ),
            &stages,
            summary.track.steps_at_s.len(),
        );
        Ok(TrialOutcome {
            ending: outcome.ending,
            success: verdict.success,
            fell_at_s: match outcome.ending {
                Ending::Fell { t } => Some(t),
                _ => None,
            },
            peak_tilt_deg: frames::to_deg(summary.max_balance_error),
            final_tilt_deg: frames::to_deg(summary.balance.error(&scene.truth, &last)),
            recovered: first.as_ref().map(|d| d.recovered),
            recovery_time_s: first.as_ref().and_then(|d| d.recovery_time_s),
            recovery_time_0_5deg_s: first.as_ref().and_then(|d| d.recovery_time_0_5deg_s),
            peak_wheel_speed_rad_s: summary.max_wheel_speed,
            peak_current_a: m.peak_current,
            energy_j: m.energy,
        })
    }));
    match outcome {
        Ok(result) => result,
        Err(payload) => Err(format!(
            "panicked: {}",
            payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default()
        )),
    }
}

/// Runs a trial again with a recording (`save`) and its trajectory (`csv`), on what ran the
/// sweep (the simulator's controller, or the same process or board): the same seed gives the
/// same run. Both outputs are checked against the sweep's inputs first.
pub fn rerun_trial(
    sweep: &Sweep,
    trial: &Trial,
    save: Option<&Path>,
    csv: Option<&Path>,
) -> Result<crate::experiment::RunReport, Error> {
    use crate::experiment::{RecordingRequest, RunRequest, run_scene};
    let outputs: Vec<(&str, &Path)> = save
        .map(|p| ("--save", p))
        .into_iter()
        .chain(csv.map(|p| ("--csv", p)))
        .collect();
    crate::record::file::check_outputs(&sweep.files, &outputs)?;
    let scene = sweep.scene(trial).map_err(Error::Usage)?;
    let request = RunRequest {
        plant: sweep.spec.plant,
        controller: Some(trial.controller),
        csv: csv.map(Path::to_path_buf),
        recording: save.map(RecordingRequest::file),
        remote: sweep.remote.clone(),
        ..RunRequest::default()
    };
    run_scene(&scene, &request)
}

/// Records a fallen trial again to `dir/trial-N.rrd` and `dir/trial-N.csv`.
pub(crate) fn record_trial(sweep: &Sweep, trial: &Trial, dir: &Path) -> Result<(), String> {
    let save = dir.join(format!("trial-{}.rrd", trial.index));
    let csv = dir.join(format!("trial-{}.csv", trial.index));
    let report = rerun_trial(sweep, trial, Some(&save), Some(&csv)).map_err(|e| e.to_string())?;
    // A trial that went non-finite is recorded up to its last finite state; a lost link
    // recorded nothing of what ran the sweep.
    if let Some(e @ (Error::Link(_) | Error::Lost(_))) = report.non_finite {
        return Err(e.to_string());
    }
    match report.recording_failure {
        Some(why) => Err(why),
        None => Ok(()),
    }
}
