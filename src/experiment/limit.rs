//! The capture limit in three dimensions: per push direction, the largest push for which some
//! admissible voltage history keeps the cube from falling, found by optimisation on the exact
//! plant.
//!
//! The history: piecewise-constant volts per wheel over `pieces` pieces of `piece_s` from the
//! push's first step, V_j = v_max sin(z_j) (within the supply by construction), then the
//! scene's LQR with tilt-first saturation to the end of the scene. Where the driver limits the
//! current the pieces are currents instead, i_j = i_max sin(z_j) driven as Rm i + Kb Omega
//! within the supply: volts far beyond the current limit's clamp leave the objective flat.
//! With [`Tail::Recovery`] the recovery law stands in front of that LQR. The first start after
//! the last witness is always the recovery law's own history, each piece's commands averaged. For one push F, L-BFGS
//! (argmin; forward-difference gradient, each piece's difference run from a checkpoint at its
//! start) minimises
//!
//! ```text
//!     J(z) = sum over steps of dt/T [max(0, h_m - h(t)) / h_0]^2      (over `follow_s`)
//! ```
//!
//! with h the height of the lowest vertex other than the pivot, h_0 its height upright and
//! h_m = h_0 / 20 a margin. A history under which every vertex stays above the floor to the
//! end of the scene (the fall rule of every run) is a witness that F can be caught. From the
//! 1-D zero-yaw reference, F is raised (or lowered) in steps of 10 % until a witness is
//! missing (or found), then bisected to `tolerance_n`; each search starts from the last
//! witness, then from every motor at `START_FRACTION` of full voltage against the tilt (the
//! 1-D yaw-free form), then from the zero-yaw form, then from deterministic perturbations of
//! the first.
//!
//! The result is a lower bound on the true limit (a witness is a proof; a missing one is not):
//! more pieces, a longer window, more starts or more iterations can only raise it, which is
//! how convergence is judged.

use argmin::core::{CostFunction, Executor, Gradient};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::allocation;
use crate::control::{Command, Controller, ControllerKind, ControllerSpec, Lqr, Saturation};
use crate::experiment::capture::{Capture, Form};
use crate::model::motor::Motors;
use crate::model::{CubeState, Model};
use crate::numerics::random::Stream;
use crate::plant::exact::ExactPlant;
use crate::plant::{Plant, PlantInput};
use crate::scene::Scene;
use crate::sim::Disturbances;

/// How hard the search tries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitSettings {
    /// Pieces of constant volts from the push's first step.
    pub pieces: usize,
    /// Length of a piece, s.
    pub piece_s: f64,
    /// Starts tried per push before it counts as not caught.
    pub starts: usize,
    /// L-BFGS iterations per start.
    pub iterations: u64,
    /// Bisection tolerance on the push, N.
    pub tolerance_n: f64,
    /// Time after the push's start the objective covers, s (the witness check covers the
    /// whole scene).
    pub follow_s: f64,
    /// What takes over after the pieces.
    #[serde(default)]
    pub tail: Tail,
}

/// What takes over after the pieces: any controller is an admissible continuation, and a
/// better one can only raise the limit found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Tail {
    /// The scene's LQR, tilt first.
    #[default]
    Lqr,
    /// The same with the recovery law (its defaults) in front of it.
    Recovery,
}

impl Default for LimitSettings {
    fn default() -> Self {
        Self {
            pieces: 30,
            piece_s: 0.01,
            starts: 3,
            iterations: 40,
            tolerance_n: 0.05,
            follow_s: 1.0,
            tail: Tail::Lqr,
        }
    }
}

/// The limit of one push direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DirectionLimit {
    /// Push direction, degrees from world x towards world y.
    pub azimuth_deg: f64,
    /// The 1-D reference with the torque kept along the tilt axis, N.
    pub zero_yaw_n: f64,
    /// The 1-D reference with every motor at full voltage against the tilt, N.
    pub yaw_free_n: f64,
    /// The largest push with a witness, N.
    pub optimised_n: f64,
    /// The smallest push tried without one, N.
    pub missed_n: f64,
    /// The witness at `optimised_n`: volts on wheels A, B, C per piece, V (without a current
    /// limit).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_v: Vec<[f64; 3]>,
    /// The witness with a current limit: currents per piece, A, driven as Rm i + Kb Omega
    /// within the supply.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_a: Vec<[f64; 3]>,
    /// Runs of the plant the search took.
    pub evaluations: u64,
}

/// Cost of one step of a case (the exact plant and the LQR), s, on the reference machine.
const CASE_STEP_SECONDS: f64 = 0.8e-6;
/// Share of the most plant runs a witness may take that it takes (measured: the shipped 24 V
/// search took 110 000 to 200 000 runs a direction, about 9 witnesses each).
const RUNS_SHARE: f64 = 0.25;

/// Why `settings` cannot run on the push of `sweep` as asked, as (flag, rule): a piece must be a
/// whole number of the scene's steps (what runs is what the report records) and the pieces
/// must end within the scene.
pub fn check_settings(
    sweep: &crate::experiment::sweep::Sweep,
    axes: &PushAxes,
    settings: &LimitSettings,
) -> Result<(), (String, String)> {
    let spec = sweep.base.spec();
    let num = crate::format::num;
    let steps = settings.piece_s / spec.dt;
    let whole = steps.round();
    if !(whole >= 1.0 && (steps - whole).abs() <= 1e-9 * whole) {
        let below = (whole.min(steps.floor())).max(1.0);
        return Err((
            "--piece-ms".into(),
            format!(
                "a piece must be a whole number of the scene's steps (dt = {} ms), got {} ms; \
                 {} ms or {} ms are",
                num(spec.dt * 1e3),
                num(settings.piece_s * 1e3),
                num(below * spec.dt * 1e3),
                num((below + 1.0) * spec.dt * 1e3)
            ),
        ));
    }
    let start = spec.disturbances.get(axes.push).map_or(0.0, |d| d.start());
    let after = spec.duration - start;
    let pieces = settings.pieces as f64 * whole * spec.dt;
    if pieces > after + 1e-9 {
        return Err((
            "--pieces".into(),
            format!(
                "{} pieces of {} ms take {} s, past the end of the scene ({} s after the push's start)",
                settings.pieces,
                num(settings.piece_s * 1e3),
                num(pieces),
                num(after)
            ),
        ));
    }
    Ok(())
}

/// What searching `directions` directions of `axes` with `settings` is estimated to cost on
/// `cores` cores: per direction, the witnesses a search tries (the bracket and one per halving
/// of its last 10 % down to the tolerance, or to the spacing of the numbers there), each
/// L-BFGS from every start with its gradients' runs, at [`RUNS_SHARE`] of the most.
pub fn work(
    sweep: &crate::experiment::sweep::Sweep,
    axes: &PushAxes,
    settings: &LimitSettings,
    directions: usize,
    cores: usize,
) -> crate::experiment::budget::Work {
    let spec = sweep.base.spec();
    let azimuth = axes.directions.first().map_or(0.0, |d| d.0);
    let f0 = Capture::new(&sweep.base.truth, crate::model::frames::to_rad(azimuth))
        .limit(axes.duration_s, Form::ZeroYaw)
        .max(1.0);
    let halvings = (0.1 * f0 / settings.tolerance_n)
        .log2()
        .ceil()
        .clamp(0.0, 64.0);
    let witnesses = 4.0 + halvings;
    let calls = (settings.starts + 2) as f64 * 4.0 * settings.iterations as f64;
    let runs = witnesses * RUNS_SHARE * calls * (1.0 + 3.0 * settings.pieces as f64);
    let steps = (settings.follow_s / spec.dt).max(1.0);
    let per_direction = runs * steps * CASE_STEP_SECONDS;
    let parallel = directions.min(cores).max(1) as f64;
    crate::experiment::budget::Work::seconds_of(
        &format!(
            "{directions} directions of about {} plant runs each on {} cores",
            crate::format::num(runs.round()),
            parallel
        ),
        per_direction * directions as f64 / parallel,
    )
    .advising(
        "Search fewer --directions, fewer --pieces, --starts or --iterations, a larger --tolerance",
    )
}

/// Fraction of full voltage the open-loop starts use (inside the range, where sin has slope).
const START_FRACTION: f64 = 0.95;
/// The margin below which the objective counts a vertex as too low, as a fraction of h_0.
const MARGIN: f64 = 0.05;
/// Forward-difference step in z.
const FD_STEP: f64 = 1e-6;

/// The controller after the pieces: the LQR, tilt first, with the recovery law in front of
/// it or not; both run every step, as in a run.
#[derive(Clone)]
struct Continuation {
    lqr: Lqr,
    law: Option<cubli_control::recovery::Recovery<f64>>,
}

impl Continuation {
    /// The volts at `state` (true state: ideal sensors), for the nominal model `belief`.
    fn volts(&mut self, belief: &Model, dt: f64, state: &CubeState) -> Vector3<f64> {
        let lqr = match self.lqr.update(state, dt) {
            Command::BodyTorque(t) => allocation::volts_in::<f64>(
                belief,
                &t,
                &state.wheel_speed,
                None,
                Saturation::TiltFirst,
            ),
            Command::Volts(v) | Command::Allocated { volts: v, .. } => v,
        };
        let law = self
            .law
            .as_mut()
            .and_then(|l| l.update(&crate::control::pid::reading::<f64>(state, dt)));
        law.unwrap_or(lqr)
    }
}

/// The recovery law with its defaults for the nominal model `belief`.
fn default_law(belief: &Model) -> cubli_control::recovery::Recovery<f64> {
    cubli_control::recovery::Recovery::new(
        crate::control::RecoverySettings::default().gains(belief),
        allocation::drive(belief),
    )
}

/// The push of one scene, ready to be caught: the exact plant at the push's first step, the
/// disturbances, the LQR that takes over.
#[derive(Clone)]
pub struct Case {
    belief: Model,
    truth: Model,
    motors: Motors,
    disturbances: Disturbances,
    gravity: Vector3<f64>,
    tail: Continuation,
    dt: f64,
    /// The plant at the push's first step.
    start: ExactPlant,
    /// That step's index.
    start_step: u64,
    /// Steps from the push's start to the end of the scene.
    steps: u64,
    piece_steps: u64,
    /// Pieces of the history.
    pieces: usize,
    follow_steps: u64,
    h0: f64,
}

/// What one run of a case gave.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    cost: f64,
    fell: bool,
}

impl Case {
    /// The push `push` (a disturbance index) of `scene` with `settings`' pieces; the LQR is
    /// the scene's (its first LQR alternative, or the defaults).
    pub fn new(scene: &Scene, settings: &LimitSettings, push: usize) -> Result<Self, String> {
        let spec = scene.spec();
        let push_start = spec
            .disturbances
            .get(push)
            .map(|d| d.start())
            .ok_or_else(|| format!("{}: the scene has no push to catch", scene.source()))?;
        let ControllerSpec::Lqr(lqr) = scene.controller_spec(Some(ControllerKind::Lqr)) else {
            unreachable!("controller_spec returns the kind asked for")
        };
        let dt = spec.dt;
        let lqr = Lqr::<f64>::new(&lqr, &scene.model, spec.reference, dt)
            .map_err(|e| format!("{}: {e}", scene.source()))?;
        let tail = Continuation {
            lqr,
            law: (settings.tail == Tail::Recovery).then(|| default_law(&scene.model)),
        };
        let mut plant = ExactPlant::new(&scene.plant_config()).map_err(|e| e.to_string())?;
        let truth = scene.truth.clone();
        let mut motors = Motors::healthy(&truth.params);
        motors.pwm_levels = spec.actuator.pwm_levels;
        let disturbances = Disturbances::new(&spec.disturbances, &truth, spec.seed, spec.duration)
            .map_err(|v| format!("{}: {}: {}", scene.source(), v.field, v.rule))?;
        let h0 = plant.state().lowest_vertex_height(&truth);
        let mut case = Self {
            belief: scene.model.clone(),
            gravity: truth.gravity_world(),
            truth,
            motors,
            disturbances,
            tail,
            dt,
            start: plant.clone(),
            start_step: 0,
            steps: 0,
            piece_steps: (settings.piece_s / dt).round().max(1.0) as u64,
            pieces: settings.pieces,
            follow_steps: (settings.follow_s / dt).round() as u64,
            h0,
        };
        // Up to the push the LQR holds the cube (at rest upright it does nothing).
        let start_step = (push_start / dt).round() as u64;
        let mut tail = case.tail.clone();
        for step in 0..start_step {
            case.step(&mut plant, &mut tail, step, None);
        }
        case.start = plant;
        case.start_step = start_step;
        case.steps = scene.steps().saturating_sub(start_step);
        Ok(case)
    }

    /// The commands of the variables `z` (three per piece): volts, or currents (A) where the
    /// driver limits the current.
    fn volts(&self, z: &[f64]) -> Vec<Vector3<f64>> {
        let p = &self.truth.params;
        let scale = p.i_max.unwrap_or(p.v_max);
        z.chunks(3)
            .map(|c| Vector3::new(c[0].sin(), c[1].sin(), c[2].sin()) * scale)
            .collect()
    }

    /// One step from `plant`'s state, absolute step `step`: the piece's command when given
    /// (see [`applied`]), else the LQR.
    fn step(
        &self,
        plant: &mut ExactPlant,
        tail: &mut Continuation,
        step: u64,
        volts: Option<Vector3<f64>>,
    ) {
        let state = plant.state();
        let volts = match volts {
            Some(c) => applied(&self.truth, &c, &state.wheel_speed),
            None => tail.volts(&self.belief, self.dt, &state),
        };
        let acting = self.disturbances.at(
            step as f64 * self.dt,
            self.dt,
            &state.q,
            self.motors,
            self.gravity,
        );
        plant.step(&PlantInput {
            volts: acting.motors.apply(&volts),
            motors: acting.motors,
            wrench: acting.wrench,
            impulse: acting.impulse,
            gravity: acting.gravity,
            brake: [0.0; 3],
        });
    }

    /// The recovery law's own history (its defaults, in front of the LQR with tilt-first
    /// saturation) over the pieces, each piece's commands averaged, in z: a start whose run
    /// is close to a controller's, which the search can only improve on.
    fn law_start(&self) -> Vec<f64> {
        let p = &self.truth.params;
        let mut law = Continuation {
            lqr: self.tail.lqr.clone(),
            law: Some(default_law(&self.belief)),
        };
        let mut plant = self.start.clone();
        let mut tail = self.tail.clone();
        let mut sums = vec![Vector3::zeros(); self.pieces];
        for k in 0..self.pieces as u64 * self.piece_steps {
            let state = plant.state();
            let volts = law.volts(&self.belief, self.dt, &state);
            // The command that drives these volts: themselves, or the current they make.
            let command = match p.i_max {
                None => volts,
                Some(i) => ((volts - state.wheel_speed * p.kb) / p.rm).map(|x| x.clamp(-i, i)),
            };
            sums[(k / self.piece_steps) as usize] += command;
            self.step(&mut plant, &mut tail, self.start_step + k, Some(command));
        }
        let scale = p.i_max.unwrap_or(p.v_max);
        sums.iter()
            .flat_map(|s| {
                let c = s / (self.piece_steps as f64 * scale);
                [c.x, c.y, c.z].map(|x| x.clamp(-0.999, 0.999).asin())
            })
            .collect()
    }

    /// The objective's term of one state.
    fn deficit(&self, state: &CubeState) -> f64 {
        let d = (MARGIN * self.h0 - state.lowest_vertex_height(&self.truth)).max(0.0) / self.h0;
        d * d
    }

    /// Runs `volts` (per piece) from piece `from` on, from `plant` there, for `steps` steps
    /// after the push's start, keeping the plant at each piece start in `checkpoints`.
    fn run_from(
        &self,
        volts: &[Vector3<f64>],
        from: usize,
        mut plant: ExactPlant,
        steps: u64,
        mut checkpoints: Option<&mut Vec<(ExactPlant, f64)>>,
        cost_before: f64,
    ) -> Outcome {
        let mut tail = self.tail.clone();
        let mut cost = cost_before;
        let mut fell = false;
        let weight = 1.0 / self.follow_steps.max(1) as f64;
        for k in from as u64 * self.piece_steps..steps {
            let piece = (k / self.piece_steps) as usize;
            if k % self.piece_steps == 0
                && piece < volts.len()
                && let Some(c) = checkpoints.as_deref_mut()
            {
                c.push((plant.clone(), cost));
            }
            let state = plant.state();
            if state.lowest_vertex_height(&self.truth) < 0.0 {
                fell = true;
            }
            if k < self.follow_steps {
                cost += weight * self.deficit(&state);
            } else if fell {
                break;
            }
            self.step(
                &mut plant,
                &mut tail,
                self.start_step + k,
                volts.get(piece).copied(),
            );
        }
        Outcome { cost, fell }
    }

    /// The objective of `z` over `follow_s`.
    fn cost(&self, z: &[f64]) -> Outcome {
        let volts = self.volts(z);
        self.run_from(&volts, 0, self.start.clone(), self.follow_steps, None, 0.0)
    }

    /// Whether the cube stays up under `volts` to the end of the scene.
    pub fn caught(&self, volts: &[Vector3<f64>]) -> bool {
        !self
            .run_from(volts, 0, self.start.clone(), self.steps + 1, None, 0.0)
            .fell
    }

    /// The objective's gradient at `z`: each piece's three differences run from its start.
    fn gradient(&self, z: &[f64]) -> Vec<f64> {
        let volts = self.volts(z);
        let mut checkpoints = Vec::with_capacity(volts.len());
        let base = self.run_from(
            &volts,
            0,
            self.start.clone(),
            self.follow_steps,
            Some(&mut checkpoints),
            0.0,
        );
        (0..z.len())
            .into_par_iter()
            .map(|i| {
                let piece = i / 3;
                let Some((plant, before)) = checkpoints.get(piece) else {
                    return 0.0;
                };
                let mut zi = z[piece * 3..piece * 3 + 3].to_vec();
                zi[i % 3] += FD_STEP;
                let mut v = volts.clone();
                v[piece] = self.volts(&zi)[0];
                let c = self.run_from(&v, piece, plant.clone(), self.follow_steps, None, *before);
                (c.cost - base.cost) / FD_STEP
            })
            .collect()
    }
}

/// The volts of a piece's command at wheel speeds `omega` (rad/s): the command itself where
/// the driver has no current limit; else a current (A), driven as Rm i + Kb Omega within the
/// supply (with volts the current limit's clamp flattens the objective where the search
/// starts, at full voltage, so the search varies what the driver lets through).
fn applied(model: &Model, command: &Vector3<f64>, omega: &Vector3<f64>) -> Vector3<f64> {
    let p = &model.params;
    match p.i_max {
        None => *command,
        Some(_) => (command * p.rm + omega * p.kb).map(|v| v.clamp(-p.v_max, p.v_max)),
    }
}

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

/// The searches of one direction: its sweep scene at any push, the settings, the starts.
pub struct Search<'a> {
    /// The scene with the push set to a magnitude, N.
    pub scene_at: &'a (dyn Fn(f64) -> Result<Scene, String> + Sync),
    /// How hard to try.
    pub settings: LimitSettings,
    /// Push direction, degrees from world x (for the starts and the report).
    pub azimuth_deg: f64,
    /// Push duration, s (for the 1-D references).
    pub duration_s: f64,
    /// The push's disturbance index.
    pub push: usize,
    /// Hears of each push tried: (azimuth deg, push N, whether a witness was found).
    pub tried: Option<&'a (dyn Fn(f64, f64, bool) + Sync)>,
}

impl Search<'_> {
    /// The open-loop starts in z: every motor against the tilt (yaw free), then the torque
    /// along the tilt axis (zero yaw), then perturbations of the first.
    fn starts(&self, model: &Model) -> Vec<Vec<f64>> {
        let n = self.settings.pieces;
        let az = crate::model::frames::to_rad(self.azimuth_deg);
        let axis = Vector3::z().cross(&Vector3::new(az.cos(), az.sin(), 0.0));
        let c = model.a.transpose() * axis;
        let largest = c.amax().max(1e-12);
        let asin = |f: f64| f.clamp(-START_FRACTION, START_FRACTION).asin();
        let yaw_free: Vec<f64> = (0..n)
            .flat_map(|_| {
                c.iter()
                    .map(|cj| asin(START_FRACTION * cj.signum()))
                    .collect::<Vec<_>>()
            })
            .collect();
        let zero_yaw: Vec<f64> = (0..n)
            .flat_map(|_| {
                c.iter()
                    .map(|cj| asin(START_FRACTION * cj / largest))
                    .collect::<Vec<_>>()
            })
            .collect();
        let mut starts = vec![yaw_free.clone(), zero_yaw];
        let mut rng = Stream::new(self.azimuth_deg.to_bits(), 0);
        while starts.len() < self.settings.starts.max(1) {
            starts.push(
                yaw_free
                    .iter()
                    .map(|z| z + 0.6 * (rng.uniform() - 0.5))
                    .collect(),
            );
        }
        starts.truncate(self.settings.starts.max(1));
        starts
    }

    /// A witness for a push of `force` N, searched from `warm` first (if any).
    fn witness(
        &self,
        force: f64,
        warm: Option<&Vec<f64>>,
        evaluations: &std::sync::atomic::AtomicU64,
    ) -> Result<Option<Vec<f64>>, String> {
        let scene = (self.scene_at)(force)?;
        let case = Case::new(&scene, &self.settings, self.push)?;
        let starts = warm
            .cloned()
            .into_iter()
            .chain(std::iter::once(case.law_start()))
            .chain(self.starts(&scene.truth));
        for z0 in starts {
            let z = optimise(&case, z0, self.settings.iterations, evaluations);
            evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if case.caught(&case.volts(&z)) {
                if let Some(tried) = self.tried {
                    tried(self.azimuth_deg, force, true);
                }
                return Ok(Some(z));
            }
        }
        if let Some(tried) = self.tried {
            tried(self.azimuth_deg, force, false);
        }
        Ok(None)
    }

    /// A witness (commands per piece, as a report holds them) for a push of `force` N,
    /// searched from `warm` (the same) first: the history optimised near a shipped limit.
    pub fn witness_near(
        &self,
        force: f64,
        warm: &[[f64; 3]],
    ) -> Result<Option<Vec<[f64; 3]>>, String> {
        let scene = (self.scene_at)(force)?;
        let p = &scene.truth.params;
        let scale = p.i_max.unwrap_or(p.v_max);
        let z: Vec<f64> = warm
            .iter()
            .flatten()
            .map(|c| (c / scale).clamp(-1.0, 1.0).asin())
            .collect();
        let evaluations = std::sync::atomic::AtomicU64::new(0);
        let case = Case::new(&scene, &self.settings, self.push)?;
        Ok(self
            .witness(force, Some(&z), &evaluations)?
            .map(|z| case.volts(&z).iter().map(|v| [v.x, v.y, v.z]).collect()))
    }

    /// The limit of this direction.
    pub fn run(&self) -> Result<DirectionLimit, String> {
        let scene = (self.scene_at)(1.0)?;
        let capture = Capture::new(&scene.truth, crate::model::frames::to_rad(self.azimuth_deg));
        let zero_yaw_n = capture.limit(self.duration_s, Form::ZeroYaw);
        let yaw_free_n = capture.limit(self.duration_s, Form::YawFree);
        let evaluations = std::sync::atomic::AtomicU64::new(0);
        let tol = self.settings.tolerance_n;
        let mut f = zero_yaw_n.max(1.0);
        let mut lo: Option<(f64, Vec<f64>)> = None;
        let mut hi: Option<f64> = None;
        // Bracket: up by 10 % from a witnessed push, down from a missed one.
        while lo.is_none() || hi.is_none() {
            let warm = lo.as_ref().map(|(_, z)| z);
            match self.witness(f, warm, &evaluations)? {
                Some(z) => {
                    lo = Some((f, z));
                    f *= 1.1;
                }
                None => {
                    hi = Some(f);
                    if f < tol {
                        break;
                    }
                    f /= 1.1;
                }
            }
            if lo.is_some() && hi.is_some_and(|h| h <= lo.as_ref().map_or(0.0, |l| l.0)) {
                hi = None;
            }
        }
        let (mut lo, mut hi) = (lo.unwrap_or((0.0, Vec::new())), hi.unwrap_or(f));
        while hi - lo.0 > tol {
            let mid = 0.5 * (lo.0 + hi);
            // Below the spacing of the numbers there the interval no longer shrinks.
            if mid <= lo.0 || mid >= hi {
                break;
            }
            match self.witness(mid, Some(&lo.1), &evaluations)? {
                Some(z) => lo = (mid, z),
                None => hi = mid,
            }
        }
        let case = Case::new(&(self.scene_at)(lo.0)?, &self.settings, self.push)?;
        let current = case.truth.params.i_max.is_some();
        let witness: Vec<[f64; 3]> = case.volts(&lo.1).iter().map(|v| [v.x, v.y, v.z]).collect();
        Ok(DirectionLimit {
            azimuth_deg: self.azimuth_deg,
            zero_yaw_n,
            yaw_free_n,
            optimised_n: lo.0,
            missed_n: hi,
            witness_v: if current { Vec::new() } else { witness.clone() },
            witness_a: if current { witness } else { Vec::new() },
            evaluations: evaluations.into_inner(),
        })
    }
}

/// L-BFGS from `z0` for at most `iterations` iterations (and 4 objective calls per
/// iteration); the best point the objective was asked about (`z0` if none).
fn optimise(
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

/// The limits of every direction of a limit sweep over a push's azimuth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LimitReport {
    /// The sweep's file stem.
    pub sweep: String,
    /// The path of the push's magnitude the sweep searches.
    pub path: String,
    /// Push duration, s.
    pub duration_s: f64,
    /// How hard the search tried.
    pub settings: LimitSettings,
    /// What it was computed for (see [`basis`]); a sweep that takes the report as its
    /// `reference` must have the same.
    #[serde(default, skip_serializing_if = "Basis::is_empty")]
    pub basis: Basis,
    /// Per direction, in the sweep's order.
    pub directions: Vec<DirectionLimit>,
}

/// The push a limit sweep searches: its disturbance index, the azimuth axis, the directions.
pub struct PushAxes {
    /// The disturbance index of the push.
    pub push: usize,
    /// The azimuth axis's values, degrees, with a trial of each.
    pub directions: Vec<(f64, crate::experiment::sweep::Trial)>,
    /// Push duration, s.
    pub duration_s: f64,
}

/// The disturbance index K of a path `disturbances[K].force.magnitude`.
pub fn push_index(path: &str) -> Option<usize> {
    path.strip_prefix("disturbances[")
        .and_then(|p| p.strip_suffix("].force.magnitude"))
        .and_then(|k| k.parse::<usize>().ok())
}

/// The push of `sweep`, or why it is not a limit sweep over one push's azimuth (as (field,
/// rule)).
pub fn push_axes(sweep: &crate::experiment::sweep::Sweep) -> Result<PushAxes, (String, String)> {
    use crate::sim::DisturbanceSpec;
    let refuse = |field: &str, rule: &str| Err((field.to_string(), rule.to_string()));
    let Some(limit) = &sweep.spec.limit else {
        return refuse(
            "limit",
            "the capture limit needs a limit sweep over a push's magnitude",
        );
    };
    let Some(index) = push_index(&limit.path) else {
        return refuse("limit.path", "must be disturbances[K].force.magnitude");
    };
    let azimuth = format!("disturbances[{index}].force.azimuth_deg");
    let axes = &sweep.spec.axes;
    if axes.len() != 1 || axes[0].path != azimuth {
        return refuse("axes", &format!("must be one axis, over `{azimuth}`"));
    }
    let duration_s = match sweep.base.spec().disturbances.get(index) {
        Some(DisturbanceSpec::Push { duration, .. }) => *duration,
        _ => {
            return refuse(
                "limit.path",
                &format!("disturbances[{index}] is not a push"),
            );
        }
    };
    let first = sweep.design().controllers()[0];
    let directions = (0..sweep.trials())
        .map(|k| sweep.trial(k))
        .filter(|t| t.controller == first && t.sample == 0)
        .filter_map(|t| Some((t.values[0].number()?, t)))
        .collect();
    Ok(PushAxes {
        push: index,
        directions,
        duration_s,
    })
}

/// What a limit search tells as it goes.
#[derive(Clone, Copy)]
pub struct Progress<'a> {
    /// Hears of each direction as it ends.
    pub direction: &'a (dyn Fn(&DirectionLimit) + Sync),
    /// Hears of each push tried: (azimuth deg, push N, whether a witness was found).
    pub tried: Option<&'a (dyn Fn(f64, f64, bool) + Sync)>,
}

impl LimitReport {
    /// Searches every direction of `axes` (those in `only`, when given) that `kept` (found
    /// before, by the same search) does not hold, in parallel; the report holds both, in the
    /// sweep's order.
    pub fn of(
        sweep: &crate::experiment::sweep::Sweep,
        axes: &PushAxes,
        settings: LimitSettings,
        only: Option<&[f64]>,
        kept: &[DirectionLimit],
        progress: Progress<'_>,
    ) -> Result<Self, String> {
        let same = |a: f64, b: f64| (a - b).abs() < 1e-9;
        let chosen: Vec<_> = axes
            .directions
            .iter()
            .filter(|(az, _)| only.is_none_or(|o| o.iter().any(|x| same(*x, *az))))
            .filter(|(az, _)| !kept.iter().any(|k| same(k.azimuth_deg, *az)))
            .collect();
        let found = chosen
            .par_iter()
            .map(|(az, trial)| {
                let scene_at = |f: f64| sweep.scene_with(trial, Some(f));
                let limit = Search {
                    scene_at: &scene_at,
                    settings,
                    azimuth_deg: *az,
                    duration_s: axes.duration_s,
                    push: axes.push,
                    tried: progress.tried,
                }
                .run()?;
                (progress.direction)(&limit);
                Ok(limit)
            })
            .collect::<Result<Vec<_>, String>>()?;
        let mut report = Self::empty(sweep, axes, settings);
        report.directions = kept.iter().chain(&found).cloned().collect();
        report.sort(axes);
        Ok(report)
    }

    /// The directions in the order of the sweep's azimuth axis.
    pub fn sort(&mut self, axes: &PushAxes) {
        let place = |az: f64| {
            axes.directions
                .iter()
                .position(|(a, _)| (a - az).abs() < 1e-9)
                .unwrap_or(usize::MAX)
        };
        self.directions.sort_by_key(|d| place(d.azimuth_deg));
    }

    /// The report of `sweep` with no direction yet.
    pub fn empty(
        sweep: &crate::experiment::sweep::Sweep,
        axes: &PushAxes,
        settings: LimitSettings,
    ) -> Self {
        Self {
            sweep: sweep.name.clone(),
            path: sweep
                .spec
                .limit
                .as_ref()
                .map(|l| l.path.clone())
                .unwrap_or_default(),
            duration_s: axes.duration_s,
            settings,
            basis: basis(&sweep.base, axes.push),
            directions: Vec::new(),
        }
    }

    /// Why this report cannot be continued as the search `other` (same sweep and push, same
    /// settings, computed for the same cube and push), if it cannot; a report written before
    /// reports carried their basis is continued on the rest alone, and gets `other`'s.
    pub fn continues_as(&self, other: &LimitReport) -> Result<(), String> {
        if self.path != other.path {
            return Err(format!(
                "it is the limit of `{}`, not `{}`",
                self.path, other.path
            ));
        }
        if self.settings != other.settings {
            return Err(format!(
                "it was searched with other settings ({}), not {}",
                settings_text(&self.settings),
                settings_text(&other.settings)
            ));
        }
        if !self.basis.is_empty() {
            differs(&self.basis, &other.basis)?;
        }
        Ok(())
    }
}

/// The settings as the command line gives them.
fn settings_text(s: &LimitSettings) -> String {
    format!(
        "--pieces {} --piece-ms {} --starts {} --iterations {} --tolerance {} --tail {}",
        s.pieces,
        crate::format::num(s.piece_s * 1e3),
        s.starts,
        s.iterations,
        crate::format::num(s.tolerance_n),
        match s.tail {
            Tail::Lqr => "lqr",
            Tail::Recovery => "recovery",
        }
    )
}

/// What a limit was computed for: the fields of the scene that set it, by path, as the scene
/// writes them (the true cube's parameters with its supply `v_max` and current limit `i_max`,
/// the model the tail's LQR is designed for and its settings, the step, the duration, the
/// start, the PWM, and the push but for its magnitude and direction; the search runs on the
/// exact plant with the true state, no sensing and no delay, whatever the sweep's plant).
pub type Basis = std::collections::BTreeMap<String, serde_json::Value>;

/// The basis of `scene`'s limit for push `push` (a disturbance index).
pub fn basis(scene: &Scene, push: usize) -> Basis {
    let spec = scene.spec();
    let mut out = Basis::new();
    let mut put = |prefix: &str, v: serde_json::Value| flatten(prefix, v, &mut out);
    put(
        "params",
        serde_json::to_value(scene.truth.params).unwrap_or_default(),
    );
    // The tail after the pieces: the scene's LQR, designed for the model it believes.
    put(
        "belief",
        serde_json::to_value(scene.model.params).unwrap_or_default(),
    );
    put(
        "lqr",
        serde_json::to_value(scene.controller_spec(Some(ControllerKind::Lqr))).unwrap_or_default(),
    );
    put("dt", spec.dt.into());
    put("duration", spec.duration.into());
    put(
        "initial",
        serde_json::to_value(spec.initial).unwrap_or_default(),
    );
    put(
        "actuator.pwm_levels",
        serde_json::to_value(spec.actuator.pwm_levels).unwrap_or_default(),
    );
    if let Some(crate::sim::DisturbanceSpec::Push {
        start,
        duration,
        frame,
        at,
        ..
    }) = spec.disturbances.get(push)
    {
        let d = format!("disturbances[{push}]");
        put(&format!("{d}.start"), (*start).into());
        put(&format!("{d}.duration"), (*duration).into());
        put(
            &format!("{d}.frame"),
            serde_json::to_value(frame).unwrap_or_default(),
        );
        put(
            &format!("{d}.at"),
            serde_json::to_value(at).unwrap_or_default(),
        );
    }
    out
}

/// `v`'s leaves under `prefix` (objects by field; arrays and others whole).
fn flatten(prefix: &str, v: serde_json::Value, out: &mut Basis) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                flatten(&format!("{prefix}.{k}"), v, out);
            }
        }
        v => {
            out.insert(prefix.to_string(), v);
        }
    }
}

/// The fields where `found` (what a limit was computed for) differs from `wanted` (the scene
/// it is put to), numbers to 1 part in 10^9, the true cube's first.
pub fn differs(found: &Basis, wanted: &Basis) -> Result<(), String> {
    fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        use serde_json::Value;
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
                _ => x == y,
            },
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
            }
            (a, b) => a == b,
        }
    }
    let text = |v: Option<&serde_json::Value>| {
        v.map(|v| v.to_string())
            .unwrap_or_else(|| "(not set)".into())
    };
    let mut keys: Vec<&String> = found.keys().chain(wanted.keys()).collect();
    keys.sort_by_key(|k| (!k.starts_with("params."), k.as_str()));
    keys.dedup();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| !matches!((found.get(*k), wanted.get(*k)), (Some(a), Some(b)) if same(a, b)))
        .map(|k| {
            format!(
                "`{k}` = {} (the scene: {})",
                text(found.get(k)),
                text(wanted.get(k))
            )
        })
        .collect();
    match differing.len() {
        0 => Ok(()),
        n => Err(format!(
            "it was computed for {}{}",
            differing[..n.min(4)].join(", "),
            if n > 4 {
                format!(" and {} more", n - 4)
            } else {
                String::new()
            }
        )),
    }
}

impl LimitReport {
    /// One row per direction: the 1-D references, the optimised limit and the push missed.
    pub fn table(&self) -> crate::record::table::Table {
        use crate::record::table::{Align::Right, Table};
        let mut t = Table::new(
            format!(
                "capture limit of {} ({} s push; {} pieces of {} ms, {} starts)",
                self.sweep,
                crate::format::num(self.duration_s),
                self.settings.pieces,
                crate::format::num(self.settings.piece_s * 1e3),
                self.settings.starts
            ),
            &[
                ("azimuth (deg)", Right),
                ("1-D zero yaw (N)", Right),
                ("1-D yaw free (N)", Right),
                ("optimised (N)", Right),
                ("missed (N)", Right),
                ("runs", Right),
            ],
        );
        for d in &self.directions {
            t.row(vec![
                crate::format::num(d.azimuth_deg),
                format!("{:.2}", d.zero_yaw_n),
                format!("{:.2}", d.yaw_free_n),
                format!("{:.2}", d.optimised_n),
                format!("{:.2}", d.missed_n),
                d.evaluations.to_string(),
            ]);
        }
        t
    }
}

/// The rig of `scene` (its push at the witnessed magnitude or any other) on the exact plant
/// with the witness `witness` (volts, or currents with a current limit, per piece of `piece_s`
/// s from the start of push `push`) replayed open loop, then the scene's LQR with tilt-first
/// saturation (behind the recovery law for [`Tail::Recovery`]): the search's own set-up, built
/// the way every run is built, to check a witness independently.
pub fn replay(
    scene: &Scene,
    push: usize,
    witness: &[[f64; 3]],
    piece_s: f64,
    tail: Tail,
) -> Result<crate::sim::Rig, crate::error::Error> {
    use crate::control::{Handover, OpenLoop, OpenLoopSettings, VoltageSegment};
    use crate::experiment::rig::{self, RigRequest};
    let start = scene
        .spec()
        .disturbances
        .get(push)
        .map_or(0.0, |d| d.start());
    let mut rig = rig::build(
        scene,
        &RigRequest {
            plant: Some(crate::plant::PlantKind::Exact),
            controller: Some(scene.controller_spec(Some(ControllerKind::Lqr))),
            ..RigRequest::default()
        },
    )?;
    let schedule = OpenLoopSettings {
        volts: [0.0; 3],
        schedule: witness
            .iter()
            .enumerate()
            .map(|(k, v)| VoltageSegment {
                from: start + k as f64 * piece_s,
                volts: *v,
            })
            .collect(),
    };
    let first: Box<dyn Controller> = match scene.truth.params.i_max {
        None => Box::new(OpenLoop::new(schedule)),
        Some(_) => Box::new(Currents {
            schedule,
            model: scene.truth.clone(),
        }),
    };
    let until = start + witness.len() as f64 * piece_s;
    let mut then = std::mem::replace(
        &mut rig.controller,
        Box::new(OpenLoop::new(Default::default())),
    );
    if tail == Tail::Recovery {
        let law = crate::control::RecoverySettings::default();
        then = Box::new(crate::control::Recovery::<f64>::new(
            &law,
            &scene.model,
            then,
        ));
    }
    rig.controller = Box::new(Handover::new(first, start, until, then));
    rig.saturation = Saturation::TiltFirst;
    Ok(rig)
}

/// A schedule of currents (A, in an open-loop schedule's volts fields), driven as the search
/// drives them ([`applied`]).
struct Currents {
    schedule: crate::control::OpenLoopSettings,
    model: Model,
}

impl Controller for Currents {
    fn name(&self) -> &'static str {
        "currents"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        let i = self.schedule.volts_at(measured.t);
        Command::Volts(applied(&self.model, &i, &measured.wheel_speed))
    }
}
