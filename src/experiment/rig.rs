//! The one way a scene becomes a run: plant, ghosts, sensors, controller, drivers and
//! disturbances, wired into a [`Rig`] that every command and test uses, so that whatever a
//! scene adds acts in all of them.

use super::peer_config;
use crate::control::{ControllerKind, ControllerSpec};
use crate::error::Error;
use crate::link::{self, HostSensing, Remote, Session, StepInput};
use crate::model::Stop;
use crate::model::motor::Motors;
use crate::plant::{self, PlantKind};
use crate::scene::Scene;
use crate::sensing::Sensing;
use crate::sensing::{Ideal, Sensor, SensorChain};
use crate::sim::actuator::Delay;
use crate::sim::disturbance::{DisturbanceSpec, Disturbances};
use crate::sim::{Rig, RunOptions};

/// What to run of a scene, where it differs from the scene's own choices.
#[derive(Debug, Clone, Default)]
pub struct RigRequest {
    /// Plant instead of the scene's own.
    pub plant: Option<PlantKind>,
    /// Controller settings instead of the scene's own.
    pub controller: Option<ControllerSpec>,
    /// Plants to drive with the same input, as ghosts (at most two).
    pub ghosts: Vec<PlantKind>,
    /// Keep going through floor contact.
    pub through_floor: bool,
    /// Disturbances added to the scene's (from the command line).
    pub extra_disturbances: Vec<DisturbanceSpec>,
    /// A controller outside the simulator instead of the simulator's own.
    pub remote: Option<Remote>,
}

/// Builds the rig of `scene` as `request` asks.
pub fn build(scene: &Scene, request: &RigRequest) -> Result<Rig, Error> {
    let spec = &scene.spec;
    let config = scene.plant_config();
    let kind = request.plant.unwrap_or(spec.plant);
    for k in std::iter::once(&kind).chain(&request.ghosts) {
        if let Some(why) = crate::scene::unsupported(*k, &spec.support) {
            return Err(scene.error_at("support", why).into());
        }
    }
    let held = spec.initial.held_s;
    let plant = plant::build_held(kind, &config, held)?;
    let ghosts = request
        .ghosts
        .iter()
        .take(2)
        .map(|g| plant::build_held(*g, &config, held))
        .collect::<Result<Vec<_>, _>>()?;
    let stops = scene.stops();
    let mut controller_spec = request
        .controller
        .clone()
        .unwrap_or_else(|| spec.controller.clone());
    // A process runs a law of its own: its configuration is the scene's, or the PID defaults
    // where the scene's controller is not a feedback law (it may ignore either).
    if matches!(request.remote, Some(Remote::Process(..)))
        && !ControllerKind::FEEDBACK.contains(&controller_spec.kind())
    {
        controller_spec = ControllerSpec::Pid(Default::default());
    }
    let mut controller = scene.build_controller(&controller_spec)?;
    let mut sensor: Box<dyn Sensor> = if let Some(sensing) = &spec.sensors {
        Box::new(Sensing::new(
            sensing,
            &scene.model,
            spec.dt,
            spec.seed,
            &scene.initial,
            spec.precision,
        ))
    } else if spec.sensor.is_ideal() {
        Box::new(Ideal)
    } else {
        Box::new(SensorChain::new(&spec.sensor, spec.seed, spec.dt))
    };
    let mut handle = None;
    if let Some(remote) = &request.remote {
        let name = match remote {
            Remote::Process(..) => "process",
            _ => controller.name(),
        };
        let halves = connect(scene, &controller_spec, remote, sensor, name)?;
        sensor = Box::new(halves.sensor);
        controller = Box::new(halves.controller);
        handle = Some(halves.handle);
    }
    let mut motors = Motors::healthy(&scene.truth.params);
    motors.pwm_levels = spec.actuator.pwm_levels;
    let specs: Vec<DisturbanceSpec> = spec
        .disturbances
        .iter()
        .chain(&request.extra_disturbances)
        .cloned()
        .collect();
    Ok(Rig {
        truth: scene.truth.clone(),
        belief: scene.model.clone(),
        plant,
        ghosts,
        sensor,
        controller,
        control_every: spec.control_every.max(1),
        failed_wheel: spec.failed_wheel.map(|w| w.index()),
        precision: spec.precision,
        saturation: spec.saturation,
        delay: Delay::new(spec.actuator.delay_steps),
        motors,
        disturbances: Disturbances::new(&specs, &scene.truth, spec.seed, spec.duration)
            .map_err(|v| scene.error_at(&v.field, v.rule))?,
        options: RunOptions {
            steps: scene.steps(),
            dt: spec.dt,
            support: spec.support,
            stop_when_fallen: !request.through_floor && stops.contains(&Stop::Fallen),
            stop_at_rest: stops.contains(&Stop::AtRest),
        },
        link: handle,
    })
}

/// The scene's sensors as a chain (`None` without `sensors`): the same noise streams and
/// estimator start whoever reads them.
pub fn sensing_chain(scene: &Scene) -> Option<Sensing> {
    let s = &scene.spec;
    let spec = s.sensors.as_ref()?;
    Some(Sensing::new(
        spec,
        &scene.model,
        s.dt,
        s.seed,
        &scene.initial,
        s.precision,
    ))
}

/// A sensor that hands the sensors' counts to a controller in the simulator.
pub struct Counting {
    /// The rig's sensor.
    pub sensor: crate::sensing::CountingSensor,
    /// Where the controller reads the counts and leaves its estimate.
    pub slot: std::sync::Arc<std::sync::Mutex<crate::sensing::CountsSlot>>,
    /// What one count is, as a board's configuration says.
    pub front_end: crate::sensing::FrontEnd,
}

/// The counting sensor of `scene`; `Err` says why its sensors give no counts.
pub fn counting_sensor(scene: &Scene) -> Result<Counting, String> {
    let chain = sensing_chain(scene)
        .ok_or_else(|| format!("{} has no `sensors` to count", scene.source()))?;
    let front_end = chain.front_end().ok_or_else(|| {
        format!(
            "the sensors of {} give readings, not counts (an IMU needs its registers' \
             resolution and range, an encoder its counts per turn)",
            scene.source()
        )
    })?;
    let (sensor, slot) = crate::sensing::CountingSensor::new(Box::new(chain));
    Ok(Counting {
        sensor,
        slot,
        front_end,
    })
}

/// The sensor and controller halves of `remote` running `spec`, configured: the host keeps
/// the sensors up to the estimator when the peer estimates, else its whole `sensor`.
fn connect(
    scene: &Scene,
    spec: &ControllerSpec,
    remote: &Remote,
    sensor: Box<dyn Sensor>,
    name: &'static str,
) -> Result<link::Halves, Error> {
    let s = &scene.spec;
    let asked = match remote {
        Remote::Process(_, input) => Some(*input),
        _ => None,
    };
    if s.sensors.is_none() && matches!(asked, Some(StepInput::Imu | StepInput::Counts)) {
        return Err(Error::Usage(format!(
            "--input {}: {} has no `sensors` to read; give the scene sensors, or --input state",
            if asked == Some(StepInput::Imu) {
                "imu"
            } else {
                "counts"
            },
            scene.source()
        )));
    }
    let estimate = remote.estimates() && s.sensors.is_some();
    let (host, reads) = match (&s.sensors, estimate) {
        (Some(_), true) => {
            let chain = sensing_chain(scene).expect("the scene has sensors");
            // Sensors that count send their counts: the board runs the firmware's whole
            // front end, as `precision: F32` runs it in the simulator. A process gets what
            // `--input` asks.
            match (chain.front_end(), asked) {
                (Some(front), None | Some(StepInput::Counts)) => (
                    HostSensing::Counts(Box::new(chain)),
                    peer_config::Reads::Counts(front),
                ),
                (None, Some(StepInput::Counts)) => {
                    return Err(Error::Usage(format!(
                        "--input counts: the sensors of {} give readings, not counts (an IMU \
                         needs its registers' resolution and range, an encoder its counts \
                         per turn); --input imu sends the fused reading",
                        scene.source()
                    )));
                }
                _ => (
                    HostSensing::Readings(Box::new(chain)),
                    peer_config::Reads::Imu,
                ),
            }
        }
        _ => (HostSensing::State(sensor), peer_config::Reads::State),
    };
    let mut config = peer_config::of_scene(scene, spec, &reads)
        .map_err(|why| Error::Usage(format!("{}: {why}", scene.source())))?;
    config.telemetry = remote.telemetry() == link::Telemetry::Asked;
    let mut session = Session::new(remote.open()?, remote.describe());
    if matches!(remote, Remote::Emulated(..)) {
        session.count_instructions(link::EMULATED_TICK_INSTRUCTIONS);
    }
    session.configure(&config)?;
    Ok(link::pair(
        session,
        host,
        spec.reference(s.reference),
        s.control_every.max(1),
        name,
        s.actuator.brake.map(|b| b.torque),
        // A board's replies carry its law's telemetry; a process names its own channels.
        config.telemetry && !matches!(remote, Remote::Process(..)),
    ))
}
