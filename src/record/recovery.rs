//! How the cube took each disturbance: whether it recovered, how fast, and how far it went.
//!
//! The error is the tilt error: the angle between the cube's diagonal (z_B) in the world and
//! the reference's (deg); yaw does not decide whether the cube stays up, and with a failed
//! motor it may drift freely. The peak of the whole attitude error is reported beside it. On an
//! edge both are the edge angle |theta| from the edge balance.
//! Each disturbance is followed from its start until the next disturbance starts (or the run
//! ends): the peak error and tilt, the peak wheel speed and current, and two recovery times
//! counted from the start: when the error is back, to stay, within 2 % of its peak since the
//! start, and within 0.5 deg. The cube recovered when the run did not end (fall, non-finite)
//! in that window and the error is within 0.5 deg at its end.

use serde::Serialize;

use crate::control::Reference;
use crate::model::{Balance, Model, Wheel, frames, support};
use crate::sim::disturbance::Event;
use crate::sim::{Ending, Observer, Outcome, StepRecord};

/// Band of the recovery time relative to the peak error.
pub const RECOVERY_BAND: f64 = 0.02;
/// Band of the absolute recovery time, deg.
pub const RECOVERY_DEG: f64 = 0.5;

/// One disturbance's account, as `--json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct DisturbanceOutcome {
    /// The kind of disturbance.
    pub kind: &'static str,
    /// What it was, for people.
    pub label: String,
    /// Start, s.
    pub start_s: f64,
    /// End of the disturbance, s (null for one that lasts to the end).
    pub end_s: Option<f64>,
    /// Whether the run was still going when the disturbance started (false after a fall).
    pub reached: bool,
    /// Whether the error came back within its band.
    pub recovered: bool,
    /// From the start until the error stays within 2 % of its peak, s.
    pub recovery_time_s: Option<f64>,
    /// From the start until the error stays within 0.5 deg, s.
    pub recovery_time_0_5deg_s: Option<f64>,
    /// Largest tilt error, deg.
    pub peak_error_deg: f64,
    /// Largest angle of the whole rotation from the reference (yaw included), deg.
    pub peak_attitude_error_deg: f64,
    /// Largest tilt, deg, from the start.
    pub peak_tilt_deg: f64,
    /// Largest wheel speed, rad/s, from the start.
    pub peak_wheel_speed_rad_s: f64,
    /// Largest motor current, A, from the start.
    pub peak_current_a: f64,
}

/// Running figures of one disturbance.
#[derive(Debug, Clone, Default)]
struct Track {
    /// When the next disturbance starts, s.
    until: f64,
    started: bool,
    peak_error: f64,
    peak_attitude_error: f64,
    peak_tilt: f64,
    peak_wheel_speed: f64,
    peak_current: f64,
    /// Whether the last record was outside each band, and when each band was last re-entered.
    outside: [bool; 2],
    back_at: [Option<f64>; 2],
}

/// The observer of the disturbances of a run.
pub struct Recovery {
    events: Vec<Event>,
    reference: Reference,
    /// On an edge the error is the edge angle |theta| (deg) instead of the tilt error.
    edge: Option<(Model, Wheel)>,
    tracks: Vec<Track>,
    ending: Option<Ending>,
    last_t: f64,
}

impl Recovery {
    /// Measures the recovery against `balance` (of `model`) instead of the corner.
    pub fn on(mut self, model: &Model, balance: Balance) -> Self {
        self.edge = match balance {
            Balance::Corner | Balance::Face(_) | Balance::Floor => None,
            Balance::Edge(w) => Some((model.clone(), w)),
        };
        self
    }

    pub fn new(events: &[Event], reference: &Reference) -> Self {
        Self {
            events: events.to_vec(),
            reference: *reference,
            edge: None,
            tracks: events
                .iter()
                .map(|e| Track {
                    until: events
                        .iter()
                        .map(|o| o.start)
                        .filter(|s| *s > e.start + 1e-9)
                        .fold(f64::INFINITY, f64::min),
                    ..Track::default()
                })
                .collect(),
            ending: None,
            last_t: 0.0,
        }
    }

    /// The account of each disturbance, after the run.
    pub fn outcomes(&self) -> Vec<DisturbanceOutcome> {
        let stopped = !matches!(self.ending, Some(Ending::Completed) | None);
        self.events
            .iter()
            .zip(&self.tracks)
            .map(|(e, t)| {
                let early = stopped && self.last_t < t.until;
                let time = |k: usize| {
                    if !t.started || t.outside[k] || early {
                        None
                    } else {
                        Some(t.back_at[k].map(|b| (b - e.start).max(0.0)).unwrap_or(0.0))
                    }
                };
                let within = time(1);
                DisturbanceOutcome {
                    kind: e.kind,
                    label: e.label.clone(),
                    start_s: e.start,
                    end_s: e.end.is_finite().then_some(e.end),
                    reached: t.started,
                    recovered: within.is_some(),
                    recovery_time_s: time(0),
                    recovery_time_0_5deg_s: within,
                    peak_error_deg: t.peak_error,
                    peak_attitude_error_deg: t.peak_attitude_error,
                    peak_tilt_deg: t.peak_tilt,
                    peak_wheel_speed_rad_s: t.peak_wheel_speed,
                    peak_current_a: t.peak_current,
                }
            })
            .collect()
    }
}

impl Observer for Recovery {
    fn observe(&mut self, _model: &Model, r: &StepRecord) -> std::io::Result<()> {
        if self.events.is_empty() {
            return Ok(());
        }
        let s = &r.state;
        let reference = frames::quat_from_angles(&self.reference.at(s.t));
        let z = nalgebra::Vector3::z();
        let (error, attitude_error) = match &self.edge {
            None => (
                frames::to_deg((s.q * z).angle(&(reference * z))),
                frames::to_deg(s.q.angle_to(&reference)),
            ),
            Some((model, w)) => {
                let theta = frames::to_deg(support::edge_angle(model, *w, &s.q).abs());
                (theta, theta)
            }
        };
        let tilt = frames::to_deg(s.tilt());
        let eps = 1e-9;
        for (e, t) in self.events.iter().zip(self.tracks.iter_mut()) {
            if s.t < e.start - eps || s.t >= t.until - eps {
                continue;
            }
            t.started = true;
            t.peak_error = t.peak_error.max(error);
            t.peak_attitude_error = t.peak_attitude_error.max(attitude_error);
            t.peak_tilt = t.peak_tilt.max(tilt);
            t.peak_wheel_speed = t.peak_wheel_speed.max(s.wheel_speed.amax());
            t.peak_current = t.peak_current.max(r.motor.current.amax());
            // The peak only grows at a record outside the band, so comparing with the peak so
            // far finds the last exit from the final band.
            for (k, band) in [RECOVERY_BAND * t.peak_error, RECOVERY_DEG]
                .iter()
                .enumerate()
            {
                let out = error > *band;
                if t.outside[k] && !out {
                    t.back_at[k] = Some(s.t);
                }
                if out {
                    t.back_at[k] = None;
                }
                t.outside[k] = out;
            }
        }
        Ok(())
    }

    fn finish(&mut self, _model: &Model, outcome: &Outcome) -> std::io::Result<()> {
        self.ending = Some(outcome.ending);
        self.last_t = outcome.final_state.t;
        Ok(())
    }
}
