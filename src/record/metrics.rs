//! Performance measures of a run, computed from its records: settling, overshoot,
//! steady-state error, integral errors, wheel speeds, voltage use and energy.

use nalgebra::Vector3;

use crate::control::Reference;
use crate::control::reference::wrap_angle;
use crate::model::{Model, frames};
use crate::sim::StepRecord;

/// Band of the settling time, as a fraction of the initial error.
pub const SETTLING_BAND: f64 = 0.02;
/// Fraction of the run at its end over which the steady-state error is averaged.
pub const STEADY_FRACTION: f64 = 0.1;

/// Measures of one error signal (an attitude angle, or the tilt).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisMetrics {
    /// Initial error, deg.
    pub initial_deg: f64,
    /// First time after which the error stays within 2 % of the initial error, s; `None` if it
    /// never settles (or the reference moves, where a step response is not defined).
    pub settling: Option<f64>,
    /// Largest excursion past the reference against the initial error, % of the initial error.
    pub overshoot_pct: Option<f64>,
    /// Mean absolute error over the last 10 % of the run, deg.
    pub steady_state_deg: f64,
    /// Integral of the absolute error, deg s.
    pub iae: f64,
    /// Integral of time times the absolute error, deg s^2.
    pub itae: f64,
    /// Root-mean-square error, deg.
    pub rms_deg: f64,
}

/// Measures of a whole run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMetrics {
    /// alpha, beta, gamma, then the tilt (whose reference is upright only for a constant
    /// upright reference; otherwise the tilt of the reference is subtracted).
    pub axes: [AxisMetrics; 4],
    /// Largest |Omega_j|, rad/s.
    pub peak_wheel_speed: f64,
    /// Largest |Omega_j| at the end, rad/s.
    pub final_wheel_speed: f64,
    /// Largest |v_j| applied, V.
    pub peak_volts: f64,
    /// Time with at least one motor at the supply limit, s.
    pub time_at_limit: f64,
    /// Largest |i_j|, A.
    pub peak_current: f64,
    /// Electrical energy drawn from the supply, integral of sum v_j i_j, J.
    pub energy: f64,
    /// Time of floor contact, s.
    pub fell_at: Option<f64>,
    /// Simulated time, s.
    pub duration: f64,
    /// True for a constant reference, where step-response measures apply.
    pub step_response: bool,
}

impl RunMetrics {
    /// The latest settling time of alpha, beta and gamma, s (`None` if any does not settle).
    pub fn settling_all(&self) -> Option<f64> {
        if !self.step_response {
            return None;
        }
        self.axes[..3].iter().try_fold(0.0f64, |acc, a| {
            if a.initial_deg.abs() < 1e-9 {
                Some(acc)
            } else {
                a.settling.map(|s| acc.max(s))
            }
        })
    }

    /// The largest overshoot of alpha, beta and gamma, % (`None` without a step response).
    pub fn overshoot_all(&self) -> Option<f64> {
        self.axes[..3]
            .iter()
            .filter_map(|a| a.overshoot_pct)
            .reduce(f64::max)
    }

    /// Sum of the ITAE of alpha, beta and gamma, deg s^2.
    pub fn itae_sum(&self) -> f64 {
        self.axes[..3].iter().map(|a| a.itae).sum()
    }
}

/// Computes the measures of a run from its records (the last record is the final state).
pub fn measure(
    model: &Model,
    reference: &Reference,
    records: &[StepRecord],
    fell_at: Option<f64>,
) -> RunMetrics {
    let mut m = RunMetrics {
        fell_at,
        ..RunMetrics::default()
    };
    let Some(last) = records.last() else {
        return m;
    };
    let dt = if records.len() > 1 {
        records[1].state.t - records[0].state.t
    } else {
        0.0
    };
    m.duration = last.state.t;
    let constant = reference.is_constant();
    m.step_response = constant;
    let errors: Vec<[f64; 4]> = records
        .iter()
        .map(|r| {
            let e: Vector3<f64> = (reference.at(r.state.t) - r.state.angles()).map(wrap_angle);
            let tilt_ref = {
                let q = frames::quat_from_angles(&reference.at(r.state.t));
                frames::tilt(&q)
            };
            let tilt_err = tilt_ref - r.state.tilt();
            [e.x, e.y, e.z, tilt_err].map(frames::to_deg)
        })
        .collect();
    for k in 0..4 {
        m.axes[k] = axis_metrics(&errors, records, k, dt, constant);
    }
    let v_max = model.params.v_max;
    for (i, r) in records.iter().enumerate() {
        m.peak_wheel_speed = m.peak_wheel_speed.max(r.state.wheel_speed.amax());
        // The last record is the final state: no step is taken from it.
        if i + 1 < records.len() {
            m.peak_volts = m.peak_volts.max(r.motor.volts.amax());
            m.peak_current = m.peak_current.max(r.motor.current.amax());
            if r.motor.volts.amax() >= v_max * (1.0 - 1e-12) {
                m.time_at_limit += dt;
            }
            m.energy += r.motor.volts.dot(&r.motor.current) * dt;
        }
    }
    m.final_wheel_speed = last.state.wheel_speed.amax();
    m
}

fn axis_metrics(
    errors: &[[f64; 4]],
    records: &[StepRecord],
    k: usize,
    dt: f64,
    constant: bool,
) -> AxisMetrics {
    let e0 = errors[0][k];
    let mut a = AxisMetrics {
        initial_deg: e0,
        ..AxisMetrics::default()
    };
    let n = errors.len();
    let mut sq = 0.0;
    for (e, r) in errors.iter().zip(records) {
        let x = e[k].abs();
        a.iae += x * dt;
        a.itae += r.state.t * x * dt;
        sq += x * x;
    }
    a.rms_deg = (sq / n as f64).sqrt();
    let tail = ((n as f64 * STEADY_FRACTION).ceil() as usize).clamp(1, n);
    a.steady_state_deg = errors[n - tail..].iter().map(|e| e[k].abs()).sum::<f64>() / tail as f64;
    if constant && e0.abs() > 1e-9 {
        let band = SETTLING_BAND * e0.abs();
        let last_out = errors.iter().rposition(|e| e[k].abs() > band);
        a.settling = match last_out {
            None => Some(0.0),
            Some(i) if i + 1 < n => Some(records[i + 1].state.t),
            Some(_) => None,
        };
        let past = errors
            .iter()
            .map(|e| -e[k] * e0.signum())
            .fold(0.0f64, f64::max);
        a.overshoot_pct = Some(100.0 * past / e0.abs());
    }
    a
}
