//! What a search found and writes: a direction's limit, the report of a sweep's directions,
//! the push it searches, the settings' checks and the estimate of the work.

use super::*;

/// The limit of one push direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DirectionLimit {
    /// Push direction, degrees from world x towards world y.
    pub azimuth_deg: f64,
    /// The 1-D reference with the torque kept along the tilt axis, N.
    pub zero_yaw_n: f64,
    /// The 1-D reference with every motor at full voltage against the tilt, N.
    pub yaw_free_n: f64,
    /// The largest push with a witness, N.
    pub optimised_n: f64,
    /// The smallest push tried without one, N.
    pub missed_n: f64,
    /// The witness at `optimised_n`: volts on wheels A, B, C per piece, V (without a current
    /// limit).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_v: Vec<[f64; 3]>,
    /// The witness with a current limit: currents per piece, A, driven as Rm i + Kb Omega
    /// within the supply.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_a: Vec<[f64; 3]>,
    /// Runs of the plant the search took.
    pub evaluations: u64,
}

/// Cost of one step of a case (the exact plant and the LQR), s, on the reference machine.
const CASE_STEP_SECONDS: f64 = 0.8e-6;
/// Share of the most plant runs a witness may take that it takes (measured: the shipped 24 V
/// search took 110 000 to 200 000 runs a direction, about 9 witnesses each).
const RUNS_SHARE: f64 = 0.25;

/// Why `settings` cannot run on the push of `sweep` as asked, as (flag, rule): a piece must be a
/// whole number of the scene's steps (what runs is what the report records) and the pieces
/// must end within the scene.
pub fn check_settings(
    sweep: &crate::experiment::sweep::Sweep,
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
    sweep: &crate::experiment::sweep::Sweep,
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

/// The limits of every direction of a limit sweep over a push's azimuth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LimitReport {
    /// The sweep's file stem.
    pub sweep: String,
    /// The path of the push's magnitude the sweep searches.
    pub path: String,
    /// Push duration, s.
    pub duration_s: f64,
    /// How hard the search tried.
    pub settings: LimitSettings,
    /// What it was computed for (see [`basis`]); a sweep that takes the report as its
    /// `reference` must have the same.
    #[serde(default, skip_serializing_if = "Basis::is_empty")]
    pub basis: Basis,
    /// Per direction, in the sweep's order.
    pub directions: Vec<DirectionLimit>,
}

/// The push a limit sweep searches: its disturbance index, the azimuth axis, the directions.
pub struct PushAxes {
    /// The disturbance index of the push.
    pub push: usize,
    /// The azimuth axis's values, degrees, with a trial of each.
    pub directions: Vec<(f64, crate::experiment::sweep::Trial)>,
    /// Push duration, s.
    pub duration_s: f64,
}

/// The disturbance index K of a path `disturbances[K].force.magnitude`.
pub fn push_index(path: &str) -> Option<usize> {
    path.strip_prefix("disturbances[")
        .and_then(|p| p.strip_suffix("].force.magnitude"))
        .and_then(|k| k.parse::<usize>().ok())
}

/// The push of `sweep`, or why it is not a limit sweep over one push's azimuth (as (field,
/// rule)).
pub fn push_axes(sweep: &crate::experiment::sweep::Sweep) -> Result<PushAxes, (String, String)> {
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
        sweep: &crate::experiment::sweep::Sweep,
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
    pub fn empty(
        sweep: &crate::experiment::sweep::Sweep,
        axes: &PushAxes,
        settings: LimitSettings,
    ) -> Self {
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

    /// Why this report cannot be continued as the search `other` (same sweep and push, same
    /// settings, computed for the same cube and push), if it cannot; a report written before
    /// reports carried their basis is continued on the rest alone, and gets `other`'s.
    pub fn continues_as(&self, other: &LimitReport) -> Result<(), String> {
        if self.path != other.path {
            return Err(format!(
                "it is the limit of `{}`, not `{}`",
                self.path, other.path
            ));
        }
        if self.settings != other.settings {
            return Err(format!(
                "it was searched with other settings ({}), not {}",
                settings_text(&self.settings),
                settings_text(&other.settings)
            ));
        }
        if !self.basis.is_empty() {
            differs(&self.basis, &other.basis)?;
        }
        Ok(())
    }
}

/// The settings as the command line gives them.
fn settings_text(s: &LimitSettings) -> String {
    format!(
        "--pieces {} --piece-ms {} --starts {} --iterations {} --tolerance {} --tail {}",
        s.pieces,
        crate::format::num(s.piece_s * 1e3),
        s.starts,
        s.iterations,
        crate::format::num(s.tolerance_n),
        match s.tail {
            Tail::Lqr => "lqr",
            Tail::Recovery => "recovery",
        }
    )
}

impl LimitReport {
    /// One row per direction: the 1-D references, the optimised limit and the push missed.
    pub fn table(&self) -> crate::record::table::Table {
        use crate::record::table::{Align::Right, Table};
        let mut t = Table::new(
            format!(
                "capture limit of {} ({} s push; {} pieces of {} ms, {} starts)",
                self.sweep,
                crate::format::num(self.duration_s),
                self.settings.pieces,
                crate::format::num(self.settings.piece_s * 1e3),
                self.settings.starts
            ),
            &[
                ("azimuth (deg)", Right),
                ("1-D zero yaw (N)", Right),
                ("1-D yaw free (N)", Right),
                ("optimised (N)", Right),
                ("missed (N)", Right),
                ("runs", Right),
            ],
        );
        for d in &self.directions {
            t.row(vec![
                crate::format::num(d.azimuth_deg),
                format!("{:.2}", d.zero_yaw_n),
                format!("{:.2}", d.yaw_free_n),
                format!("{:.2}", d.optimised_n),
                format!("{:.2}", d.missed_n),
                d.evaluations.to_string(),
            ]);
        }
        t
    }
}
