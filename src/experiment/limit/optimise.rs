//! L-BFGS (argmin) on one case's objective, stopped by its budget or at zero.

use argmin::core::{CostFunction, Executor, Gradient};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

use super::Case;

/// The objective of one case, for argmin, keeping the best point it was asked about.
///
/// A solver is stopped from here by an error (argmin has no other way): once the objective
/// reaches zero (nothing to gain) or after `budget` calls (a line search on a flat stretch can
/// otherwise run long); [`optimise`] then returns the best point seen.
struct Objective<'a> {
    case: &'a Case,
    evaluations: &'a std::sync::atomic::AtomicU64,
    calls: std::sync::atomic::AtomicU64,
    budget: u64,
    best: &'a std::sync::Mutex<Option<(f64, Vec<f64>)>>,
}

/// Why the objective stopped its solver.
#[derive(Debug, thiserror::Error)]
#[error("the search stopped: {0}")]
struct Stop(&'static str);

impl Objective<'_> {
    /// Counts a call of `runs` runs; an error once the budget is spent or the best is zero.
    fn admit(&self, runs: u64) -> Result<(), argmin::core::Error> {
        use std::sync::atomic::Ordering::Relaxed;
        self.evaluations.fetch_add(runs, Relaxed);
        if self.calls.fetch_add(1, Relaxed) >= self.budget {
            return Err(Stop("budget spent").into());
        }
        match self.best.lock() {
            Ok(b) if b.as_ref().is_some_and(|(c, _)| *c == 0.0) => Err(Stop("at zero").into()),
            _ => Ok(()),
        }
    }
}

impl CostFunction for Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        self.admit(1)?;
        let cost = self.case.cost(z).cost;
        if let Ok(mut best) = self.best.lock()
            && best.as_ref().is_none_or(|(c, _)| cost < *c)
        {
            *best = Some((cost, z.clone()));
        }
        Ok(cost)
    }
}

impl Gradient for Objective<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, z: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        self.admit(1 + z.len() as u64)?;
        Ok(self.case.gradient(z))
    }
}

/// L-BFGS from `z0` for at most `iterations` iterations (and 4 objective calls per
/// iteration); the best point the objective was asked about (`z0` if none).
pub(super) fn optimise(
    case: &Case,
    z0: Vec<f64>,
    iterations: u64,
    evaluations: &std::sync::atomic::AtomicU64,
) -> Vec<f64> {
    let best = std::sync::Mutex::new(None);
    let problem = Objective {
        case,
        evaluations,
        calls: Default::default(),
        budget: 4 * iterations,
        best: &best,
    };
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7)
        .with_tolerance_cost(0.0)
        .and_then(|s| s.with_tolerance_grad(1e-12));
    let Ok(solver) = solver else {
        return z0;
    };
    // The run ends by its iteration limit, its tolerances or the objective's stop (an
    // error); whichever, `best` holds the best point.
    let _ = Executor::new(problem, solver)
        .configure(|s| s.param(z0.clone()).max_iters(iterations))
        .run();
    let best = best.into_inner().ok().flatten();
    best.map(|(_, z)| z).unwrap_or(z0)
}
