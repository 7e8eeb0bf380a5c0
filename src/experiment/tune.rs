//! Tuning of controller settings on a scene with a derivative-free optimiser (Nelder-Mead,
//! from argmin), on the same objective for every controller.
//!
//! Objective (lower is better), from a run of the scene on the chosen plant:
//!
//! ```text
//!     J = sum over alpha, beta, gamma of ITAE (deg s^2)
//!       + 0.002 * sum of overshoots (%)
//!       + 0.05  * time with a motor at the supply limit (s)
//!       + 10 + (duration - t_fall) if the cube reaches the floor
//! ```
//!
//! The searched settings: PID kp, ki, kd (alpha and beta share them, gamma has its own);
//! fuzzy PID the same base gains and the scale factors ku_p, ku_i, ku_d (ke, kec fixed);
//! LQR the angle and rate weights (the wheel-speed weight and r stay as the scene gives them:
//! the objective does not value stopping the wheels, and would drop that feedback).
//!
//! Gains are searched in log space (they stay positive), from the scene's settings for that
//! controller; the budget counts runs of the scene. When a search converges before the budget
//! is spent, it restarts from the best point with a smaller simplex.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;

use crate::control::{ControllerKind, ControllerSpec, TurnSettings};
use crate::error::Error;
use crate::experiment::compare::evaluate;
use crate::plant::PlantKind;
use crate::record::metrics::RunMetrics;
use crate::scene::Scene;

/// The objective of the module documentation.
pub fn objective(m: &RunMetrics) -> f64 {
    let overshoot: f64 = m.axes[..3].iter().filter_map(|a| a.overshoot_pct).sum();
    let fall = m
        .fell_at
        .map(|t| 10.0 + (m.duration - t).max(0.0))
        .unwrap_or(0.0);
    m.itae_sum() + 0.002 * overshoot + 0.05 * m.time_at_limit + fall
}

/// The searched parameters of a controller as a vector of logarithms, and back.
fn to_vector(spec: &ControllerSpec) -> Vec<f64> {
    let v: Vec<f64> = match spec {
        ControllerSpec::Pid(s) => vec![s.kp[0], s.ki[0], s.kd[0], s.kp[2], s.ki[2], s.kd[2]],
        ControllerSpec::FuzzyPid(s) => vec![
            s.base.kp[0],
            s.base.ki[0],
            s.base.kd[0],
            s.base.kp[2],
            s.base.ki[2],
            s.base.kd[2],
            s.ku_p[0],
            s.ku_i[0],
            s.ku_d[0],
            s.ku_p[2],
            s.ku_i[2],
            s.ku_d[2],
        ],
        ControllerSpec::Lqr(s) | ControllerSpec::Turn(TurnSettings { law: s, .. }) => {
            vec![s.q_angle[0], s.q_angle[2], s.q_rate[0], s.q_rate[2]]
        }
        ControllerSpec::Nonlinear(s) => vec![s.natural_hz, s.damping, s.rate_hz, s.yaw_hz],
        ControllerSpec::Custom(c) => custom_settings(c)
            .map(|v| positive_leaves(&v))
            .unwrap_or_default(),
        ControllerSpec::OpenLoop(_)
        | ControllerSpec::JumpUp(_)
        | ControllerSpec::Fall(_)
        | ControllerSpec::Walk(_) => {
            vec![]
        }
    };
    // Zero gains become small positive ones so that the search can move them.
    v.into_iter().map(|x| x.max(1e-6).ln()).collect()
}

fn from_vector(template: &ControllerSpec, x: &[f64]) -> ControllerSpec {
    let e: Vec<f64> = x.iter().map(|v| v.exp()).collect();
    // alpha and beta share gains (Ix = Iy in the paper); gamma has its own.
    let xyz = |xy: f64, z: f64| [xy, xy, z];
    match template {
        ControllerSpec::Pid(s) => {
            let mut s = *s;
            s.kp = xyz(e[0], e[3]);
            s.ki = xyz(e[1], e[4]);
            s.kd = xyz(e[2], e[5]);
            ControllerSpec::Pid(s)
        }
        ControllerSpec::FuzzyPid(s) => {
            let mut s = s.clone();
            s.base.kp = xyz(e[0], e[3]);
            s.base.ki = xyz(e[1], e[4]);
            s.base.kd = xyz(e[2], e[5]);
            s.ku_p = xyz(e[6], e[9]);
            s.ku_i = xyz(e[7], e[10]);
            s.ku_d = xyz(e[8], e[11]);
            ControllerSpec::FuzzyPid(s)
        }
        ControllerSpec::Lqr(s) => {
            let mut s = *s;
            s.q_angle = xyz(e[0], e[1]);
            s.q_rate = xyz(e[2], e[3]);
            ControllerSpec::Lqr(s)
        }
        ControllerSpec::Nonlinear(_) => {
            ControllerSpec::Nonlinear(crate::control::NonlinearSettings {
                natural_hz: e[0],
                damping: e[1],
                rate_hz: e[2],
                yaw_hz: e[3],
            })
        }
        ControllerSpec::Turn(t) => {
            let mut t = *t;
            t.law.q_angle = xyz(e[0], e[1]);
            t.law.q_rate = xyz(e[2], e[3]);
            ControllerSpec::Turn(t)
        }
        ControllerSpec::Custom(c) => {
            let mut settings = custom_settings(c).unwrap_or_default();
            set_positive_leaves(&mut settings, &mut e.iter().copied());
            ControllerSpec::Custom(crate::control::CustomSpec {
                name: c.name.clone(),
                settings,
            })
        }
        ControllerSpec::OpenLoop(_)
        | ControllerSpec::JumpUp(_)
        | ControllerSpec::Fall(_)
        | ControllerSpec::Walk(_) => template.clone(),
    }
}

/// A registered kind's settings with its defaults filled in.
fn custom_settings(c: &crate::control::CustomSpec) -> Option<serde_json::Value> {
    crate::control::registry::check(&c.name, &c.settings).ok()
}

/// The positive numbers of a registered kind's settings, in document order: the gains a
/// search may scale (zeros, negatives and integers stay as they are).
fn positive_leaves(v: &serde_json::Value) -> Vec<f64> {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => n.as_f64().filter(|x| *x > 0.0).into_iter().collect(),
        Value::Array(a) => a.iter().flat_map(positive_leaves).collect(),
        Value::Object(m) => m.values().flat_map(positive_leaves).collect(),
        _ => vec![],
    }
}

/// Sets the leaves [`positive_leaves`] reads, in the same order, from `values`.
fn set_positive_leaves(v: &mut serde_json::Value, values: &mut impl Iterator<Item = f64>) {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.as_f64().is_some_and(|x| x > 0.0) && n.is_f64() => {
            if let Some(x) = values.next().and_then(serde_json::Number::from_f64) {
                *n = x;
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|x| set_positive_leaves(x, values)),
        Value::Object(m) => m.values_mut().for_each(|x| set_positive_leaves(x, values)),
        _ => {}
    }
}

/// The best settings found and how they were found.
pub struct TuneResult {
    /// The tuned controller.
    pub spec: ControllerSpec,
    /// Its cost.
    pub cost: f64,
    /// The cost of the starting gains.
    pub initial_cost: f64,
    /// Runs the optimiser made.
    pub evaluations: usize,
}

struct Problem<'a> {
    scene: &'a Scene,
    plant: PlantKind,
    template: ControllerSpec,
    budget: usize,
    state: RefCell<Progress>,
    on_eval: &'a dyn Fn(usize, f64),
}

struct Progress {
    evaluations: usize,
    best: (f64, Vec<f64>),
}

/// The cost reported once the budget is spent.
const SPENT: f64 = 1e12;

impl CostFunction for &Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        if self.state.borrow().evaluations >= self.budget {
            // The solver cannot be stopped from here without a panic inside it; a flat high
            // cost costs nothing to compute, and the search ends at its iteration limit.
            return Ok(SPENT);
        }
        let spec = from_vector(&self.template, x);
        let cost = match evaluate(self.scene, self.plant, &spec) {
            Ok(e) if e.non_finite().is_none() => objective(&e.metrics),
            // A design that fails or blows up is as bad as a fall.
            _ => 1e3,
        };
        let mut st = self.state.borrow_mut();
        st.evaluations += 1;
        if cost < st.best.0 {
            st.best = (cost, x.clone());
        }
        (self.on_eval)(st.evaluations, st.best.0);
        Ok(cost)
    }
}

/// Tunes controller `kind` on `scene` running on `plant` with at most `budget` runs, from the
/// scene's settings for it or, with `from_defaults`, from the built-in hand-set ones.
/// `on_eval(evaluations, best cost)` is called after each run (for a progress bar).
pub fn tune(
    scene: &Scene,
    kind: ControllerKind,
    plant: PlantKind,
    budget: usize,
    from_defaults: bool,
    on_eval: &dyn Fn(usize, f64),
) -> Result<TuneResult, Error> {
    if !kind.is_feedback() {
        return Err(Error::Usage(
            "tune needs a feedback controller: pid, fuzzy-pid or lqr".into(),
        ));
    }
    if budget < 2 {
        return Err(Error::Usage(format!(
            "--budget must be at least 2 runs, got {budget}"
        )));
    }
    let template = if from_defaults {
        kind.default_spec()
    } else {
        scene.controller_spec(Some(kind))
    };
    let x0 = to_vector(&template);
    if x0.is_empty() {
        return Err(Error::Usage(format!(
            "tune: the {} controller has no positive numeric settings to search",
            kind.name()
        )));
    }
    let initial_cost = objective(&evaluate(scene, plant, &template)?.metrics);
    let problem = Problem {
        scene,
        plant,
        template: template.clone(),
        budget: budget - 1,
        state: RefCell::new(Progress {
            evaluations: 0,
            best: (initial_cost, x0.clone()),
        }),
        on_eval,
    };
    let mut step = 0.5;
    loop {
        let start = problem.state.borrow().best.1.clone();
        let mut simplex = vec![start.clone()];
        for i in 0..start.len() {
            let mut v = start.clone();
            v[i] += step;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-6)
            .expect("a positive tolerance is accepted");
        let before = problem.state.borrow().best.0;
        let result = Executor::new(&problem, solver)
            .configure(|s| s.max_iters(budget as u64))
            .run();
        let st = problem.state.borrow();
        if result.is_err() || st.evaluations >= problem.budget {
            break;
        }
        // Converged: restart smaller, unless the restart found nothing better.
        if st.best.0 >= before && step < 0.02 {
            break;
        }
        step *= 0.5;
        if step < 0.01 {
            step = 0.5;
        }
    }
    let st = problem.state.into_inner();
    Ok(TuneResult {
        spec: from_vector(&template, &st.best.1),
        cost: st.best.0,
        initial_cost,
        evaluations: st.evaluations + 1,
    })
}
