//! What an environment's agent observes: the components of each observation form, their
//! scales and the observation at the balance.

use nalgebra::Vector3;

use cubli::model::{Balance, CubeState, Field, field};
use cubli::sensing::Raw;

/// Length of an observation.
pub const OBSERVATION_LEN: usize = 9;

/// What an observation is read from: the controller's measured state and, with `sensors` in
/// the scene, the raw readings of the step.
pub struct Seen {
    pub measured: CubeState,
    /// The measured state's attitude angles, rad (worked out once per measured observation).
    pub angles: Vector3<f64>,
    pub raw: Raw,
}

/// The components of `observe="measured"`, in order.
const MEASURED: [Field<Seen>; OBSERVATION_LEN] = [
    Field::new("alpha", "rad", |s| s.angles.x),
    Field::new("beta", "rad", |s| s.angles.y),
    Field::new("gamma", "rad", |s| s.angles.z),
    Field::new("wx", "rad/s", |s| s.measured.omega.x),
    Field::new("wy", "rad/s", |s| s.measured.omega.y),
    Field::new("wz", "rad/s", |s| s.measured.omega.z),
    Field::new("OmA", "rad/s", |s| s.measured.wheel_speed.x),
    Field::new("OmB", "rad/s", |s| s.measured.wheel_speed.y),
    Field::new("OmC", "rad/s", |s| s.measured.wheel_speed.z),
];

/// The components of `observe="raw"`, in order.
const RAW: [Field<Seen>; OBSERVATION_LEN] = [
    Field::new("gyro_x", "rad/s", |s| s.raw.gyro.x),
    Field::new("gyro_y", "rad/s", |s| s.raw.gyro.y),
    Field::new("gyro_z", "rad/s", |s| s.raw.gyro.z),
    Field::new("accel_x", "m/s^2", |s| s.raw.accel.x),
    Field::new("accel_y", "m/s^2", |s| s.raw.accel.y),
    Field::new("accel_z", "m/s^2", |s| s.raw.accel.z),
    Field::new("OmA", "rad/s", |s| s.measured.wheel_speed.x),
    Field::new("OmB", "rad/s", |s| s.measured.wheel_speed.y),
    Field::new("OmC", "rad/s", |s| s.measured.wheel_speed.z),
];

/// What the agent is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observe {
    /// The controller's measured state (the estimate, with `sensors` in the scene): attitude
    /// alpha, beta, gamma (rad), body rates (rad/s), wheel speeds (rad/s).
    Measured,
    /// The raw readings (needs `sensors`): gyro (rad/s), specific force (m/s^2), wheel
    /// speeds from the encoders (rad/s).
    Raw,
}

impl Observe {
    /// Every choice, by the name Python passes.
    pub const ALL: [(&'static str, Observe); 2] =
        [("measured", Observe::Measured), ("raw", Observe::Raw)];

    /// The observation's components, in order.
    pub fn fields(self) -> &'static [Field<Seen>; OBSERVATION_LEN] {
        match self {
            Observe::Measured => &MEASURED,
            Observe::Raw => &RAW,
        }
    }

    /// What each component is divided by in the scaled observation, in order.
    pub fn scales(self) -> [Scale; OBSERVATION_LEN] {
        use Scale::{Angle, Gravity, Rate, Wheel};
        match self {
            Observe::Measured => [Angle, Angle, Angle, Rate, Rate, Rate, Wheel, Wheel, Wheel],
            Observe::Raw => [
                Rate, Rate, Rate, Gravity, Gravity, Gravity, Wheel, Wheel, Wheel,
            ],
        }
    }
}

/// The scale of an observation's component under the task's typical motion: a fall through
/// the task's angle scale theta_s from rest at the balance sets them all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// theta_s, rad.
    Angle,
    /// omega_s = sqrt(2 m g l (1 - cos theta_s) / Ix), the rate the cube reaches falling
    /// through theta_s, rad/s.
    Rate,
    /// Omega_s = Ix omega_s / Iw, the wheel speed whose momentum matches that fall's, rad/s.
    Wheel,
    /// g, m/s^2.
    Gravity,
}

/// Each component's scale (rad, rad/s or m/s^2) for a task whose angle scale is
/// `angle_scale` (rad), from the model the controller knows.
pub fn observation_scale(
    model: &cubli::model::Model,
    angle_scale: f64,
    observe: Observe,
) -> [f64; OBSERVATION_LEN] {
    let p = &model.params;
    let rate = (2.0 * p.m * p.g * p.l * (1.0 - angle_scale.cos()) / p.ix).sqrt();
    observe.scales().map(|s| match s {
        Scale::Angle => angle_scale,
        Scale::Rate => rate,
        Scale::Wheel => p.ix * rate / p.iw,
        Scale::Gravity => p.g,
    })
}

/// The observation at the balance of `balance` at rest (attitude at the balance, no rates, the
/// wheels still): what `relative=True` takes off. Raw: no rotation, the specific force of
/// gravity at rest, still encoders.
pub fn equilibrium(
    model: &cubli::model::Model,
    balance: Balance,
    observe: Observe,
) -> [f64; OBSERVATION_LEN] {
    let q = match balance {
        Balance::Corner => nalgebra::UnitQuaternion::identity(),
        Balance::Edge(w) => cubli::model::support::Pose::Edge(w, 0.0).attitude(model),
        Balance::Face(w) => cubli::model::support::Pose::Face(w).attitude(model),
        // A walk ends on whichever face it rolls onto: there is no one attitude to take off.
        Balance::Floor => nalgebra::UnitQuaternion::identity(),
    };
    let measured = CubeState {
        q,
        ..CubeState::upright()
    };
    let raw = Raw {
        accel: -(q.inverse_transform_vector(&model.gravity_world())),
        ..Raw::default()
    };
    let seen = Seen {
        measured,
        angles: measured.angles(),
        raw,
    };
    field::values(observe.fields(), &seen)
}
