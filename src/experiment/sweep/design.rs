//! The trials a sweep file describes, derived from the file alone: what every trial number
//! stands for (its case, sample, controller, axis values and seed), without the base scene,
//! so that `merge` can check each row of a shard against the manifest's copy of the file.
//!
//! Trials are numbered: trial = case x controllers + controller, case = cell x samples +
//! sample, cells in row-major order of the grid axes (the first axis slowest). Each case's
//! random draws and its scene seed come from the sweep seed and the case number alone, so the
//! controllers of a case meet the same cube, and results do not depend on `--jobs` or on the
//! sharding. Nothing is expanded: a value is computed from its trial number.
//!
//! Shards take whole cases (a case's controllers stay together, so each shard compares them
//! on the same cubes) in equal numbers: the cases are cut into blocks of `count` and each block
//! is dealt out one case per shard, in an order drawn per block from the sweep seed. So an axis
//! whose values cost differently (a duration, a step) is spread evenly over the shards even
//! when its length divides their count, which dealing every `count`-th case would not do.

use serde::{Deserialize, Serialize};

use super::spec::{AxisValue, SweepSpec, Values};
use crate::control::ControllerKind;
use crate::numerics::random::Stream;

/// The most trials a sweep may number (far beyond any machine's reach; it keeps every count
/// exact and the arithmetic free of overflow).
pub const MAX_TRIALS: u64 = 1 << 53;

/// One trial's place in the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The trial number, 0-based.
    pub index: u64,
    /// The grid case (one point of the grid axes).
    pub case: u64,
    /// The replicate within the case (for random axes and seeds).
    pub sample: u64,
    /// The controller of the trial.
    pub controller: ControllerKind,
    /// What computes its command, as `trials.csv` and the summaries name it: the kind's name,
    /// or the process or board outside the simulator that runs it.
    pub label: String,
    /// The value of each axis, in axis order.
    pub values: Vec<AxisValue>,
    /// The scene seed of the trial (noise and random disturbances).
    pub seed: u64,
}

/// Which part of the trials a process runs: shard `index` of `count` (see the module
/// documentation for which trials those are).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: u64,
    /// How many shards there are.
    pub count: u64,
}

impl Shard {
    /// The whole sweep as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with 0 <= I < N.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (such as 0/4), got {text:?}"))?;
        let parse = |s: &str, what: &str| {
            s.trim()
                .parse::<i128>()
                .map_err(|_| format!("{what} in {text:?} must be a whole number, got {s:?}"))
        };
        let (i, n) = (parse(i, "I")?, parse(n, "N")?);
        if n < 1 || n > MAX_TRIALS as i128 {
            return Err(format!("N must be from 1 to {MAX_TRIALS}, got {n}"));
        }
        if i < 0 || i >= n {
            return Err(format!("I must be within 0 to N - 1 = {}, got {i}", n - 1));
        }
        Ok(Shard {
            index: i as u64,
            count: n as u64,
        })
    }
}

/// SplitMix64: a well-mixed 64-bit hash of `x`.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The numbering of a sweep's trials.
#[derive(Debug, Clone)]
pub struct Design {
    axes: Vec<Values>,
    controllers: Vec<ControllerKind>,
    labels: Vec<String>,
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
            labels: spec
                .controllers
                .iter()
                .map(|c| c.name().to_string())
                .collect(),
            seed: spec.seed,
            samples: spec.samples,
            cells,
            trials,
        })
    }

    /// The design with each controller named by `label` (what computes its command).
    pub fn labelled(mut self, label: impl Fn(ControllerKind) -> String) -> Self {
        self.labels = self.controllers.iter().map(|c| label(*c)).collect();
        self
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

    /// The shard, of `count`, that runs case `case`: within its block of `count` cases, the
    /// position `r` goes to shard (a r + b) mod count, with a (coprime to count) and b drawn
    /// from the sweep seed and the block number.
    pub fn shard_of_case(&self, case: u64, count: u64) -> u64 {
        if count <= 1 {
            return 0;
        }
        let (block, r) = (case / count, case % count);
        let h = mix(mix(self.seed ^ 0x5348_4152_4453) ^ block);
        let b = h % count;
        let mut a = (mix(h) % count).max(1);
        while gcd(a, count) != 1 {
            a = a % (count - 1) + 1;
        }
        ((u128::from(a) * u128::from(r) + u128::from(b)) % u128::from(count)) as u64
    }

    /// Whether trial `index` belongs to `shard`.
    pub fn in_shard(&self, index: u64, shard: Shard) -> bool {
        let nc = self.controllers.len() as u64;
        self.shard_of_case(index / nc, shard.count) == shard.index
    }

    /// The trials of `shard`, in trial order.
    pub fn shard_trials(&self, shard: Shard) -> impl Iterator<Item = u64> + '_ {
        let nc = self.controllers.len() as u64;
        (0..self.cases())
            .filter(move |c| self.shard_of_case(*c, shard.count) == shard.index)
            .flat_map(move |c| c * nc..(c + 1) * nc)
    }

    /// How many trials `shard` runs, counted without listing them.
    pub fn shard_len(&self, shard: Shard) -> u64 {
        let cases = self.cases();
        let full = cases / shard.count;
        let rest = (full * shard.count..cases)
            .filter(|c| self.shard_of_case(*c, shard.count) == shard.index)
            .count() as u64;
        (full + rest) * self.controllers.len() as u64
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
            label: self.labels[c as usize].clone(),
            values,
            seed: Stream::new(self.seed, 2 * case + 1).next_u64(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::sweep::spec::Axis;

    fn design(samples: u64, axis_len: u64) -> Design {
        let spec = SweepSpec {
            scene: String::new(),
            controllers: vec![ControllerKind::Pid, ControllerKind::Lqr],
            plant: None,
            duration: None,
            seed: 9,
            samples,
            axes: vec![Axis {
                path: "duration".into(),
                values: Values::Range {
                    from: 1.0,
                    to: axis_len as f64,
                    count: axis_len,
                },
            }],
            limit: None,
            reference: None,
        };
        Design::new(&spec).unwrap()
    }

    #[test]
    fn shards_share_out_whole_cases_evenly_and_spread_every_axis_value() {
        // 4 durations varying fastest, 25 samples: 100 cases; 4 shards would each get one
        // duration if every 4th case were dealt.
        let d = design(25, 4);
        for count in [1, 3, 4, 7, 100, 101] {
            let mut seen = vec![0u32; d.trials() as usize];
            for index in 0..count {
                let shard = Shard { index, count };
                let trials: Vec<u64> = d.shard_trials(shard).collect();
                assert_eq!(trials.len() as u64, d.shard_len(shard));
                assert!(trials.windows(2).all(|w| w[0] < w[1]));
                // Within 1 case of an equal share, controllers of a case together.
                let cases = trials.len() as u64 / 2;
                assert!(cases.abs_diff(d.cases() / count) <= 1, "{count}: {cases}");
                for t in &trials {
                    assert!(d.in_shard(*t, shard));
                    assert!(trials.contains(&(t ^ 1)));
                    seen[*t as usize] += 1;
                }
                if count == 4 {
                    let durations: std::collections::BTreeSet<u64> = trials
                        .iter()
                        .map(|t| d.trial(*t).values[0].number().unwrap() as u64)
                        .collect();
                    assert_eq!(durations.len(), 4, "shard {index} holds {durations:?}");
                }
            }
            assert!(seen.iter().all(|n| *n == 1), "{count}: every trial once");
        }
    }
}
