//! A scene as written: the serde types with their defaults (every field optional).

use serde::{Deserialize, Serialize};

use crate::control::{ControllerSpec, Precision, Reference, Saturation};
use crate::model::{Params, Pose, Stop, Support};
use crate::plant::PlantKind;
use crate::sensing::SensingSpec;
use crate::sensing::SensorSpec;
use crate::sim::disturbance::Wheel;
use crate::sim::{ActuatorSpec, DisturbanceSpec};

/// Initial conditions as written in a scene.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSpec {
    /// The pose the attitude starts from (the corner balance by default).
    pub pose: Pose,
    /// (alpha, beta, gamma), degrees: R = Rz(gamma) Ry(beta) Rx(alpha), turned on top of
    /// the pose (in the body frame).
    pub attitude_deg: [f64; 3],
    /// The whole start turned about the vertical z_W, deg (a walk's headings are measured in
    /// W: turning a face's sides to 0, 90, 180 and 270 deg).
    #[serde(skip_serializing_if = "is_zero")]
    pub yaw_deg: f64,
    /// Held at the initial attitude for this long, s, the wheels, the sensors and the
    /// controller running; then let go (a firmware calibrating its gyro on a still body).
    #[serde(skip_serializing_if = "is_zero")]
    pub held_s: f64,
    /// Position of the corner O in W, m (on the floor only; O starts on the floor plane).
    pub position: [f64; 3],
    /// Velocity of O in W, m/s (on the floor only).
    pub velocity: [f64; 3],
    /// Body angular velocity (wx, wy, wz) in B, rad/s.
    pub body_rates: [f64; 3],
    /// Wheel speeds (OmA, OmB, OmC) relative to the cube, rad/s.
    pub wheel_speeds: [f64; 3],
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// A scene file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneSpec {
    /// Which plant runs the scene.
    pub plant: PlantKind,
    /// Physics step, s.
    pub dt: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Substeps per physics step: Rapier's, and the exact plant's on the floor.
    pub substeps: usize,
    /// What holds the cube up: `Pivot` (a ball joint at O), `Edge(A)` (a hinge along an
    /// edge from O), `Floor(friction: .., restitution: ..)` (contact, Rapier only).
    pub support: Support,
    /// When the run stops before its duration: `[Fallen]` on a pivot or an edge, none on the
    /// floor, unless given.
    pub stop_when: Option<Vec<Stop>>,
    /// Where the cube starts.
    pub initial: InitialSpec,
    /// Overrides of the paper's Table 1.
    pub params: Params,
    /// The controller the scene runs by default.
    pub controller: ControllerSpec,
    /// Settings of other controllers, used by `--controller` and `compare`.
    pub alternatives: Vec<ControllerSpec>,
    /// Attitude references (upright by default).
    pub reference: Reference,
    /// The one seed every random stream (sensor noise, random pushes) derives from.
    pub seed: u64,
    /// The sensors the controller reads (perfect by default): noise on the state itself.
    pub sensor: SensorSpec,
    /// Real sensing instead: IMUs, encoders and an attitude estimator (`sensing`).
    pub sensors: Option<SensingSpec>,
    /// The motor drivers (no delay, continuous volts by default).
    pub actuator: ActuatorSpec,
    /// The controller runs every this many physics steps, its command held in between.
    pub control_every: u64,
    /// What happens to the cube during the run.
    pub disturbances: Vec<DisturbanceSpec>,
    /// The true parameters the plant runs, where they differ from `params` (which the
    /// controller, the allocation and the LQR design keep using).
    pub true_params: PartialParams,
    /// The wheel the controller is told has failed: it allocates over the other two.
    pub failed_wheel: Option<Wheel>,
    /// What counts as success (see `sim::goal`): no fall, balanced at the end within
    /// `final_error_deg`, the supervisor's `stages` reached.
    pub goal: crate::sim::goal::GoalSpec,
    /// The arithmetic of the controller and its allocation: `F64` (default) or `F32`, the
    /// control crate's code as a Cortex-M4F runs it.
    #[serde(skip_serializing_if = "Precision::is_f64")]
    pub precision: Precision,
    /// What the allocation gives up first when the asked torque does not fit: `Scale`
    /// (default: the whole torque, its direction kept) or `TiltFirst` (yaw before tilt).
    #[serde(skip_serializing_if = "Saturation::is_scale")]
    pub saturation: Saturation,
    /// A recovery law in front of the balance controller: every motor at full voltage against
    /// the unstable mode while its divergence is large (none by default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recovery: Option<crate::control::RecoverySettings>,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            plant: PlantKind::Rapier,
            dt: 1e-3,
            duration: 2.0,
            substeps: 4,
            support: Support::Pivot,
            stop_when: None,
            initial: InitialSpec::default(),
            params: Params::default(),
            controller: ControllerSpec::default(),
            alternatives: Vec::new(),
            reference: Reference::default(),
            seed: 0,
            sensor: SensorSpec::default(),
            sensors: None,
            actuator: ActuatorSpec::default(),
            control_every: 1,
            disturbances: Vec::new(),
            true_params: PartialParams::default(),
            failed_wheel: None,
            goal: Default::default(),
            precision: Precision::F64,
            saturation: Saturation::Scale,
            recovery: None,
        }
    }
}

/// Parameters given one by one over others (for `true_params`); an absent one keeps its
/// nominal value.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PartialParams {
    /// Total mass, kg.
    pub m: Option<f64>,
    /// Distance from the corner to the centre of mass, m.
    pub l: Option<f64>,
    /// kg m^2
    pub ix: Option<f64>,
    /// kg m^2
    pub iy: Option<f64>,
    /// kg m^2
    pub iz: Option<f64>,
    /// Rotor inertia, kg m^2.
    pub iw: Option<f64>,
    /// N m/A
    pub kt: Option<f64>,
    /// V s/rad
    pub kb: Option<f64>,
    /// ohm
    pub rm: Option<f64>,
    /// m/s^2
    pub g: Option<f64>,
    /// Supply, V.
    pub v_max: Option<f64>,
    /// Driver current limit, A.
    pub i_max: Option<f64>,
    /// Rotor viscous friction, N m s/rad.
    pub viscous: Option<f64>,
    /// Rotor Coulomb friction, N m.
    pub coulomb: Option<f64>,
    /// The battery's internal resistance, ohm.
    pub r_battery: Option<f64>,
}

impl PartialParams {
    /// Whether no parameter is given.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `nominal` with these values over it.
    pub fn over(&self, nominal: &Params) -> Params {
        Params {
            m: self.m.unwrap_or(nominal.m),
            l: self.l.unwrap_or(nominal.l),
            ix: self.ix.unwrap_or(nominal.ix),
            iy: self.iy.unwrap_or(nominal.iy),
            iz: self.iz.unwrap_or(nominal.iz),
            iw: self.iw.unwrap_or(nominal.iw),
            kt: self.kt.unwrap_or(nominal.kt),
            kb: self.kb.unwrap_or(nominal.kb),
            rm: self.rm.unwrap_or(nominal.rm),
            g: self.g.unwrap_or(nominal.g),
            v_max: self.v_max.unwrap_or(nominal.v_max),
            i_max: self.i_max.or(nominal.i_max),
            viscous: self.viscous.unwrap_or(nominal.viscous),
            coulomb: self.coulomb.unwrap_or(nominal.coulomb),
            r_battery: self.r_battery.unwrap_or(nominal.r_battery),
        }
    }
}
