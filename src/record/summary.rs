//! A short account of a run: final attitude, largest tilt, floor contact.

use std::fmt;

use crate::format::fixed;
use crate::model::{Balance, CubeState, Model, frames};
use crate::sim::{Ending, Observer, Outcome, StepRecord};

/// Running extremes of a run.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// What the run balances (the summary reports the distance from it).
    pub balance: Balance,
    /// Largest distance from the balance, rad ([`Balance::error`]), and the last.
    pub max_balance_error: f64,
    /// Last distance from the balance, rad.
    pub last_balance_error: f64,
    /// Largest tilt, rad, and when, s.
    pub max_tilt: f64,
    /// When the largest tilt was, s.
    pub max_tilt_at: f64,
    /// Largest wheel speed magnitude, rad/s.
    pub max_wheel_speed: f64,
    /// Largest |applied volts|, V.
    pub max_volts: f64,
    /// Largest motor current magnitude, A.
    pub max_current: f64,
    /// The first state recorded.
    pub initial: Option<CubeState>,
    /// Energy of the first state, J.
    pub initial_energy: f64,
    /// Vertical angular momentum of the first state, N m s.
    pub initial_momentum: f64,
    /// Largest |E - E0 - W|, J, W the work of the motors and of the external disturbances.
    pub max_energy_residual: f64,
    /// Largest |Lz - Lz0|, N m s.
    pub max_momentum_drift: f64,
    /// Fall or non-finite ending, if any.
    pub outcome: Option<Outcome>,
    /// The last state recorded (the last finite one if the run went non-finite).
    pub last: Option<CubeState>,
    /// When a supervisory controller entered each stage: (t in s, stage).
    pub phases: Vec<(f64, crate::control::Phase)>,
    /// With real sensing: the estimate's tilt error (the angle between the true and the
    /// estimated vertical, rad) summed in square and its peak.
    pub sensing: bool,
    /// Squared estimation errors summed, rad^2.
    pub estimation_sq: f64,
    /// Largest estimation error, rad.
    pub estimation_peak: f64,
    /// Balance tilt (rad) summed in square from `balance_from` (s) on, and the count.
    pub balance_from: f64,
    /// Squared balance tilts summed, rad^2.
    pub balance_sq: f64,
    /// Records summed in `balance_sq`.
    pub balance_n: u64,
    /// Records seen.
    pub records: u64,
    /// Floor contacts of the first record, and of the last: 1 on a corner, 2 on an edge, 3
    /// or 4 on a face (none off the floor).
    pub contacts: Option<(usize, usize)>,
    /// The first record with more floor contacts than the start: (t in s, |w| in rad/s).
    pub landing: Option<(f64, f64)>,
    /// The first record lying on a face (three contacts or more) after a start on fewer.
    pub face_landing: Option<(f64, f64)>,
    /// The centre's way over the floor and a walk's steps.
    pub track: super::track::Track,
}

/// What the cube stands on with `contacts` floor contacts.
pub fn support_of(contacts: usize) -> &'static str {
    match contacts {
        0 => "nothing",
        1 => "corner",
        2 => "edge",
        _ => "face",
    }
}

/// The larger of two numbers, NaN if either is: a drift that became NaN must not read as 0.
pub fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// A drift in scientific notation, or "non-finite".
fn drift(v: f64, unit: &str) -> String {
    if v.is_finite() {
        format!("{v:.3e} {unit}")
    } else {
        format!("non-finite ({v})")
    }
}

impl Observer for Summary {
    fn observe(&mut self, model: &Model, r: &StepRecord) -> std::io::Result<()> {
        let s = &r.state;
        let energy = s.energy(model);
        let momentum = s.vertical_momentum(model);
        if self.initial.is_none() {
            self.initial = Some(*s);
            self.initial_energy = energy;
            self.initial_momentum = momentum;
        }
        let off = self.balance.error(model, s);
        self.max_balance_error = max_or_nan(self.max_balance_error, off);
        self.last_balance_error = off;
        let tilt = s.tilt();
        if tilt > self.max_tilt {
            self.max_tilt = tilt;
            self.max_tilt_at = s.t;
        }
        self.max_wheel_speed = self.max_wheel_speed.max(s.wheel_speed.amax());
        self.max_volts = self.max_volts.max(r.motor.volts.amax());
        self.max_current = self.max_current.max(r.motor.current.amax());
        let residual = (energy - self.initial_energy - r.motor_work - r.external.work).abs();
        self.max_energy_residual = max_or_nan(self.max_energy_residual, residual);
        self.max_momentum_drift = max_or_nan(
            self.max_momentum_drift,
            (momentum - self.initial_momentum).abs(),
        );
        self.last = Some(*s);
        self.records += 1;
        let first = self.contacts.map_or(r.contact_count, |c| c.0);
        self.contacts = Some((first, r.contact_count));
        if self.landing.is_none() && first > 0 && r.contact_count > first {
            self.landing = Some((s.t, s.omega.norm()));
        }
        self.track.observe(model, s);
        if self.face_landing.is_none() && (1..3).contains(&first) && r.contact_count >= 3 {
            self.face_landing = Some((s.t, s.omega.norm()));
        }
        if self.sensing {
            let z = nalgebra::Vector3::z();
            let up = s.q.inverse_transform_vector(&z);
            let seen = r.measured.q.inverse_transform_vector(&z);
            let e = up.angle(&seen);
            self.estimation_sq += e * e;
            self.estimation_peak = max_or_nan(self.estimation_peak, e);
        }
        if s.t >= self.balance_from - 1e-9 {
            self.balance_sq += off * off;
            self.balance_n += 1;
        }
        if let Some(p) = r.phase
            && self.phases.last().map(|l| l.1) != Some(p)
        {
            self.phases.push((s.t, p));
        }
        Ok(())
    }

    fn finish(&mut self, _model: &Model, outcome: &Outcome) -> std::io::Result<()> {
        self.outcome = Some(*outcome);
        Ok(())
    }
}

impl Summary {
    /// RMS and peak tilt error of the estimate, rad (None without real sensing).
    pub fn estimation(&self) -> Option<(f64, f64)> {
        (self.sensing && self.records > 0).then(|| {
            (
                (self.estimation_sq / self.records as f64).sqrt(),
                self.estimation_peak,
            )
        })
    }

    /// RMS distance from the balance from `balance_from` on, rad.
    pub fn balance_rms(&self) -> Option<f64> {
        (self.balance_n > 0).then(|| (self.balance_sq / self.balance_n as f64).sqrt())
    }
}

impl Summary {
    /// The lines of a run on the floor: its landing, where the corner O ended.
    fn floor_lines(&self, f: &mut fmt::Formatter<'_>, s: &CubeState) -> fmt::Result {
        if let (Some((t, rate)), Some((_, end))) = (self.landing, self.contacts) {
            writeln!(
                f,
                "landing:        first new contact at t = {t:.4} s, the body at {rate:.3} rad/s; on \
                 its {} at the end",
                support_of(end)
            )?;
        }
        if let Some((t, rate)) = self.face_landing {
            writeln!(
                f,
                "on a face:      from t = {t:.4} s, the body at {rate:.3} rad/s when it lay down"
            )?;
        }
        if s.position != nalgebra::Vector3::zeros() {
            writeln!(
                f,
                "corner O:       at ({:.2}, {:.2}, {:.2}) mm",
                1e3 * s.position.x,
                1e3 * s.position.y,
                1e3 * s.position.z
            )?;
            let t = &self.track;
            writeln!(
                f,
                "centre:         over the floor at ({:.2}, {:.2}) mm, {:.2} mm from its start, \
                 {:.2} mm travelled",
                1e3 * t.last_xy[0],
                1e3 * t.last_xy[1],
                1e3 * t.displacement_m(),
                1e3 * t.distance_m
            )?;
        }
        if self.balance == Balance::Floor {
            let times: Vec<String> = self
                .track
                .steps_at_s
                .iter()
                .map(|t| format!("{t:.3}"))
                .collect();
            writeln!(
                f,
                "walk:           {} steps, each done at t = {} s",
                times.len(),
                if times.is_empty() {
                    "-".to_string()
                } else {
                    times.join(", ")
                }
            )?;
        }
        Ok(())
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(outcome) = &self.outcome else {
            return writeln!(f, "run did not finish");
        };
        let s = match outcome.ending {
            Ending::NonFinite { .. } | Ending::Lost { .. } => {
                self.last.as_ref().unwrap_or(&outcome.final_state)
            }
            _ => &outcome.final_state,
        };
        let a = s.angles().map(frames::to_deg);
        match outcome.ending {
            Ending::Completed => {
                writeln!(f, "completed:      {:.4} s, {} steps", s.t, outcome.steps)?
            }
            Ending::Fell { t } => writeln!(
                f,
                "fell:           the cube fell at t = {t:.4} s (step {}); run stopped",
                outcome.steps
            )?,
            Ending::AtRest { t } => writeln!(
                f,
                "at rest:        since t = {t:.4} s; run stopped at {:.4} s (step {})",
                s.t, outcome.steps
            )?,
            Ending::NonFinite { t, step, culprit } => writeln!(
                f,
                "stopped:        {culprit} became non-finite at t = {t:.6} s (step {step}); \
                 the values below are of the last finite state, t = {:.6} s",
                s.t
            )?,
            Ending::Lost { t, step } => writeln!(
                f,
                "stopped:        the controller gave no command at t = {t:.6} s (step {step}); \
                 the values below are of the last recorded state, t = {:.6} s",
                s.t
            )?,
        }
        writeln!(
            f,
            "final attitude: alpha {:.4} deg, beta {:.4} deg, gamma {:.4} deg; tilt {:.4} deg",
            a.x,
            a.y,
            a.z,
            frames::to_deg(s.tilt())
        )?;
        writeln!(
            f,
            "max tilt:       {:.4} deg at t = {:.4} s",
            frames::to_deg(self.max_tilt),
            self.max_tilt_at
        )?;
        if let Some((rms, peak)) = self.estimation() {
            writeln!(
                f,
                "estimation:     tilt error RMS {:.4} deg, peak {:.4} deg; balance RMS {:.4} deg from {:.2} s",
                frames::to_deg(rms),
                frames::to_deg(peak),
                frames::to_deg(self.balance_rms().unwrap_or(f64::NAN)),
                self.balance_from
            )?;
        }
        // A walk's steps stand for its many stages (the JSON keeps them).
        if self.balance != Balance::Floor {
            for (t, p) in &self.phases {
                writeln!(f, "stage:          t = {t:.3} s {p}")?;
            }
        }
        if let Balance::Edge(w) = self.balance {
            writeln!(
                f,
                "edge {}:         angle from the edge balance: final {:.4} deg, largest {:.4} deg",
                w.name(),
                frames::to_deg(self.last_balance_error),
                frames::to_deg(self.max_balance_error)
            )?;
        }
        self.floor_lines(f, s)?;
        writeln!(
            f,
            "wheels:         final ({}, {}, {}) rad/s, peak |Omega| {} rad/s; peak |v| {} V",
            fixed(s.wheel_speed.x, 2),
            fixed(s.wheel_speed.y, 2),
            fixed(s.wheel_speed.z, 2),
            fixed(self.max_wheel_speed, 2),
            fixed(self.max_volts, 2)
        )?;
        writeln!(
            f,
            "invariants:     max |E - E0 - W| {}, max |Lz - Lz0| {}",
            drift(self.max_energy_residual, "J"),
            drift(self.max_momentum_drift, "N m s")
        )
    }
}
