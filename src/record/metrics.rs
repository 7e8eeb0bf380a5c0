//! Performance measures of a run, computed from its records: settling, overshoot,
//! steady-state error, integral errors, wheel speeds, voltage use and energy.

use nalgebra::Vector3;

use crate::control::Reference;
use crate::control::reference::wrap_angle;
use crate::model::{Balance, Model, frames, support};
use crate::sim::{Observer, StepRecord};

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
    /// Tilt at the end, deg.
    pub final_tilt_deg: f64,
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

/// Stride of the prefix-sum checkpoints, so a run keeps at most about this many.
const CHECKPOINTS: u64 = 1024;

/// Running sums of one error signal.
#[derive(Debug, Clone, Copy, Default)]
struct AxisSums {
    e0: f64,
    iae: f64,
    itae: f64,
    sq: f64,
    /// Sum of |e| over every record so far, and over the planned tail.
    total: f64,
    tail: f64,
    /// Largest excursion past the reference, deg.
    past: f64,
    /// Last record outside the settling band, and the time of the record after it.
    last_out: Option<u64>,
    after_last_out: Option<f64>,
}

/// Computes [`RunMetrics`] as a run goes, in memory that does not grow with its length:
/// running sums, extremes and a bounded set of checkpoints.
///
/// The steady-state error averages the last 10 % of the records. For a run that ends when
/// planned this window is exact; for one that ends early (a fall) it starts at the last
/// checkpoint before 10 % from the end, at most 0.1 % of the planned run earlier.
pub struct MetricsObserver {
    m: RunMetrics,
    reference: Reference,
    /// On an edge the error is the edge angle: in the alpha column, its size as the tilt.
    balance: Balance,
    model: Model,
    dt: f64,
    v_max: f64,
    records: u64,
    planned: u64,
    tail_start: u64,
    stride: u64,
    checkpoints: Vec<(u64, [f64; 4])>,
    axes: [AxisSums; 4],
    /// Motor figures of the last record, counted once a later record shows it was a step.
    pending: Option<(f64, f64, bool, f64)>,
    last_t: f64,
}

impl MetricsObserver {
    /// Measures against `balance` instead of the corner.
    pub fn on(mut self, balance: Balance) -> Self {
        self.balance = balance;
        if balance != Balance::Corner {
            self.m.step_response = true;
        }
        self
    }

    /// For a run of `steps` steps of `dt` seconds (`steps + 1` records when it completes).
    pub fn new(model: &Model, reference: &Reference, steps: u64, dt: f64) -> Self {
        let planned = steps + 1;
        let tail = ((planned as f64 * STEADY_FRACTION).ceil() as u64).clamp(1, planned);
        Self {
            m: RunMetrics {
                step_response: reference.is_constant(),
                ..RunMetrics::default()
            },
            reference: *reference,
            balance: Balance::Corner,
            model: model.clone(),
            dt,
            v_max: model.params.v_max,
            records: 0,
            planned,
            tail_start: planned - tail,
            stride: planned.div_ceil(CHECKPOINTS).max(1),
            checkpoints: Vec::with_capacity(CHECKPOINTS as usize + 1),
            axes: [AxisSums::default(); 4],
            pending: None,
            last_t: 0.0,
        }
    }

    /// The measures, after the run's last record; `fell_at` is the time of floor contact.
    pub fn metrics(&self, fell_at: Option<f64>) -> RunMetrics {
        let mut m = self.m.clone();
        m.fell_at = fell_at;
        let n = self.records;
        if n == 0 {
            return m;
        }
        m.duration = self.last_t;
        let tail = ((n as f64 * STEADY_FRACTION).ceil() as u64).clamp(1, n);
        let start = n - tail;
        let checkpoint = self
            .checkpoints
            .iter()
            .rev()
            .find(|(i, _)| *i <= start)
            .copied()
            .unwrap_or((0, [0.0; 4]));
        for (k, a) in self.axes.iter().enumerate() {
            let out = &mut m.axes[k];
            out.initial_deg = a.e0;
            // A single record spans no time.
            let span = if n > 1 { 1.0 } else { 0.0 };
            out.iae = a.iae * span;
            out.itae = a.itae * span;
            out.rms_deg = (a.sq / n as f64).sqrt();
            out.steady_state_deg = if n == self.planned {
                a.tail / tail as f64
            } else {
                (a.total - checkpoint.1[k]) / (n - checkpoint.0) as f64
            };
            if m.step_response && a.e0.abs() > 1e-9 {
                out.settling = match a.last_out {
                    None => Some(0.0),
                    Some(_) => a.after_last_out,
                };
                out.overshoot_pct = Some(100.0 * a.past / a.e0.abs());
            }
        }
        m
    }
}

impl Observer for MetricsObserver {
    fn observe(&mut self, _model: &Model, r: &StepRecord) -> std::io::Result<()> {
        let i = self.records;
        let t = r.state.t;
        let errors = match self.balance {
            Balance::Corner => {
                let reference = self.reference.at(t);
                let e: Vector3<f64> = (reference - r.state.angles()).map(wrap_angle);
                let tilt_ref = frames::tilt(&frames::quat_from_angles(&reference));
                [e.x, e.y, e.z, tilt_ref - r.state.tilt()]
            }
            Balance::Edge(w) => {
                let theta = support::edge_angle(&self.model, w, &r.state.q);
                [-theta, 0.0, 0.0, -theta.abs()]
            }
            Balance::Face(_) | Balance::Floor => {
                let off = self.balance.error(&self.model, &r.state);
                [-off, 0.0, 0.0, -off]
            }
        }
        .map(frames::to_deg);
        if i.is_multiple_of(self.stride) {
            self.checkpoints
                .push((i, std::array::from_fn(|k| self.axes[k].total)));
        }
        for (a, e) in self.axes.iter_mut().zip(errors) {
            let x = e.abs();
            if i == 0 {
                a.e0 = e;
            }
            a.iae += x * self.dt;
            a.itae += t * x * self.dt;
            a.sq += x * x;
            a.total += x;
            if i >= self.tail_start {
                a.tail += x;
            }
            a.past = a.past.max(-e * a.e0.signum());
            if x > SETTLING_BAND * a.e0.abs() {
                a.last_out = Some(i);
                a.after_last_out = None;
            } else if i > 0 && a.last_out == Some(i - 1) {
                a.after_last_out = Some(t);
            }
        }
        // The last record is the final state: no step is taken from it, so its motor figures
        // count only once another record follows.
        if let Some((volts, current, at_limit, power)) = self.pending.take() {
            let m = &mut self.m;
            m.peak_volts = m.peak_volts.max(volts);
            m.peak_current = m.peak_current.max(current);
            if at_limit {
                m.time_at_limit += self.dt;
            }
            m.energy += power * self.dt;
        }
        let volts = r.motor.volts.amax();
        self.pending = Some((
            volts,
            r.motor.current.amax(),
            volts >= self.v_max * (1.0 - 1e-12),
            r.motor.volts.dot(&r.motor.current),
        ));
        self.m.peak_wheel_speed = self.m.peak_wheel_speed.max(r.state.wheel_speed.amax());
        self.m.final_wheel_speed = r.state.wheel_speed.amax();
        self.m.final_tilt_deg = frames::to_deg(self.balance.error(&self.model, &r.state));
        self.last_t = t;
        self.records += 1;
        Ok(())
    }
}
