//! One push ready to be caught: the exact plant from the push's first step, the history's
//! pieces, the LQR (behind the recovery law) that takes over, the objective and its gradient.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::control::allocation;
use crate::control::{Command, Controller, ControllerKind, ControllerSpec, Lqr, Saturation};
use crate::model::motor::Motors;
use crate::model::{CubeState, Model};
use crate::plant::exact::ExactPlant;
use crate::plant::{Plant, PlantInput};
use crate::scene::Scene;
use crate::sim::Disturbances;

use super::{LimitSettings, Tail};

/// Fraction of full voltage the open-loop starts use (inside the range, where sin has slope).
pub(super) const START_FRACTION: f64 = 0.95;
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
    pub(super) fn volts(&mut self, belief: &Model, dt: f64, state: &CubeState) -> Vector3<f64> {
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
            .and_then(|l| l.update(&crate::control::law::reading::<f64>(state, dt)));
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
    pub(super) truth: Model,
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
pub(super) struct Outcome {
    pub(super) cost: f64,
    pub(super) fell: bool,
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
    pub(super) fn volts(&self, z: &[f64]) -> Vec<Vector3<f64>> {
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
    pub(super) fn law_start(&self) -> Vec<f64> {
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
    pub(super) fn cost(&self, z: &[f64]) -> Outcome {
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
    pub(super) fn gradient(&self, z: &[f64]) -> Vec<f64> {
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
pub(super) fn applied(model: &Model, command: &Vector3<f64>, omega: &Vector3<f64>) -> Vector3<f64> {
    let p = &model.params;
    match p.i_max {
        None => *command,
        Some(_) => (command * p.rm + omega * p.kb).map(|v| v.clamp(-p.v_max, p.v_max)),
    }
}
