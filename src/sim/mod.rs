//! The simulation loop: plant, sensor and controller wired together, observed by recorders.
//!
//! Each step: the plant's state goes through the sensor to the controller, whose command
//! becomes volts that the plant applies for one step. Observers see every step's record and
//! never steer the loop.

pub(crate) mod actuator;
pub(crate) mod disturbance;
pub(crate) mod goal;

use nalgebra::Vector3;

use crate::control::{
    Command, Controller, DriveMode, Drivers, Precision, Saturation, Signals, Telemetry, allocation,
};
use crate::model::motor::Motors;
use crate::model::support::{REST_RATE, REST_SPEED, REST_TIME};
use crate::model::{CubeState, Model, MotorOutput, Support};
use crate::plant::{Contact, Plant, PlantInput, PlantKind};
pub use crate::sensing::{Ideal, Sensor};
pub use actuator::ActuatorSpec;
pub use disturbance::{DisturbanceSpec, Disturbances, checked_push, horizontal_push};

/// What the external disturbances did at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalRecord {
    /// Torque about the pivot of the wrench held over the step, world frame, N m.
    pub torque_about_pivot: Vector3<f64>,
    /// Force (world, N) and body point (m) of the push acting, for drawing.
    pub push: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Work of the external wrenches and impulses up to this state, J.
    pub work: f64,
    /// Bit k set while disturbance k acts.
    pub active: u64,
}

/// What happened at one step: the state at its start and what the motors did over it.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    /// Step index; the state is at time `step * dt`.
    pub step: u64,
    /// The true state.
    pub state: CubeState,
    /// What the controller was given (the sensors' output).
    pub measured: CubeState,
    /// The raw readings behind it (real sensing only).
    pub raw: Option<crate::sensing::Raw>,
    /// The controller's command before the supply limit, V.
    pub commanded_volts: Vector3<f64>,
    /// The body torque a feedback controller asked for, N m (None for volt commands).
    pub body_torque: Option<Vector3<f64>>,
    /// The controller's internals at this step, where it has any.
    pub telemetry: Option<Telemetry>,
    /// The values of the controller's channels ([`Controller::channels`]) at this step.
    pub signals: Signals,
    /// What the motors did over the step (volts after the limit, currents, torques).
    pub motor: MotorOutput,
    /// Motor work done on the rotors up to this state, J.
    pub motor_work: f64,
    /// External forces and torques over the step.
    pub external: ExternalRecord,
    /// States of the ghost plants (driven by the same input), in the rig's order.
    pub ghosts: [Option<CubeState>; 2],
    /// Where the floor touched the cube over the step that led to `state` (the first
    /// `contact_count` entries).
    pub contacts: [Contact; MAX_CONTACTS],
    /// How many entries of `contacts` are used.
    pub contact_count: usize,
    /// Wheel brake torques the controller engaged for the step, N m.
    pub brake: [f64; 3],
    /// How the drivers drove the wheels over the step.
    pub modes: [DriveMode; 3],
    /// The stage of a supervisory controller at this step.
    pub phase: Option<crate::control::Phase>,
}

/// Contact points kept per record (a face on the floor has four).
pub const MAX_CONTACTS: usize = 8;

impl StepRecord {
    /// The floor's contacts at this record.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts[..self.contact_count]
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// The requested duration was simulated.
    Completed,
    /// The cube fell at time `t`, s (on a pivot or an edge a vertex reached the floor, which
    /// those supports do not model; on the floor it came to lie on a face) and the scene
    /// stops there.
    Fell {
        /// s
        t: f64,
    },
    /// The cube had been at rest since time `t`, s, and the scene stops there.
    AtRest {
        /// s
        t: f64,
    },
    /// The plant's state or the controller's command became NaN or infinite at step `step`,
    /// time `t`; the run stops before that step is recorded.
    NonFinite {
        /// s
        t: f64,
        /// The step that would have been recorded.
        step: u64,
        /// What became non-finite.
        culprit: Culprit,
    },
    /// The controller outside the simulator stopped answering (or refused a frame for good)
    /// at step `step`, time `t`; the run stops before that step is recorded and the
    /// controller's [`Controller::fault`] says why.
    Lost {
        /// s
        t: f64,
        /// The step that got no command.
        step: u64,
    },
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
    /// How the run ended.
    pub ending: Ending,
    /// Steps taken.
    pub steps: u64,
    /// The last state.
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
    /// What holds the cube up (decides what a fall is).
    pub support: Support,
    /// Stop when the cube falls.
    pub stop_when_fallen: bool,
    /// Stop when the cube comes to rest.
    pub stop_at_rest: bool,
}

impl Ending {
    /// The name used in JSON and CSV summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Ending::Completed => "completed",
            Ending::Fell { .. } => "fell",
            Ending::AtRest { .. } => "at_rest",
            Ending::NonFinite { .. } => "non_finite",
            Ending::Lost { .. } => "lost",
        }
    }
}

/// Everything a run wires together (built from a scene by [`crate::experiment::rig`]).
pub struct Rig {
    /// The model the plant runs: the scene's true parameters.
    pub truth: Model,
    /// The model the controller and the allocation assume: the scene's nominal parameters.
    pub belief: Model,
    /// The physics.
    pub plant: Box<dyn Plant>,
    /// Plants driven by the same input as `plant`, drawn as ghosts (at most two).
    pub ghosts: Vec<Box<dyn Plant>>,
    /// What the controller reads.
    pub sensor: Box<dyn Sensor>,
    /// The controller.
    pub controller: Box<dyn Controller>,
    /// The controller runs every `control_every`-th step; its command is held in between.
    pub control_every: u64,
    /// The wheel the controller is told has failed: the allocation uses the other two.
    pub failed_wheel: Option<usize>,
    /// The arithmetic of the allocation (the controller's own is chosen when it is built).
    pub precision: Precision,
    /// What the allocation gives up first when the asked torque does not fit.
    pub saturation: Saturation,
    /// The actuator delay line.
    pub delay: actuator::Delay,
    /// Healthy motors of the true plant (with the drivers' PWM).
    pub motors: Motors,
    /// The disturbances.
    pub disturbances: Disturbances,
    /// Step, duration and stop rules.
    pub options: RunOptions,
    /// The link to a controller outside the simulator, when one is in the loop.
    pub link: Option<crate::link::LinkHandle>,
}

impl Rig {
    /// `plant` under `controller`, perfect sensors, healthy motors, nothing else.
    pub fn plain(
        model: &Model,
        plant: Box<dyn Plant>,
        controller: Box<dyn Controller>,
        options: RunOptions,
    ) -> Self {
        Self {
            truth: plant.model().clone(),
            belief: model.clone(),
            motors: Motors::healthy(&plant.model().params),
            plant,
            ghosts: Vec::new(),
            sensor: Box::new(Ideal),
            controller,
            control_every: 1,
            failed_wheel: None,
            precision: Precision::F64,
            saturation: Saturation::Scale,
            delay: actuator::Delay::new(0),
            disturbances: Disturbances::default(),
            options,
            link: None,
        }
    }
}

/// Runs the rig for its number of steps.
///
/// Each step: the true state goes through the sensors to the controller (every
/// `control_every` steps), whose command becomes volts (through the allocation, on the
/// nominal model), passes the drivers' delay, and is applied with the disturbances of that
/// step to the plant and its ghosts. Every step's record goes to every observer, and the final
/// state is recorded too (with the command the controller would give there), so a run of N
/// steps yields N + 1 records. An observer error stops the run and is returned.
pub fn run(rig: &mut Rig, observers: &mut [&mut dyn Observer]) -> std::io::Result<Outcome> {
    let mut stepper = Stepper::default();
    let ending = loop {
        if let Err(ending) = stepper.sense(rig) {
            break ending;
        }
        if let Some(ending) = stepper.act(rig, None, observers)? {
            break ending;
        }
    };
    finish(rig, observers, ending, stepper.step)
}

/// A command chosen outside the loop (by a learning agent, say) for one control period.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct External {
    /// Wheel voltages before the drivers, V.
    pub volts: Vector3<f64>,
    /// The most torque each wheel's brake may hold, N m (0: released).
    pub brakes: [f64; 3],
    /// How each driver drives its wheel.
    pub modes: [DriveMode; 3],
}

impl External {
    /// What it asks of the drivers beside the volts.
    pub fn drivers(&self) -> Drivers {
        Drivers {
            modes: self.modes,
            brake: self.brakes,
        }
    }
}

/// A run in progress, one step at a time: [`run`] is a loop over it, and a caller that
/// chooses each command itself (a learning environment) drives it the same way, so both see
/// the same physics, sensors, drivers and disturbances.
///
/// A step is [`Stepper::sense`] (the state through the sensors) and then [`Stepper::act`]
/// (the command applied for one step, the record to the observers).
#[derive(Debug, Default)]
pub struct Stepper {
    step: u64,
    held: Option<(Vector3<f64>, Option<Vector3<f64>>)>,
    /// The drivers' modes and brakes of the last command given from outside, held with it.
    held_drivers: Option<Drivers>,
    rest_since: Option<f64>,
    sensed: Option<(CubeState, CubeState)>,
    /// The power the drivers drew over the last step, W (the battery sags with it).
    bus_power: f64,
}

impl Stepper {
    /// The index of the next step to take.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Whether the controller acts at the next step (it runs every `control_every` steps and
    /// its command is held in between).
    pub fn controls(&self, rig: &Rig) -> bool {
        self.step.is_multiple_of(rig.control_every)
    }

    /// Reads the plant's state through the sensors and returns what the controller is given
    /// (the measured state); the run ends here if the state is not finite.
    pub fn sense(&mut self, rig: &mut Rig) -> Result<CubeState, Ending> {
        let state = rig.plant.state();
        if !state.is_finite() {
            return Err(Ending::NonFinite {
                t: state.t,
                step: self.step,
                culprit: Culprit::Plant(rig.plant.kind()),
            });
        }
        let measured = rig.sensor.measure(&state);
        self.sensed = Some((state, measured));
        Ok(measured)
    }

    /// Takes the step sensed last: the controller's command (or `command` when the caller
    /// chooses it; either is held between control steps), the drivers, the
    /// disturbances, the plant; then the record to every observer. Returns how the run ends
    /// at this record, if it does (then no step was taken from it).
    ///
    /// # Panics
    /// If called without [`Stepper::sense`] before it.
    pub fn act(
        &mut self,
        rig: &mut Rig,
        command: Option<&External>,
        observers: &mut [&mut dyn Observer],
    ) -> std::io::Result<Option<Ending>> {
        let (state, measured) = self.sensed.take().expect("Stepper::act follows sense");
        let step = self.step;
        let dt = rig.options.dt;
        let gravity = rig.truth.gravity_world();
        let (commanded, body_torque) = match self.held {
            Some(h) if !step.is_multiple_of(rig.control_every) => h,
            _ => {
                self.held_drivers = command.map(External::drivers);
                let h = match command {
                    Some(c) => (c.volts, None),
                    None => self::command(rig, &measured),
                };
                self.held = Some(h);
                h
            }
        };
        if rig.controller.fault().is_some() {
            return Ok(Some(Ending::Lost { t: state.t, step }));
        }
        if !(commanded.iter().chain(body_torque.iter().flatten())).all(|x| x.is_finite()) {
            return Ok(Some(Ending::NonFinite {
                t: state.t,
                step,
                culprit: Culprit::Controller(rig.controller.name()),
            }));
        }
        let end = ending_at(rig, &state, step, &mut self.rest_since);
        let acting = (!rig.disturbances.is_empty())
            .then(|| (rig.disturbances).at(step as f64 * dt, dt, &state.q, rig.motors, gravity));
        let drivers = self
            .held_drivers
            .unwrap_or_else(|| rig.controller.drivers());
        let mut motors = (acting.map(|a| a.motors).unwrap_or(rig.motors)).in_modes(&drivers.modes);
        motors.bus_power = self.bus_power;
        let motor_work = rig.plant.motor_work();
        // Ghost states at the start of the step, like the plant's.
        let ghosts: [Option<CubeState>; 2] =
            std::array::from_fn(|k| rig.ghosts.get(k).map(|g| g.state()));
        let work = rig.plant.external_work();
        let mut external = ExternalRecord {
            work,
            ..ExternalRecord::default()
        };
        // The last record is the final state: no step is taken from it, and its motor columns
        // say what the command would do there.
        let motor = match end {
            Some(_) => {
                let applied = motors.apply(&rig.delay.peek(commanded));
                motors.drive(&applied, &state.wheel_speed)
            }
            None => {
                let input = PlantInput {
                    volts: motors.apply(&rig.delay.pass(commanded)),
                    motors,
                    wrench: Default::default(),
                    impulse: None,
                    gravity,
                    brake: drivers.brake,
                };
                step_plants(rig, input, acting.as_ref(), &state, &mut external)
            }
        };
        self.bus_power = motor.volts.dot(&motor.current);
        let (contacts, contact_count) = contacts_of(rig.plant.as_ref());
        let record = StepRecord {
            contacts,
            contact_count,
            brake: drivers.brake,
            modes: drivers.modes,
            phase: rig.controller.phase(),
            step,
            state,
            measured,
            raw: rig.sensor.raw(),
            commanded_volts: commanded,
            body_torque,
            telemetry: rig.controller.telemetry(),
            signals: rig.controller.signals(),
            motor,
            motor_work,
            external,
            ghosts,
        };
        for o in observers.iter_mut() {
            o.observe(&rig.truth, &record)?;
        }
        if end.is_none() {
            self.step += 1;
        }
        Ok(end)
    }

    /// Tells every observer how the run ended.
    pub fn finish(
        &self,
        rig: &Rig,
        observers: &mut [&mut dyn Observer],
        ending: Ending,
    ) -> std::io::Result<Outcome> {
        finish(rig, observers, ending, self.step)
    }
}

/// Tells every observer how the run ended, after `steps` steps.
fn finish(
    rig: &Rig,
    observers: &mut [&mut dyn Observer],
    ending: Ending,
    steps: u64,
) -> std::io::Result<Outcome> {
    let outcome = Outcome {
        ending,
        steps,
        final_state: rig.plant.state(),
    };
    for o in observers.iter_mut() {
        o.finish(&rig.truth, &outcome)?;
    }
    Ok(outcome)
}

/// The controller's command for `measured`, in volts (a body torque allocated to the wheels,
/// with the torque beside it).
pub fn command(rig: &mut Rig, measured: &CubeState) -> (Vector3<f64>, Option<Vector3<f64>>) {
    let every = rig.control_every as f64;
    match rig.controller.update(measured, rig.options.dt * every) {
        Command::Volts(v) => (v, None),
        Command::Allocated { volts, torque } => (volts, Some(torque)),
        Command::BodyTorque(t) => {
            let (w, failed, rule) = (&measured.wheel_speed, rig.failed_wheel, rig.saturation);
            let volts = match rig.precision {
                Precision::F64 => allocation::volts_in::<f64>(&rig.belief, &t, w, failed, rule),
                Precision::F32 => allocation::volts_in::<f32>(&rig.belief, &t, w, failed, rule),
            };
            (volts, Some(t))
        }
    }
}

/// Why the run ends at this record, if it does: a fall, rest for [`REST_TIME`] (tracked in
/// `rest_since`, s), or the last step.
fn ending_at(
    rig: &Rig,
    state: &CubeState,
    step: u64,
    rest_since: &mut Option<f64>,
) -> Option<Ending> {
    let options = &rig.options;
    let fell = options.stop_when_fallen && options.support.fallen(&rig.truth, state);
    if options.stop_at_rest {
        let still = state.omega.norm() < REST_RATE && state.velocity.norm() < REST_SPEED;
        *rest_since = if still {
            rest_since.or(Some(state.t))
        } else {
            None
        };
    }
    let rested = rest_since.filter(|t0| state.t - t0 >= REST_TIME - 0.5 * options.dt);
    if fell {
        Some(Ending::Fell { t: state.t })
    } else if let Some(t) = rested {
        Some(Ending::AtRest { t })
    } else if step >= options.steps {
        Some(Ending::Completed)
    } else {
        None
    }
}

/// Puts what the disturbances do this step into the plant's input and the record.
fn disturb(
    input: &mut PlantInput,
    external: &mut ExternalRecord,
    acting: &disturbance::Acting,
    state: &CubeState,
) {
    input.wrench = acting.wrench;
    input.impulse = acting.impulse;
    input.gravity = acting.gravity;
    external.active = acting.active;
    if !acting.wrench.is_zero() {
        external.torque_about_pivot = state.q * acting.wrench.torque_about_pivot_body(&state.q);
        external.push = (acting.wrench.force != Vector3::zeros())
            .then_some((acting.wrench.force, acting.wrench.point));
    }
}

/// Steps the plant and its ghosts on `input` with what the disturbances do this step.
fn step_plants(
    rig: &mut Rig,
    mut input: PlantInput,
    acting: Option<&disturbance::Acting>,
    state: &CubeState,
    external: &mut ExternalRecord,
) -> MotorOutput {
    if let Some(a) = acting {
        disturb(&mut input, external, a, state);
    }
    for g in rig.ghosts.iter_mut() {
        g.step(&input);
    }
    rig.plant.step(&input)
}

/// The plant's contacts, as many as a record holds.
fn contacts_of(plant: &dyn Plant) -> ([Contact; MAX_CONTACTS], usize) {
    let mut contacts = [Contact::default(); MAX_CONTACTS];
    let touching = plant.contacts();
    let count = touching.len().min(MAX_CONTACTS);
    contacts[..count].copy_from_slice(&touching[..count]);
    (contacts, count)
}

/// Keeps every record in memory (for experiments and tests).
#[derive(Debug, Default)]
pub struct Trajectory {
    /// Every record of the run.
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

    /// The commanded volts of each step taken (the last record is the final state): fed
    /// through the same drivers, they reproduce the applied ones.
    pub fn commanded_volts(&self) -> Vec<Vector3<f64>> {
        let n = self.records.len().saturating_sub(1);
        self.records[..n]
            .iter()
            .map(|r| r.commanded_volts)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_rig_moves_between_threads() {
        fn send<T: Send>() {}
        send::<super::Rig>();
        send::<super::Stepper>();
    }
}
