//! The simulation loop: plant, sensor and controller wired together, observed by recorders.
//!
//! Each step: the plant's state goes through the sensor to the controller, whose command
//! becomes volts that the plant applies for one step. Observers see every step's record and
//! never steer the loop.

pub mod sensor;

use nalgebra::Vector3;

use crate::control::{Command, Controller, Telemetry, allocation};
use crate::model::{CubeState, Model, MotorOutput, motor};
use crate::plant::{Plant, PlantKind};
pub use sensor::{Ideal, Sensor};

/// What happened at one step: the state at its start and what the motors did over it.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    /// Step index; the state is at time `step * dt`.
    pub step: u64,
    pub state: CubeState,
    /// The controller's command before the supply limit, V.
    pub commanded_volts: Vector3<f64>,
    /// The body torque a feedback controller asked for, N m (None for volt commands).
    pub body_torque: Option<Vector3<f64>>,
    /// The controller's internals at this step, where it has any.
    pub telemetry: Option<Telemetry>,
    /// What the motors did over the step (volts after the limit, currents, torques).
    pub motor: MotorOutput,
    /// Motor work done on the rotors up to this state, J.
    pub motor_work: f64,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// The requested duration was simulated.
    Completed,
    /// A vertex of the cube reached the floor at time `t`, s; the plants do not model the
    /// floor, so the run stops there.
    Fell { t: f64 },
    /// The plant's state or the controller's command became NaN or infinite at step `step`,
    /// time `t`; the run stops before that step is recorded.
    NonFinite { t: f64, step: u64, culprit: Culprit },
}

/// What produced a non-finite value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Culprit {
    /// The plant's state.
    Plant(PlantKind),
    /// The controller's command (its name).
    Controller(&'static str),
}

impl std::fmt::Display for Culprit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Culprit::Plant(k) => write!(f, "the state of the {} plant", k.name()),
            Culprit::Controller(name) => write!(f, "the command of the {name} controller"),
        }
    }
}

/// The outcome of a run.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub ending: Ending,
    /// Steps taken.
    pub steps: u64,
    pub final_state: CubeState,
}

/// Something that watches a run: a recorder or a metric.
pub trait Observer {
    /// Called for every step record, in order.
    fn observe(&mut self, model: &Model, record: &StepRecord) -> std::io::Result<()>;
    /// Called once when the run ends.
    fn finish(&mut self, _model: &Model, _outcome: &Outcome) -> std::io::Result<()> {
        Ok(())
    }
}

/// Options of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Steps to simulate.
    pub steps: u64,
    /// Physics step, s.
    pub dt: f64,
    /// Stop when a vertex reaches the floor.
    pub stop_on_floor: bool,
}

/// Runs `plant` under `controller` for the given number of steps.
///
/// Every step's record goes to every observer, and the final state is recorded too (with the
/// command the controller would give there), so a run of N steps yields N + 1 records.
/// An observer error stops the run and is returned.
pub fn run(
    model: &Model,
    plant: &mut dyn Plant,
    sensor: &mut dyn Sensor,
    controller: &mut dyn Controller,
    options: &RunOptions,
    observers: &mut [&mut dyn Observer],
) -> std::io::Result<Outcome> {
    let mut step = 0u64;
    let ending = loop {
        let state = plant.state();
        if !state.is_finite() {
            break Ending::NonFinite {
                t: state.t,
                step,
                culprit: Culprit::Plant(plant.kind()),
            };
        }
        let measured = sensor.measure(&state);
        let (commanded, body_torque) = match controller.update(&measured, options.dt) {
            Command::Volts(v) => (v, None),
            Command::BodyTorque(t) => (
                allocation::volts_for_body_torque(model, &t, &measured.wheel_speed),
                Some(t),
            ),
        };
        if !commanded
            .iter()
            .chain(body_torque.iter().flatten())
            .all(|x| x.is_finite())
        {
            break Ending::NonFinite {
                t: state.t,
                step,
                culprit: Culprit::Controller(controller.name()),
            };
        }
        let fell = options.stop_on_floor && state.lowest_vertex_height(model) < 0.0;
        let end = if fell {
            Some(Ending::Fell { t: state.t })
        } else if step >= options.steps {
            Some(Ending::Completed)
        } else {
            None
        };
        let motor_work = plant.motor_work();
        // The last record is the final state: no step is taken from it, and its motor columns
        // say what the command would do there.
        let motor = match end {
            Some(_) => {
                let applied = motor::clip_volts(&model.params, &commanded);
                motor::drive(&model.params, &applied, &state.wheel_speed)
            }
            None => plant.step(&commanded),
        };
        let record = StepRecord {
            step,
            state,
            commanded_volts: commanded,
            body_torque,
            telemetry: controller.telemetry().copied(),
            motor,
            motor_work,
        };
        for o in observers.iter_mut() {
            o.observe(model, &record)?;
        }
        if let Some(ending) = end {
            break ending;
        }
        step += 1;
    };
    let outcome = Outcome {
        ending,
        steps: step,
        final_state: plant.state(),
    };
    for o in observers.iter_mut() {
        o.finish(model, &outcome)?;
    }
    Ok(outcome)
}

/// Keeps every record in memory (for experiments and tests).
#[derive(Debug, Default)]
pub struct Trajectory {
    pub records: Vec<StepRecord>,
}

impl Observer for Trajectory {
    fn observe(&mut self, _model: &Model, record: &StepRecord) -> std::io::Result<()> {
        self.records.push(*record);
        Ok(())
    }
}

impl Trajectory {
    /// The states, in order.
    pub fn states(&self) -> impl Iterator<Item = &CubeState> {
        self.records.iter().map(|r| &r.state)
    }

    /// The applied volts of each step taken (the last record is the final state).
    pub fn applied_volts(&self) -> Vec<Vector3<f64>> {
        let n = self.records.len().saturating_sub(1);
        self.records[..n].iter().map(|r| r.motor.volts).collect()
    }
}
