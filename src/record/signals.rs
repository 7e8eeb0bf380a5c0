//! The controller's signals over a run: per channel its last value, its extremes and how many
//! steps gave NaN (a peer's NaN is recorded as NaN and counted, never an error).

use crate::control::Channel;
use crate::model::Model;
use crate::sim::{Observer, StepRecord};

/// One channel's figures over a run, as `--json` prints them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SignalSummary {
    /// The channel's name.
    pub name: String,
    /// Its unit ("" for none).
    pub unit: String,
    /// The last value recorded (null: NaN, or no step recorded one).
    pub last: Option<f64>,
    /// The smallest finite value (null: none).
    pub min: Option<f64>,
    /// The largest finite value (null: none).
    pub max: Option<f64>,
    /// Steps whose value was NaN (or missing).
    pub nan: u64,
}

/// Gathers [`SignalSummary`] for each of the controller's channels.
#[derive(Debug, Clone, Default)]
pub struct SignalStats {
    stats: Vec<SignalSummary>,
}

impl SignalStats {
    /// For the controller's `channels`.
    pub fn new(channels: &[Channel]) -> Self {
        Self {
            stats: channels
                .iter()
                .map(|c| SignalSummary {
                    name: c.name.clone(),
                    unit: c.unit.clone(),
                    last: None,
                    min: None,
                    max: None,
                    nan: 0,
                })
                .collect(),
        }
    }

    /// Each channel's figures, in order.
    pub fn summaries(&self) -> &[SignalSummary] {
        &self.stats
    }

    /// NaN values over every channel.
    pub fn nan_count(&self) -> u64 {
        self.stats.iter().map(|s| s.nan).sum()
    }
}

impl Observer for SignalStats {
    fn observe(&mut self, _model: &Model, r: &StepRecord) -> std::io::Result<()> {
        for (k, s) in self.stats.iter_mut().enumerate() {
            let v = r.signals.get(k);
            if v.is_nan() {
                s.nan += 1;
                s.last = None;
                continue;
            }
            s.last = Some(v);
            if v.is_finite() {
                s.min = Some(s.min.map_or(v, |m| m.min(v)));
                s.max = Some(s.max.map_or(v, |m| m.max(v)));
            }
        }
        Ok(())
    }
}
