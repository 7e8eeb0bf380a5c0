//! The trials a sweep file describes, derived from the file alone: what every trial number
//! stands for (its case, sample, controller, axis values and seed), without the base scene,
//! so that `merge` can check each row of a shard against the manifest's copy of the file.
//!
//! Trials are numbered: trial = case x controllers + controller, case = cell x samples +
//! sample, cells in row-major order of the grid axes (the first axis slowest). Each case's
//! random draws and its scene seed come from the sweep seed and the case number alone, so the
//! controllers of a case meet the same cube, and results do not depend on `--jobs` or on the
//! sharding. Nothing is expanded: a value is computed from its trial number.

use super::spec::{AxisValue, SweepSpec, Values};
use crate::control::ControllerKind;
use crate::sim::random::Stream;

/// The most trials a sweep may number (far beyond any machine's reach; it keeps every count
/// exact and the arithmetic free of overflow).
pub const MAX_TRIALS: u64 = 1 << 53;

/// One trial's place in the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub index: u64,
    pub case: u64,
    pub sample: u64,
    pub controller: ControllerKind,
    /// The value of each axis, in axis order.
    pub values: Vec<AxisValue>,
    /// The scene seed of the trial (noise and random disturbances).
    pub seed: u64,
}

impl Trial {
    /// The first cells of its row in `trials.csv`: its place, its values and its seed.
    pub fn row_start(&self) -> String {
        let mut r = format!(
            "{},{},{},{}",
            self.index,
            self.case,
            self.sample,
            self.controller.name()
        );
        for v in &self.values {
            r.push_str(&format!(",{v}"));
        }
        r.push_str(&format!(",{}", self.seed));
        r
    }
}

/// The numbering of a sweep's trials.
#[derive(Debug, Clone)]
pub struct Design {
    axes: Vec<Values>,
    controllers: Vec<ControllerKind>,
    seed: u64,
    samples: u64,
    cells: u64,
    trials: u64,
}

impl Design {
    /// The design of `spec`, or (field, rule) when it numbers no trial or too many.
    pub fn new(spec: &SweepSpec) -> Result<Self, (String, String)> {
        if spec.controllers.is_empty() {
            return Err(("controllers".into(), "names no controller".into()));
        }
        if spec.samples == 0 {
            return Err(("samples".into(), "must be at least 1".into()));
        }
        let too_many = |field: String| {
            (
                field,
                format!("makes more than {MAX_TRIALS} trials; no machine runs that many"),
            )
        };
        let mut cells: u64 = 1;
        for (k, axis) in spec.axes.iter().enumerate() {
            if let Some(n) = axis.values.grid_len() {
                if n == 0 {
                    return Err((
                        format!("axes[{k}].values"),
                        "is empty: it gives no value".into(),
                    ));
                }
                cells = cells
                    .checked_mul(n)
                    .filter(|c| *c <= MAX_TRIALS)
                    .ok_or_else(|| too_many(format!("axes[{k}].values")))?;
            }
        }
        let trials = cells
            .checked_mul(spec.samples)
            .and_then(|c| c.checked_mul(spec.controllers.len() as u64))
            .filter(|t| *t <= MAX_TRIALS)
            .ok_or_else(|| too_many("samples".into()))?;
        Ok(Self {
            axes: spec.axes.iter().map(|a| a.values.clone()).collect(),
            controllers: spec.controllers.clone(),
            seed: spec.seed,
            samples: spec.samples,
            cells,
            trials,
        })
    }

    /// Grid cells (1 without grid axes).
    pub fn cells(&self) -> u64 {
        self.cells
    }

    /// Trials per cell and controller.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Cases: cells times samples.
    pub fn cases(&self) -> u64 {
        self.cells * self.samples
    }

    /// Number of trials.
    pub fn trials(&self) -> u64 {
        self.trials
    }

    /// The controllers compared.
    pub fn controllers(&self) -> &[ControllerKind] {
        &self.controllers
    }

    /// Trial number `index` (below [`Design::trials`]).
    pub fn trial(&self, index: u64) -> Trial {
        let nc = self.controllers.len() as u64;
        let (case, c) = (index / nc, index % nc);
        let (mut cell, sample) = (case / self.samples, case % self.samples);
        let mut values = vec![AxisValue::Number(0.0); self.axes.len()];
        // Row-major: the last grid axis varies fastest.
        for (k, axis) in self.axes.iter().enumerate().rev() {
            if let Some(n) = axis.grid_len() {
                values[k] = axis
                    .grid_value(cell % n)
                    .unwrap_or(AxisValue::Number(f64::NAN));
                cell /= n;
            }
        }
        let mut draws = Stream::new(self.seed, 2 * case);
        for (k, axis) in self.axes.iter().enumerate() {
            match axis {
                Values::Uniform { min, max } => {
                    values[k] = AxisValue::Number(draws.between(*min, *max))
                }
                Values::Normal { mean, sd } => {
                    values[k] = AxisValue::Number(mean + sd * draws.normal())
                }
                _ => {}
            }
        }
        Trial {
            index,
            case,
            sample,
            controller: self.controllers[c as usize],
            values,
            seed: Stream::new(self.seed, 2 * case + 1).next_u64(),
        }
    }
}
