//! One environment's cube: a scene's rig stepped one control period at a time with the
//! agent's volts (and brakes), through the same loop, sensors, drivers and disturbances as
//! every run of the simulator. Pure Rust: the Python classes only move arrays in and out.

use nalgebra::Vector3;

use cubli::control::{ControllerKind, ControllerSpec};
use cubli::experiment::rig::{self, RigRequest};
use cubli::experiment::sweep::{self, AxisValue};
use cubli::model::{Balance, CubeState, field};
use cubli::plant::BuildError;
use cubli::record::viewer::RerunRecorder;
use cubli::scene::{Scene, SceneError};
use cubli::sensing::Raw;
use cubli::sim::{self, Ending, External, Observer, Rig, StepRecord, Stepper};

use crate::observe::{Observe, Seen};

/// A brake channel above this engages its brake: a policy's action near 0 (a deterministic
/// policy's mean early in learning) leaves the brakes off.
pub const BRAKE_ON: f64 = 0.5;

/// What a reset draws of the start, about the scene's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// alpha and beta uniform within +-`init_deg` (`initial.attitude_deg`).
    Attitude,
    /// The angle about the edge uniform within +-`init_deg` (`initial.pose`, an `Edge`).
    EdgeAngle,
    /// Nothing: every episode starts where the scene does.
    Fixed,
}

/// One environment's task: the one home of its settings, which Python reads (`TASKS`).
#[derive(Debug, Clone, Copy)]
pub struct TaskKind {
    /// The name Python passes.
    pub name: &'static str,
    /// Its default scene (`scenes/gym/<scene>.ron`, embedded).
    pub scene: &'static str,
    /// The balance error that costs the whole step's reward, deg.
    pub error_scale_deg: f64,
    /// The scaled observation's angle scale theta_s, deg: the reward's error scale where that
    /// is an angle, a quarter turn (a roll onto the next face) for a walk. Must be above 0.
    pub angle_scale_deg: f64,
    /// Whether the action has three brake channels after the three volts.
    pub brakes: bool,
    /// The controller whose action is the baseline.
    pub baseline: ControllerKind,
    /// What a reset draws of the start.
    pub start: Start,
    /// The default reach of that draw, deg.
    pub init_deg: f64,
    /// A walk: the target lies this many sides along +x_W from the centre's start, and the
    /// reward's error is the centre's floor distance from it (its scale the start's distance);
    /// 0 for the balancing tasks.
    pub reach_sides: f64,
}

impl TaskKind {
    /// Balancing on the corner (Balance-v0).
    pub const BALANCE: TaskKind = TaskKind {
        name: "balance",
        scene: "balance",
        error_scale_deg: 10.0,
        angle_scale_deg: 10.0,
        brakes: false,
        baseline: ControllerKind::Lqr,
        start: Start::Attitude,
        init_deg: 5.0,
        reach_sides: 0.0,
    };

    /// Every task.
    pub const ALL: [TaskKind; 5] = [
        Self::BALANCE,
        TaskKind {
            name: "edge-balance",
            scene: "edge-balance",
            error_scale_deg: 10.0,
            angle_scale_deg: 10.0,
            brakes: false,
            baseline: ControllerKind::Lqr,
            start: Start::EdgeAngle,
            init_deg: 3.0,
            reach_sides: 0.0,
        },
        TaskKind {
            name: "jump-up",
            scene: "jump-up",
            // Lying on a face: the main diagonal 54.7 deg from the vertical.
            error_scale_deg: 54.735_610_317_245_346,
            angle_scale_deg: 54.735_610_317_245_346,
            brakes: true,
            baseline: ControllerKind::JumpUp,
            start: Start::Fixed,
            init_deg: 0.0,
            reach_sides: 0.0,
        },
        TaskKind {
            name: "fall",
            scene: "fall",
            // Balanced on the corner the cube is 35.3 deg from the edge balance it is to reach.
            error_scale_deg: 40.0,
            angle_scale_deg: 40.0,
            brakes: false,
            baseline: ControllerKind::Fall,
            start: Start::Attitude,
            init_deg: 1.0,
            reach_sides: 0.0,
        },
        TaskKind {
            name: "walk",
            scene: "walk",
            // Unused: the error is a distance, its scale the start's distance from the target.
            error_scale_deg: 0.0,
            angle_scale_deg: 90.0,
            brakes: true,
            baseline: ControllerKind::Walk,
            start: Start::Fixed,
            init_deg: 0.0,
            reach_sides: 4.0,
        },
    ];

    /// The task called `name`.
    pub fn named(name: &str) -> Option<TaskKind> {
        Self::ALL.into_iter().find(|t| t.name == name)
    }
}

/// What is asked of the agent, and how it is scored.
#[derive(Debug, Clone)]
pub struct Task {
    /// The scene each episode starts from (its fields set anew at every reset).
    pub scene: Scene,
    /// Its spec as JSON, where each reset's fields are set.
    pub json: serde_json::Value,
    /// What the agent is given.
    pub observe: Observe,
    /// Whether the action has three brake channels after the three volts (the jump-up).
    pub brakes: bool,
    /// The balance error that costs the whole step's reward, rad (m for a walk).
    pub error_scale: f64,
    /// The controller whose action [`Cube::baseline_action`] gives.
    pub baseline: ControllerKind,
    /// A walk's target, in sides along +x_W from the centre's start (0: a balancing task).
    pub reach_sides: f64,
    /// The weights of the shaping terms in the reward (0: the reward as documented, unshaped).
    pub shaping: Shaping,
}

impl Task {
    /// Length of an action.
    pub fn action_len(&self) -> usize {
        if self.brakes { 6 } else { 3 }
    }
}

/// What one step did, for `info`.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepInfo {
    /// s
    pub t: f64,
    /// rad
    pub tilt: f64,
    /// Distance from the balance (tilt for the corner, |theta| for an edge, off lying flat
    /// for a walk), rad.
    pub balance_error: f64,
    /// A walk: the centre's floor distance from its target, m (0 for the other tasks).
    pub target_distance: f64,
    /// rad/s
    pub wheel_speed: [f64; 3],
    /// A, over the last physics step.
    pub current: [f64; 3],
    /// V applied over the last physics step.
    pub volts: [f64; 3],
    /// Bit k set while the scene's disturbance k acts.
    pub active: u64,
    /// The reward's balance term, 1 - min(e / e_ref, 1)^2 (0 before the first step).
    pub reward_balance: f64,
    /// The reward's effort term, -0.001 mean(c^2) (0 before the first step).
    pub reward_effort: f64,
    /// The angle between the vertical and where it points at the nearest edge balance on an
    /// edge through O, rad: how far the cube is from balancing on an edge.
    pub edge_error: f64,
    /// A shaping term, 1 - min(edge_error / 45 deg, 1)^2 (45 deg: lying on a face): 1 on an
    /// edge balance, 0 on a face; in the reward with the weight `Shaping::edge`.
    pub reward_edge: f64,
    /// A shaping term, 1 - min(tilt / 10 deg, 1)^2 (Balance-v0's balance term): 1 balanced on
    /// the corner, 0 beyond 10 deg; in the reward with the weight `Shaping::corner`.
    pub reward_corner: f64,
}

/// The weights of the shaping terms the reward adds.
#[derive(Debug, Clone, Copy, Default)]
pub struct Shaping {
    /// Of `reward_edge`.
    pub edge: f64,
    /// Of `reward_corner`.
    pub corner: f64,
}

/// `reward_corner`'s scale: Balance-v0's e_ref, rad (the balance term of that task).
pub fn corner_error_scale() -> f64 {
    cubli::model::frames::to_rad(TaskKind::BALANCE.error_scale_deg)
}

/// `reward_edge`'s scale: a face lies 45 deg from the edge balances on its edges, rad.
pub const EDGE_ERROR_SCALE: f64 = std::f64::consts::FRAC_PI_4;

/// Keeps the last record.
#[derive(Default)]
struct Last(Option<StepRecord>);

impl Observer for Last {
    fn observe(&mut self, _: &cubli::model::Model, record: &StepRecord) -> std::io::Result<()> {
        self.0 = Some(*record);
        Ok(())
    }
}

/// One episode in progress.
pub struct Cube {
    scene: Scene,
    rig: Rig,
    stepper: Stepper,
    measured: CubeState,
    last: Last,
    recorder: Option<RerunRecorder>,
    ended: Option<Ending>,
    started_fallen: bool,
    balance: Balance,
    error_scale: f64,
    /// A walk's target, the centre's floor position (x, y in W), m.
    target: Option<[f64; 2]>,
    observe: Observe,
    brakes: bool,
    brake_torque: f64,
    /// The baseline controller's kind until it is built into the rig.
    baseline: Option<ControllerKind>,
    info: StepInfo,
    /// The vertical in B at the balance on each edge through O.
    edge_up: [Vector3<f64>; 3],
    shaping: Shaping,
}

impl Cube {
    /// A new episode of `task` with `fields` set (paths as sweeps take them) and `seed` as the
    /// scene's seed (its sensors' noise, its random disturbances).
    pub fn new(task: &Task, fields: &[(String, AxisValue)], seed: u64) -> Result<Self, SceneError> {
        let scene = match start_only(fields) {
            // Only the start and the seed change (the resets' usual case): no trip through the
            // spec's JSON form and its whole validation.
            Some((attitude, edge)) => task.scene.with_start(attitude, edge, seed)?,
            None => {
                let all: Vec<(&str, AxisValue)> = fields
                    .iter()
                    .map(|(p, v)| (p.as_str(), v.clone()))
                    .collect();
                sweep::with_fields_on(&task.scene, task.json.clone(), &all, Some(seed))?
            }
        };
        Self::of_scene(task, scene)
    }

    fn of_scene(task: &Task, scene: Scene) -> Result<Self, SceneError> {
        // No controller until the baseline is asked for: its design (an LQR's Riccati
        // iteration) would cost more than the rest of a reset.
        let request = RigRequest {
            controller: Some(ControllerSpec::default()),
            ..RigRequest::default()
        };
        let mut rig = rig::build(&scene, &request).map_err(|e| match e {
            cubli::error::Error::Scene(s) => s,
            // The plant is built from the truth: the true parameters where the scene has any.
            cubli::error::Error::Build(b @ BuildError::MassSplit(_)) => {
                let truth = scene.spec().true_params != Default::default();
                let field = if truth { "true_params" } else { "params" };
                scene.error_at(field, b.to_string())
            }
            cubli::error::Error::Build(b) => scene.error_at("support", b.to_string()),
            e => scene.error_at("controller", e.to_string()),
        })?;
        // Episodes end by the fall rule or by the caller's step limit, not by the scene's
        // duration or rest.
        rig.options.steps = u64::MAX;
        rig.options.stop_at_rest = false;
        let mut stepper = Stepper::default();
        let measured = stepper
            .sense(&mut rig)
            .map_err(|e| scene.error_at("initial", format!("the initial state is {}", e.name())))?;
        // A cube that starts on a face (the jump-up) has not fallen by lying there.
        let started_fallen = rig.options.support.fallen(&rig.truth, &rig.plant.state());
        let brake_torque = scene.spec().actuator.brake.map(|b| b.torque).unwrap_or(0.0);
        let reach = task.reach_sides * scene.truth().side;
        let target = (reach > 0.0).then(|| {
            let c = rig.plant.state().com_position(&rig.truth);
            [c.x + reach, c.y]
        });
        let mut cube = Self {
            balance: scene.balance(),
            stepper,
            measured,
            last: Last::default(),
            recorder: None,
            ended: None,
            started_fallen,
            error_scale: target.map_or(task.error_scale, |_| reach),
            target,
            observe: task.observe,
            brakes: task.brakes,
            brake_torque,
            baseline: Some(task.baseline),
            info: StepInfo::default(),
            edge_up: cubli::model::support::Wheel::ALL.map(|w| {
                cubli::model::support::edge_balance(&rig.truth, w)
                    .inverse_transform_vector(&Vector3::z())
            }),
            shaping: task.shaping,
            scene,
            rig,
        };
        cube.info = cube.info_at(&cube.rig.plant.state());
        Ok(cube)
    }

    /// Records every physics step of the episode to `recorder` from now on.
    pub fn record(
        &mut self,
        recording: &cubli::experiment::RecordingRequest,
    ) -> Result<(), String> {
        let r = cubli::experiment::rerun_recorder(
            &self.scene,
            recording,
            ControllerKind::Custom("agent"),
            &self.rig,
        )
        .map_err(|e| e.to_string())?;
        self.recorder = Some(r);
        Ok(())
    }

    /// Ends the recording, if there is one, and returns where it went.
    pub fn finish_recording(&mut self) -> Option<std::path::PathBuf> {
        let mut r = self.recorder.take()?;
        let outcome = sim::Outcome {
            ending: self.ended.unwrap_or(Ending::Completed),
            steps: self.stepper.step(),
            final_state: self.rig.plant.state(),
        };
        let _ = r.finish(&self.rig.truth, &outcome);
        r.saved.clone()
    }

    /// The scene of this episode.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Applies `action` (in [-1, 1], scaled to the supply; brake channels engage above
    /// [`BRAKE_ON`])
    /// for one control period; returns the reward and whether the episode ended.
    pub fn step(&mut self, action: &[f32]) -> (f64, bool) {
        if self.ended.is_some() {
            return (0.0, true);
        }
        let v_max = self.rig.truth.params.v_max;
        let a = |k: usize| clipped(action[k]);
        let mut external = External {
            volts: Vector3::new(a(0), a(1), a(2)) * v_max,
            brakes: [0.0; 3],
            modes: Default::default(),
        };
        if self.brakes {
            for k in 0..3 {
                external.brakes[k] = if a(3 + k) > BRAKE_ON {
                    self.brake_torque
                } else {
                    0.0
                };
            }
        }
        let mut recorder_failed = false;
        {
            let mut observers: Vec<&mut dyn Observer> = vec![&mut self.last];
            if let Some(r) = self.recorder.as_mut() {
                observers.push(r);
            }
            loop {
                match self
                    .stepper
                    .act(&mut self.rig, Some(&external), &mut observers)
                {
                    Ok(Some(end)) => {
                        self.ended = Some(end);
                        break;
                    }
                    Ok(None) => {}
                    Err(_) => {
                        // Only the recorder fails; the episode goes on without it.
                        recorder_failed = true;
                        observers.truncate(1);
                    }
                }
                match self.stepper.sense(&mut self.rig) {
                    Ok(m) => self.measured = m,
                    Err(end) => {
                        self.ended = Some(end);
                        break;
                    }
                }
                if self.stepper.controls(&self.rig) {
                    break;
                }
            }
        }
        if recorder_failed {
            self.recorder = None;
        }
        let state = self.rig.plant.state();
        let fell = self.rig.options.stop_when_fallen
            && !self.started_fallen
            && self.rig.options.support.fallen(&self.rig.truth, &state);
        if fell && self.ended.is_none() {
            self.ended = Some(Ending::Fell { t: state.t });
        }
        self.info = self.info_at(&state);
        // A walk is scored by how near its target the centre is, the others by the balance.
        let e = match self.target {
            Some(_) => self.info.target_distance,
            None => self.info.balance_error,
        };
        let effort: f64 = action.iter().map(|x| effort(*x)).sum::<f64>() / action.len() as f64;
        // Bounded below by the effort term: staying up never scores less than falling.
        let (balance, effort) = (nearness(e, self.error_scale), -1e-3 * effort);
        let edge = nearness(self.info.edge_error, EDGE_ERROR_SCALE);
        let corner = nearness(self.info.tilt, corner_error_scale());
        self.info.reward_balance = balance;
        self.info.reward_effort = effort;
        self.info.reward_edge = edge;
        self.info.reward_corner = corner;
        let reward = if state.is_finite() {
            balance + effort + self.shaping.edge * edge + self.shaping.corner * corner
        } else {
            -1.0
        };
        (reward, self.ended.is_some())
    }

    /// The observation at the current state.
    pub fn observation(&self, out: &mut [f32]) {
        // Without raw readings (no `sensors`; refused when the cubes are made) the measured
        // state is given.
        let (fields, raw, angles) = match (self.observe, self.rig.sensor.raw()) {
            (Observe::Raw, Some(raw)) => (Observe::Raw.fields(), raw, Vector3::zeros()),
            _ => (
                Observe::Measured.fields(),
                Raw::default(),
                self.measured.angles(),
            ),
        };
        let seen = Seen {
            measured: self.measured,
            angles,
            raw,
        };
        let values = field::values(fields, &seen);
        for (o, v) in out.iter_mut().zip(values) {
            *o = v as f32;
        }
    }

    /// What the last step did, for `info`.
    pub fn info(&self) -> StepInfo {
        self.info
    }

    /// [`Cube::info`] at `state`, the plant's now (worked out at the end of each step, where
    /// cubes step in parallel).
    fn info_at(&self, state: &CubeState) -> StepInfo {
        let (current, volts, active) = match &self.last.0 {
            Some(r) => (
                r.motor.current.into(),
                r.motor.volts.into(),
                r.external.active,
            ),
            None => ([0.0; 3], [0.0; 3], 0),
        };
        StepInfo {
            t: state.t,
            tilt: state.tilt(),
            balance_error: self.balance.error(&self.rig.truth, state),
            target_distance: self.target.map_or(0.0, |[x, y]| {
                let c = state.com_position(&self.rig.truth);
                (c.x - x).hypot(c.y - y)
            }),
            wheel_speed: state.wheel_speed.into(),
            current,
            volts,
            active,
            reward_balance: 0.0,
            reward_effort: 0.0,
            edge_error: {
                let up = state.q.inverse_transform_vector(&Vector3::z());
                self.edge_up
                    .iter()
                    .map(|e| up.angle(e))
                    .fold(f64::INFINITY, f64::min)
            },
            reward_edge: 0.0,
            reward_corner: 0.0,
        }
    }

    /// How the episode ended, if it has.
    pub fn ended(&self) -> Option<Ending> {
        self.ended
    }

    /// The action the baseline controller would take at the current measured state (its
    /// volts over the supply, clipped to [-1, 1]; its brakes as +-1).
    pub fn baseline_action(&mut self) -> Result<Vec<f32>, SceneError> {
        if let Some(kind) = self.baseline.take() {
            let spec = self.scene.controller_spec(Some(kind));
            self.rig.controller = self.scene.build_controller(&spec)?;
        }
        let (volts, _) = sim::command(&mut self.rig, &self.measured);
        let v_max = self.rig.truth.params.v_max;
        let mut out: Vec<f32> = volts
            .iter()
            .map(|v| (v / v_max).clamp(-1.0, 1.0) as f32)
            .collect();
        if self.brakes {
            let b = self.rig.controller.drivers().brake;
            out.extend(b.iter().map(|t| if *t > 0.0 { 1.0f32 } else { -1.0 }));
        }
        Ok(out)
    }

    /// The true state now.
    pub fn state(&self) -> CubeState {
        self.rig.plant.state()
    }

    /// The true model.
    pub fn model(&self) -> &cubli::model::Model {
        &self.rig.truth
    }

    /// The `initial` fields that start an episode where the cube is now (its true state, the
    /// attitude as angles on top of the scene's pose and yaw; its lowest vertex put on the
    /// floor plane, out of the contact's penetration, as a scene's start must have it).
    pub fn restart_fields(&self) -> Vec<(String, AxisValue)> {
        let s = self.state();
        let init = &self.scene.spec().initial;
        let deg = cubli::scene::start_angles(init, &self.rig.truth, &s.q)
            .map(cubli::model::frames::to_deg);
        let lowest = (self.rig.truth.vertices_body().iter())
            .map(|v| (s.q * v).z)
            .fold(f64::INFINITY, f64::min);
        let lift = (-lowest).max(0.0);
        let list = |v: [f64; 3]| AxisValue::Vector(v.to_vec());
        vec![
            ("initial.attitude_deg".into(), list(deg.into())),
            (
                "initial.position".into(),
                list([s.position.x, s.position.y, lift]),
            ),
            ("initial.velocity".into(), list(s.velocity.into())),
            ("initial.body_rates".into(), list(s.omega.into())),
            ("initial.wheel_speeds".into(), list(s.wheel_speed.into())),
        ]
    }

    /// The scene's disturbances as they will act in this episode: (start s, end s, what).
    pub fn events(&self) -> Vec<(f64, f64, String)> {
        (self.rig.disturbances.events.iter())
            .map(|e| (e.start, e.end, e.label.clone()))
            .collect()
    }
}

/// The start `fields` set when they set nothing else: the attitude (`initial.attitude_deg`,
/// three numbers) and an edge pose's angle (`initial.pose[1]`), as the env's draws name them.
fn start_only(fields: &[(String, AxisValue)]) -> Option<(Option<[f64; 3]>, Option<f64>)> {
    let (mut attitude, mut edge) = (None, None);
    for (path, value) in fields {
        match (path.as_str(), value) {
            ("initial.attitude_deg", AxisValue::Vector(v)) if v.len() == 3 => {
                attitude = Some([v[0], v[1], v[2]]);
            }
            ("initial.pose[1]", AxisValue::Number(x)) => edge = Some(*x),
            _ => return None,
        }
    }
    Some((attitude, edge))
}

/// Every reward term's form: 1 - min(error / scale, 1)^2, 1 at the balance and 0 from `scale` on.
fn nearness(error: f64, scale: f64) -> f64 {
    1.0 - (error / scale).min(1.0).powi(2)
}

/// An action entry as it acts: clipped to [-1, 1], a NaN read as 0 (no volts, brake off).
fn clipped(x: f32) -> f64 {
    let x = f64::from(x);
    if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) }
}

/// An action entry's effort: the square of what acts, a NaN as much as full scale, so that the
/// reward is finite and never pays for asking beyond the supply.
fn effort(x: f32) -> f64 {
    if x.is_nan() { 1.0 } else { clipped(x).powi(2) }
}
