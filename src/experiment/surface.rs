//! The control surface of a fuzzy output over the (e, ec) input plane, like MATLAB's gensurf.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use crate::control::fuzzy::{Defuzz, FuzzyEngine, OUTPUT_NAMES};
use crate::error::Error;

/// A gain correction tabulated over the error and error-change universes.
pub struct Surface {
    /// Output index: 0 kp, 1 ki, 2 kd.
    pub output: usize,
    /// Grid values of e (and of ec: the same grid).
    pub grid: Vec<f64>,
    /// `values[i][j]` at e = `grid[i]`, ec = `grid[j]`.
    pub values: Vec<Vec<f64>>,
}

impl Surface {
    /// The number of grid cells at spacing `step`, or why the spacing is refused.
    pub fn cells(engine: &FuzzyEngine, step: f64) -> Result<u64, String> {
        let (lo, hi) = engine.input_universe();
        if !(step.is_finite() && step > 0.0 && (hi - lo) / step <= 10_000.0) {
            return Err(format!(
                "--step must be positive and give at most 10000 points per side, got {step}"
            ));
        }
        let n = ((hi - lo) / step + 1e-9).floor() as u64 + 1;
        Ok(n * n)
    }

    /// Evaluates output `output` on a square grid of spacing `step` over the e universe.
    pub fn compute(
        engine: &FuzzyEngine,
        output: usize,
        defuzz: Defuzz,
        step: f64,
    ) -> Result<Self, String> {
        let (lo, hi) = engine.input_universe();
        if !(step.is_finite() && step > 0.0 && (hi - lo) / step <= 10_000.0) {
            return Err(format!(
                "--step must be positive and give at most 10000 points per side, got {step}"
            ));
        }
        let n = ((hi - lo) / step + 1e-9).floor() as usize + 1;
        let grid: Vec<f64> = (0..n).map(|i| lo + step * i as f64).collect();
        let values = grid
            .iter()
            .map(|&e| {
                grid.iter()
                    .map(|&ec| engine.infer(e, ec, defuzz)[output])
                    .collect()
            })
            .collect();
        Ok(Self {
            output,
            grid,
            values,
        })
    }

    /// Columns e, ec, value.
    pub fn write_csv(&self, path: &Path) -> Result<(), Error> {
        crate::record::file::write_whole(path, |w| {
            writeln!(w, "e,ec,d{}", OUTPUT_NAMES[self.output])?;
            for (i, e) in self.grid.iter().enumerate() {
                for (j, ec) in self.grid.iter().enumerate() {
                    writeln!(w, "{e},{ec},{}", self.values[i][j])?;
                }
            }
            Ok(())
        })?;
        Ok(())
    }

    /// A coarse text table: rows e, columns ec, every `spacing` units of the grid.
    pub fn table(&self, spacing: f64) -> String {
        let step = self.grid.get(1).map(|g| g - self.grid[0]).unwrap_or(1.0);
        let every = ((spacing / step).round() as usize).max(1);
        let idx: Vec<usize> = (0..self.grid.len()).step_by(every).collect();
        let mut s = format!(
            "d{} (rows e, columns ec)\n{:>7}",
            OUTPUT_NAMES[self.output], "e\\ec"
        );
        for &j in &idx {
            let _ = write!(s, " {:>8.2}", self.grid[j]);
        }
        s.push('\n');
        for &i in &idx {
            let _ = write!(s, "{:>7.2}", self.grid[i]);
            for &j in &idx {
                let _ = write!(s, " {:>8.4}", self.values[i][j]);
            }
            s.push('\n');
        }
        s
    }
}
