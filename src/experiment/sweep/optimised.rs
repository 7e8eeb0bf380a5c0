//! The optimised capture limit of a limit sweep's push directions (`cubli limit`): the push
//! and the directions a sweep searches, the settings checked against its scene, the estimate,
//! and the search of every direction into one report. The search itself (`experiment::limit`)
//! knows scenes only; this is where sweeps meet it.

use rayon::prelude::*;

use super::{Sweep, Trial};
use crate::experiment::capture::{Capture, Form};
use crate::experiment::limit::{
    DirectionLimit, LimitReport, LimitSettings, Search, basis, push_index,
};

/// Cost of one step of a case (the exact plant and the LQR), s, on the reference machine.
const CASE_STEP_SECONDS: f64 = 0.8e-6;
/// Share of the most plant runs a witness may take that it takes (measured: the shipped 24 V
/// search took 110 000 to 200 000 runs a direction, about 9 witnesses each).
const RUNS_SHARE: f64 = 0.25;

/// Why `settings` cannot run on the push of `sweep` as asked, as (flag, rule): a piece must be a
/// whole number of the scene's steps (what runs is what the report records) and the pieces
/// must end within the scene.
pub fn check_settings(
    sweep: &Sweep,
    axes: &PushAxes,
    settings: &LimitSettings,
) -> Result<(), (String, String)> {
    let spec = sweep.base.spec();
    let num = crate::format::num;
    let steps = settings.piece_s / spec.dt;
    let whole = steps.round();
    if !(whole >= 1.0 && (steps - whole).abs() <= 1e-9 * whole) {
        let below = (whole.min(steps.floor())).max(1.0);
        return Err((
            "--piece-ms".into(),
            format!(
                "a piece must be a whole number of the scene's steps (dt = {} ms), got {} ms; \
                 {} ms or {} ms are",
                num(spec.dt * 1e3),
                num(settings.piece_s * 1e3),
                num(below * spec.dt * 1e3),
                num((below + 1.0) * spec.dt * 1e3)
            ),
        ));
    }
    let start = spec.disturbances.get(axes.push).map_or(0.0, |d| d.start());
    let after = spec.duration - start;
    let pieces = settings.pieces as f64 * whole * spec.dt;
    if pieces > after + 1e-9 {
        return Err((
            "--pieces".into(),
            format!(
                "{} pieces of {} ms take {} s, past the end of the scene ({} s after the push's start)",
                settings.pieces,
                num(settings.piece_s * 1e3),
                num(pieces),
                num(after)
            ),
        ));
    }
    Ok(())
}

/// What searching `directions` directions of `axes` with `settings` is estimated to cost on
/// `cores` cores: per direction, the witnesses a search tries (the bracket and one per halving
/// of its last 10 % down to the tolerance, or to the spacing of the numbers there), each
/// L-BFGS from every start with its gradients' runs, at [`RUNS_SHARE`] of the most.
pub fn work(
    sweep: &Sweep,
    axes: &PushAxes,
    settings: &LimitSettings,
    directions: usize,
    cores: usize,
) -> crate::experiment::budget::Work {
    let spec = sweep.base.spec();
    let azimuth = axes.directions.first().map_or(0.0, |d| d.0);
    let f0 = Capture::new(&sweep.base.truth, crate::model::frames::to_rad(azimuth))
        .limit(axes.duration_s, Form::ZeroYaw)
        .max(1.0);
    let halvings = (0.1 * f0 / settings.tolerance_n)
        .log2()
        .ceil()
        .clamp(0.0, 64.0);
    let witnesses = 4.0 + halvings;
    let calls = (settings.starts + 2) as f64 * 4.0 * settings.iterations as f64;
    let runs = witnesses * RUNS_SHARE * calls * (1.0 + 3.0 * settings.pieces as f64);
    let steps = (settings.follow_s / spec.dt).max(1.0);
    let per_direction = runs * steps * CASE_STEP_SECONDS;
    let parallel = directions.min(cores).max(1) as f64;
    crate::experiment::budget::Work::seconds_of(
        &format!(
            "{directions} directions of about {} plant runs each on {} cores",
            crate::format::num(runs.round()),
            parallel
        ),
        per_direction * directions as f64 / parallel,
    )
    .advising(
        "Search fewer --directions, fewer --pieces, --starts or --iterations, a larger --tolerance",
    )
}
/// The push a limit sweep searches: its disturbance index, the azimuth axis, the directions.
pub struct PushAxes {
    /// The disturbance index of the push.
    pub push: usize,
    /// The azimuth axis's values, degrees, with a trial of each.
    pub directions: Vec<(f64, Trial)>,
    /// Push duration, s.
    pub duration_s: f64,
}
/// The push of `sweep`, or why it is not a limit sweep over one push's azimuth (as (field,
/// rule)).
pub fn push_axes(sweep: &Sweep) -> Result<PushAxes, (String, String)> {
    use crate::sim::DisturbanceSpec;
    let refuse = |field: &str, rule: &str| Err((field.to_string(), rule.to_string()));
    let Some(limit) = &sweep.spec.limit else {
        return refuse(
            "limit",
            "the capture limit needs a limit sweep over a push's magnitude",
        );
    };
    let Some(index) = push_index(&limit.path) else {
        return refuse("limit.path", "must be disturbances[K].force.magnitude");
    };
    let azimuth = format!("disturbances[{index}].force.azimuth_deg");
    let axes = &sweep.spec.axes;
    if axes.len() != 1 || axes[0].path != azimuth {
        return refuse("axes", &format!("must be one axis, over `{azimuth}`"));
    }
    let duration_s = match sweep.base.spec().disturbances.get(index) {
        Some(DisturbanceSpec::Push { duration, .. }) => *duration,
        _ => {
            return refuse(
                "limit.path",
                &format!("disturbances[{index}] is not a push"),
            );
        }
    };
    let first = sweep.design().controllers()[0];
    let directions = (0..sweep.trials())
        .map(|k| sweep.trial(k))
        .filter(|t| t.controller == first && t.sample == 0)
        .filter_map(|t| Some((t.values[0].number()?, t)))
        .collect();
    Ok(PushAxes {
        push: index,
        directions,
        duration_s,
    })
}

/// What a limit search tells as it goes.
#[derive(Clone, Copy)]
pub struct Progress<'a> {
    /// Hears of each direction as it ends.
    pub direction: &'a (dyn Fn(&DirectionLimit) + Sync),
    /// Hears of each push tried: (azimuth deg, push N, whether a witness was found).
    pub tried: Option<&'a (dyn Fn(f64, f64, bool) + Sync)>,
}
impl LimitReport {
    /// Searches every direction of `axes` (those in `only`, when given) that `kept` (found
    /// before, by the same search) does not hold, in parallel; the report holds both, in the
    /// sweep's order.
    pub fn of(
        sweep: &Sweep,
        axes: &PushAxes,
        settings: LimitSettings,
        only: Option<&[f64]>,
        kept: &[DirectionLimit],
        progress: Progress<'_>,
    ) -> Result<Self, String> {
        let same = |a: f64, b: f64| (a - b).abs() < 1e-9;
        let chosen: Vec<_> = axes
            .directions
            .iter()
            .filter(|(az, _)| only.is_none_or(|o| o.iter().any(|x| same(*x, *az))))
            .filter(|(az, _)| !kept.iter().any(|k| same(k.azimuth_deg, *az)))
            .collect();
        let found = chosen
            .par_iter()
            .map(|(az, trial)| {
                let scene_at = |f: f64| sweep.scene_with(trial, Some(f));
                let limit = Search {
                    scene_at: &scene_at,
                    settings,
                    azimuth_deg: *az,
                    duration_s: axes.duration_s,
                    push: axes.push,
                    tried: progress.tried,
                }
                .run()?;
                (progress.direction)(&limit);
                Ok(limit)
            })
            .collect::<Result<Vec<_>, String>>()?;
        let mut report = Self::empty(sweep, axes, settings);
        report.directions = kept.iter().chain(&found).cloned().collect();
        report.sort(axes);
        Ok(report)
    }

    /// The directions in the order of the sweep's azimuth axis.
    pub fn sort(&mut self, axes: &PushAxes) {
        let place = |az: f64| {
            axes.directions
                .iter()
                .position(|(a, _)| (a - az).abs() < 1e-9)
                .unwrap_or(usize::MAX)
        };
        self.directions.sort_by_key(|d| place(d.azimuth_deg));
    }

    /// The report of `sweep` with no direction yet.
    pub fn empty(sweep: &Sweep, axes: &PushAxes, settings: LimitSettings) -> Self {
        Self {
            sweep: sweep.name.clone(),
            path: sweep
                .spec
                .limit
                .as_ref()
                .map(|l| l.path.clone())
                .unwrap_or_default(),
            duration_s: axes.duration_s,
            settings,
            basis: basis(&sweep.base, axes.push),
            directions: Vec::new(),
        }
    }
}
