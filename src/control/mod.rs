//! Controllers: each maps a measured state to a command, every physics step.
//!
//! Feedback controllers ask for a body torque about x_B, y_B, z_B; one shared
//! [`allocation`] turns it into wheel voltages. Open-loop commands are voltages.

pub mod allocation;
pub(crate) mod edge;
pub mod fall;
pub(crate) mod fuzzy;
pub(crate) mod fuzzy_pid;
pub(crate) mod fuzzy_table;
pub mod jump;
pub(crate) mod law;
pub mod lqr;
pub mod nonlinear;
pub(crate) mod open_loop;
pub(crate) mod recovery;
pub(crate) mod reference;
pub mod registry;
pub mod signals;
pub mod turn;
pub mod walk;

use cubli_control::Real;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::{CubeState, Model};

pub use crate::model::motor::DriveMode;
pub use cubli_control::pid::PidGains;
pub use fall::FallSettings;
pub use fuzzy::{Defuzz, FuzzyEngine, PAPER_RULES, RuleBase};
pub use fuzzy_pid::{FuzzyPid, FuzzyPidSettings};
pub use fuzzy_table::GainTable;
pub use jump::Phase;
pub use law::{Balancing, Pid};
pub use lqr::{Lqr, LqrSettings};
pub use nonlinear::{Nonlinear, NonlinearSettings};
pub use open_loop::{Handover, OpenLoop, OpenLoopSettings, Replay, VoltageSegment};
pub use recovery::{Recovery, RecoverySettings};
pub use reference::{Reference, Signal};
pub use signals::{Channel, Signals};
pub use turn::TurnSettings;
pub use walk::WalkSettings;

/// What a controller asks of the drivers beside the volts, per wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drivers {
    /// How each driver drives its wheel (the volts apply to the wheels driven).
    pub modes: [DriveMode; 3],
    /// The most torque each wheel's mechanical brake may hold, N m (0: released; the scene's
    /// `actuator.brake` bounds it).
    pub brake: [f64; 3],
}

impl Drivers {
    /// Every wheel driven, with these brakes (N m).
    pub fn braking(brake: [f64; 3]) -> Self {
        Drivers {
            brake,
            ..Drivers::default()
        }
    }
}

/// What a controller asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Wheel voltages, V (clipped by the plant to the supply limit).
    Volts(Vector3<f64>),
    /// Torque on the cube about x_B, y_B, z_B, N m, realised by [`allocation`].
    BodyTorque(Vector3<f64>),
    /// Wheel voltages (V) the controller allocated itself for the body torque (N m) it
    /// wanted: a controller outside the simulator.
    Allocated {
        /// V
        volts: Vector3<f64>,
        /// N m
        torque: Vector3<f64>,
    },
}

/// What a feedback controller reports about its last update, for logs and plots: errors
/// (rad), error rates (rad/s) and the gains in force, per axis.
pub type Telemetry = cubli_control::Telemetry<f64>;

/// A discrete-time controller acting once per physics step. `Send`, so that many rigs step
/// in parallel.
pub trait Controller: Send {
    /// Short name used in reports.
    fn name(&self) -> &'static str;
    /// The command for the step that starts at the measured state `measured`; `dt` is the
    /// step, s.
    fn update(&mut self, measured: &CubeState, dt: f64) -> Command;
    /// The internals of the last update, where the controller has any.
    fn telemetry(&self) -> Option<Telemetry> {
        None
    }
    /// The signals it reports at every step, named once before the first (a law's
    /// telemetry's, [`signals::telemetry_channels`], where it has one).
    fn channels(&self) -> Vec<Channel> {
        Vec::new()
    }
    /// The values of [`Controller::channels`] at the last update, in their order (by
    /// default the telemetry's).
    fn signals(&self) -> Signals {
        let mut s = Signals::default();
        if let Some(t) = self.telemetry() {
            s.extend(signals::telemetry_values(Some(&t)));
        }
        s
    }
    /// The drivers' modes and the wheel brakes of the last update (every wheel driven, the
    /// brakes released, unless the controller says otherwise).
    fn drivers(&self) -> Drivers {
        Drivers::default()
    }
    /// The stage a supervisory controller is in, for logs.
    fn phase(&self) -> Option<Phase> {
        None
    }
    /// Why the controller can no longer give commands (a controller outside the simulator
    /// that stopped answering); the run ends there.
    fn fault(&self) -> Option<String> {
        None
    }
}

/// The arithmetic a controller and its allocation run in: the simulator's f64, or the f32 of
/// a Cortex-M4F's FPU (the control crate's same code, instantiated in f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Precision {
    /// Double precision.
    #[default]
    F64,
    /// Single precision: the measured state and the reference are rounded to f32 on the way
    /// in, the body torque and the volts widened on the way out.
    F32,
}

impl Precision {
    /// Whether this is the default, f64.
    pub fn is_f64(&self) -> bool {
        *self == Precision::F64
    }
}

/// What the allocation gives up when a controller asks for more torque than the supply and
/// the driver allow (scene field `saturation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Saturation {
    /// The whole torque scaled down, its direction kept (the default).
    #[default]
    Scale,
    /// The tilt part (about x_B, y_B) first, scaled alone if it does not fit; the yaw part
    /// gets what is left.
    TiltFirst,
}

impl Saturation {
    /// Whether this is the default, `Scale`.
    pub fn is_scale(&self) -> bool {
        *self == Saturation::Scale
    }

    /// The control crate's rule.
    pub fn rule(self) -> cubli_control::allocation::Saturation {
        match self {
            Saturation::Scale => cubli_control::allocation::Saturation::Scale,
            Saturation::TiltFirst => cubli_control::allocation::Saturation::TiltFirst,
        }
    }
}

/// The kinds of controller, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// Fixed voltages or a schedule of them.
    OpenLoop,
    /// The conventional PID per axis.
    Pid,
    /// The paper's fuzzy self-tuning PID.
    FuzzyPid,
    /// Linear-quadratic regulator.
    Lqr,
    /// The backstepping controller on the total angular momentum.
    Nonlinear,
    /// The jump-up supervisor.
    JumpUp,
    /// A turn on the corner to a heading, the LQR balancing.
    Turn,
    /// A controlled fall from the corner onto an edge.
    Fall,
    /// Rolling across the floor face by face along a path of headings.
    Walk,
    /// A kind added through the [`registry`], by its registered name.
    Custom(&'static str),
}

/// How a kind is written in files: the built-in ones by variant, an added one as
/// `Custom("name")`, resolved against the [`registry`] when read.
#[derive(Serialize, Deserialize)]
enum KindName {
    OpenLoop,
    Pid,
    FuzzyPid,
    Lqr,
    Nonlinear,
    JumpUp,
    Turn,
    Fall,
    Walk,
    Custom(String),
}

impl TryFrom<KindName> for ControllerKind {
    type Error = String;
    fn try_from(k: KindName) -> Result<Self, String> {
        Ok(match k {
            KindName::OpenLoop => Self::OpenLoop,
            KindName::Pid => Self::Pid,
            KindName::FuzzyPid => Self::FuzzyPid,
            KindName::Lqr => Self::Lqr,
            KindName::Nonlinear => Self::Nonlinear,
            KindName::JumpUp => Self::JumpUp,
            KindName::Turn => Self::Turn,
            KindName::Fall => Self::Fall,
            KindName::Walk => Self::Walk,
            KindName::Custom(name) => {
                Self::Custom(registry::find(&name).ok_or_else(|| registry::unknown(&name))?)
            }
        })
    }
}

impl From<ControllerKind> for KindName {
    fn from(k: ControllerKind) -> Self {
        match k {
            ControllerKind::OpenLoop => Self::OpenLoop,
            ControllerKind::Pid => Self::Pid,
            ControllerKind::FuzzyPid => Self::FuzzyPid,
            ControllerKind::Lqr => Self::Lqr,
            ControllerKind::Nonlinear => Self::Nonlinear,
            ControllerKind::JumpUp => Self::JumpUp,
            ControllerKind::Turn => Self::Turn,
            ControllerKind::Fall => Self::Fall,
            ControllerKind::Walk => Self::Walk,
            ControllerKind::Custom(name) => Self::Custom(name.to_string()),
        }
    }
}

impl Serialize for ControllerKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        KindName::from(*self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for ControllerKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        KindName::deserialize(d)?
            .try_into()
            .map_err(serde::de::Error::custom)
    }
}

impl ControllerKind {
    /// The feedback controllers a comparison runs, in table order.
    pub const FEEDBACK: [ControllerKind; 3] = [
        ControllerKind::FuzzyPid,
        ControllerKind::Pid,
        ControllerKind::Lqr,
    ];

    /// The kinds the library has itself.
    pub const BUILT_IN: [ControllerKind; 9] = [
        ControllerKind::OpenLoop,
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::Lqr,
        ControllerKind::Nonlinear,
        ControllerKind::JumpUp,
        ControllerKind::Turn,
        ControllerKind::Fall,
        ControllerKind::Walk,
    ];

    /// The name on the command line and in tables.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::OpenLoop => "open-loop",
            ControllerKind::Pid => "pid",
            ControllerKind::FuzzyPid => "fuzzy-pid",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Nonlinear => "nonlinear",
            ControllerKind::JumpUp => "jump-up",
            ControllerKind::Turn => "turn",
            ControllerKind::Fall => "fall",
            ControllerKind::Walk => "walk",
            ControllerKind::Custom(name) => name,
        }
    }

    /// Parses a command-line name (`fuzzy-pid`, `pid`, `lqr`, `open-loop`, `jump-up`, `turn`,
    /// or a registered kind's).
    pub fn parse(name: &str) -> Option<Self> {
        Self::BUILT_IN
            .into_iter()
            .find(|k| k.name() == name)
            .or_else(|| registry::find(name).map(Self::Custom))
    }

    /// Whether the kind is a feedback law that balances the cube (a built-in one of
    /// [`ControllerKind::FEEDBACK`], the nonlinear law, a turn, or an added one).
    pub fn is_feedback(self) -> bool {
        Self::FEEDBACK.contains(&self)
            || matches!(self, Self::Nonlinear | Self::Turn | Self::Custom(_))
    }

    /// The settings this kind uses when a scene carries none.
    pub fn default_spec(self) -> ControllerSpec {
        match self {
            ControllerKind::OpenLoop => ControllerSpec::OpenLoop(OpenLoopSettings::default()),
            ControllerKind::Pid => ControllerSpec::Pid(PidGains::default()),
            ControllerKind::FuzzyPid => ControllerSpec::FuzzyPid(FuzzyPidSettings::default()),
            ControllerKind::Lqr => ControllerSpec::Lqr(LqrSettings::default()),
            ControllerKind::Nonlinear => ControllerSpec::Nonlinear(NonlinearSettings::default()),
            ControllerKind::JumpUp => ControllerSpec::JumpUp(jump::JumpSettings::default()),
            ControllerKind::Turn => ControllerSpec::Turn(turn::TurnSettings::default()),
            ControllerKind::Fall => ControllerSpec::Fall(fall::FallSettings::default()),
            ControllerKind::Walk => ControllerSpec::Walk(walk::WalkSettings::default()),
            ControllerKind::Custom(name) => ControllerSpec::Custom(CustomSpec {
                name: name.to_string(),
                settings: serde_json::Value::Null,
            }),
        }
    }
}

/// A registered kind's settings as a scene writes them:
/// `Custom(name: "my-pd", settings: (kp: 12.0))`; absent settings are the kind's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CustomSpec {
    /// The registered name.
    pub name: String,
    /// The settings, read into the kind's own type when validated and built.
    #[serde(default)]
    pub settings: serde_json::Value,
}

/// A controller with its settings, as a scene names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControllerSpec {
    /// Constant volts, optionally changed at given times.
    OpenLoop(OpenLoopSettings),
    /// A PID per attitude axis.
    Pid(PidGains<f64>),
    /// The paper's fuzzy self-tuning PID.
    FuzzyPid(FuzzyPidSettings),
    /// Discrete LQR on the linearised exact model.
    Lqr(LqrSettings),
    /// The backstepping controller on the total angular momentum (four parameters).
    Nonlinear(NonlinearSettings),
    /// The jump from a face to the edge and on to the corner (built by the scene, which
    /// holds the brake and the catching controllers' settings).
    JumpUp(jump::JumpSettings),
    /// A turn on the corner to a heading, the LQR balancing.
    Turn(turn::TurnSettings),
    /// A controlled fall from the corner onto an edge (built by the scene, which holds the LQR
    /// settings of the corner and the edge).
    Fall(fall::FallSettings),
    /// Rolling across the floor along a path of headings (built by the scene, which holds the
    /// jump-up's, the fall's and the edge's settings).
    Walk(walk::WalkSettings),
    /// A kind added through the [`registry`].
    Custom(CustomSpec),
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec::OpenLoop(OpenLoopSettings::default())
    }
}

impl ControllerSpec {
    /// Which kind of controller this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            ControllerSpec::OpenLoop(_) => ControllerKind::OpenLoop,
            ControllerSpec::Pid(_) => ControllerKind::Pid,
            ControllerSpec::FuzzyPid(_) => ControllerKind::FuzzyPid,
            ControllerSpec::Lqr(_) => ControllerKind::Lqr,
            ControllerSpec::Nonlinear(_) => ControllerKind::Nonlinear,
            ControllerSpec::JumpUp(_) => ControllerKind::JumpUp,
            ControllerSpec::Turn(_) => ControllerKind::Turn,
            ControllerSpec::Fall(_) => ControllerKind::Fall,
            ControllerSpec::Walk(_) => ControllerKind::Walk,
            ControllerSpec::Custom(c) => {
                ControllerKind::Custom(registry::find(&c.name).unwrap_or("unregistered"))
            }
        }
    }

    /// The reference the controller follows given the scene's `base`: a turn's own heading
    /// profile in yaw, the scene's for every other kind. What a board is streamed too.
    pub fn reference(&self, base: Reference) -> Reference {
        match self {
            ControllerSpec::Turn(t) => t.reference(base),
            _ => base,
        }
    }

    /// Builds the controller for `model` at step `dt` (s) tracking `reference`, computing in
    /// `precision`; `engine` is the compiled rule base of a fuzzy PID.
    pub fn build(
        &self,
        model: &Model,
        reference: Reference,
        dt: f64,
        precision: Precision,
        engine: impl FnOnce() -> FuzzyEngine,
    ) -> Result<Box<dyn Controller>, BuildError> {
        match precision {
            Precision::F64 => self.build_in::<f64>(model, reference, dt, precision, engine),
            Precision::F32 => self.build_in::<f32>(model, reference, dt, precision, engine),
        }
    }

    /// [`ControllerSpec::build`] in the scalar `T`.
    fn build_in<T: Real>(
        &self,
        model: &Model,
        reference: Reference,
        dt: f64,
        precision: Precision,
        engine: impl FnOnce() -> FuzzyEngine,
    ) -> Result<Box<dyn Controller>, BuildError> {
        Ok(match self {
            ControllerSpec::OpenLoop(s) => Box::new(OpenLoop::new(s.clone())),
            ControllerSpec::Pid(s) => Box::new(Pid::<T>::new(*s, reference)),
            ControllerSpec::FuzzyPid(s) => {
                Box::new(FuzzyPid::<T>::new(s.clone(), engine(), reference))
            }
            ControllerSpec::Lqr(s) => Box::new(Lqr::<T>::new(s, model, reference, dt)?),
            ControllerSpec::Nonlinear(s) => Box::new(Nonlinear::<T>::new(s, model, reference)),
            ControllerSpec::JumpUp(_) | ControllerSpec::Fall(_) | ControllerSpec::Walk(_) => {
                return Err(BuildError::JumpUpNeedsScene);
            }
            ControllerSpec::Turn(t) => Box::new(turn::Turn::new(Box::new(Lqr::<T>::new(
                &t.law,
                model,
                t.reference(reference),
                dt,
            )?))),
            ControllerSpec::Custom(c) => {
                let cx = registry::Context {
                    model,
                    reference,
                    dt,
                    precision,
                };
                registry::build(&c.name, &c.settings, &cx).map_err(BuildError::Custom)?
            }
        })
    }
}

/// Why a controller could not be built from its settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The LQR design failed.
    #[error(transparent)]
    Lqr(#[from] lqr::LqrError),
    /// A jump-up, a fall or a walk needs its scene (the brakes, the catching controllers):
    /// see [`crate::scene::Scene::build_controller`].
    #[error(
        "a jump-up, a fall or a walk is built by its scene (it needs the brake and the \
         catching controllers)"
    )]
    JumpUpNeedsScene,
    /// A registered kind's constructor refused its settings.
    #[error("{0}")]
    Custom(String),
}
