//! Plants: the physics behind one small trait.
//!
//! A plant takes a [`PlantInput`] (the applied volts, the motors as they are, an external
//! wrench on the cube, an impulse, the direction of gravity) and advances by one fixed step; it
//! reports the shared [`CubeState`]. Four plants run any scene:
//! - [`rapier::RapierPlant`]: the cube and its wheels as a Rapier multibody (the default);
//! - [`rapier::GyrostatPlant`]: the cube as one Rapier body with its wheels as rotors inside
//!   it, the fast form for contact;
//! - [`exact::ExactPlant`]: the exact rigid-body equations, RK4; on the floor
//!   [`contact::ContactPlant`], the same equations with the eight vertices' contacts;
//! - [`paper::PaperPlant`]: the paper's Lagrangian model (eq. 11, corrected), RK4.

pub(crate) mod contact;
pub mod exact;
pub(crate) mod held;
pub(crate) mod paper;
pub(crate) mod rapier;

pub use contact::ContactPlant;
pub use paper::PaperPlant;
pub use rapier::{Form, GyrostatPlant, RapierPlant};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::motor::Motors;
use crate::model::{CubeState, Model, MotorOutput, Support};

/// Why a plant cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(
        "the rapier plant cannot split the parameters into cube and wheels: {0} \
         (increase ix, iy, iz or decrease iw)"
    )]
    /// The mass split between cube and wheels is impossible.
    MassSplit(String),
    #[error("the {plant} plant cannot model the {support} support ({why})")]
    /// The plant does not model this support.
    Unsupported {
        /// The plant asked for.
        plant: &'static str,
        /// The support asked for.
        support: &'static str,
        /// Why it cannot.
        why: &'static str,
    },
}

/// Which plant runs a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum PlantKind {
    #[default]
    /// Rapier multibody.
    Rapier,
    /// Rapier, the cube one rigid body with its wheels as rotors inside it: the fast form
    /// for contact.
    RapierRigid,
    /// Exact rigid-body equations.
    Exact,
    /// The paper's Lagrangian model.
    Paper,
}

impl PlantKind {
    /// Every plant.
    pub const ALL: [PlantKind; 4] = [
        PlantKind::Rapier,
        PlantKind::RapierRigid,
        PlantKind::Exact,
        PlantKind::Paper,
    ];

    /// Whether Rapier runs it (and its limits, such as the largest speed, apply).
    pub fn is_rapier(self) -> bool {
        matches!(self, PlantKind::Rapier | PlantKind::RapierRigid)
    }

    /// Lower-case name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Rapier => "rapier",
            PlantKind::RapierRigid => "rapier-rigid",
            PlantKind::Exact => "exact",
            PlantKind::Paper => "paper",
        }
    }
}

/// An external force and torque on the cube, held over a step (like MuJoCo's `xfrc_applied`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, world frame, N.
    pub force: Vector3<f64>,
    /// Where the force acts: a point of the cube in its body frame B, m.
    pub point: Vector3<f64>,
    /// Pure torque, world frame, N m.
    pub torque: Vector3<f64>,
}

impl Wrench {
    #[inline]
    /// Whether the wrench is zero.
    pub fn is_zero(&self) -> bool {
        self.force == Vector3::zeros() && self.torque == Vector3::zeros()
    }

    /// Torque about the pivot O in the body frame at attitude `q`, N m.
    pub fn torque_about_pivot_body(&self, q: &nalgebra::UnitQuaternion<f64>) -> Vector3<f64> {
        self.point.cross(&q.inverse_transform_vector(&self.force))
            + q.inverse_transform_vector(&self.torque)
    }
}

/// A blow: a linear impulse on the cube at one of its points, at the start of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impulse {
    /// Impulse, world frame, N s.
    pub linear: Vector3<f64>,
    /// Where it acts, body frame B, m.
    pub point: Vector3<f64>,
}

/// What drives a plant over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantInput {
    /// Volts the drivers apply (after the supply limit and PWM: [`Motors::apply`]), V.
    pub volts: Vector3<f64>,
    /// The motor law with its faults, evaluated by the plant as often as it integrates.
    pub motors: Motors,
    /// External wrench on the cube, held over the step.
    pub wrench: Wrench,
    /// Impulse at the start of the step.
    pub impulse: Option<Impulse>,
    /// Gravity, world frame, m/s^2 (turned when the floor tilts).
    pub gravity: Vector3<f64>,
    /// Wheel brakes: the most torque each can hold, N m (zero: released).
    pub brake: [f64; 3],
}

/// A point where the floor touches the cube, and the force it exerts there.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contact {
    /// World frame, m.
    pub point: Vector3<f64>,
    /// Normal force of the floor on the cube, world frame, N.
    pub force: Vector3<f64>,
}

impl PlantInput {
    /// Commanded `volts` through healthy motors with nothing else acting.
    pub fn volts(model: &Model, volts: &Vector3<f64>) -> Self {
        let motors = Motors::healthy(&model.params);
        Self {
            volts: motors.apply(volts),
            motors,
            wrench: Wrench::default(),
            impulse: None,
            gravity: model.gravity_world(),
            brake: [0.0; 3],
        }
    }
}

/// A simulated cube. Advances in fixed steps of `dt` with the input held over the step.
/// `Send`, so that many rigs step in parallel.
pub trait Plant: Send {
    /// Which plant this is.
    fn kind(&self) -> PlantKind;
    /// The model the plant runs (the scene's true parameters).
    fn model(&self) -> &Model;
    /// The current state.
    fn state(&self) -> CubeState;
    /// Applies `input` for one step and advances time. Returns what the motors did at the
    /// start of the step.
    fn step(&mut self, input: &PlantInput) -> MotorOutput;
    /// Mechanical work the rotor torques (motors and bearing friction) have done on the rotors
    /// since the start, J (the integral of tau . Omega, as consistently as the plant allows).
    fn motor_work(&self) -> f64;
    /// Work the external wrenches and impulses have done on the cube since the start, J.
    fn external_work(&self) -> f64;
    /// Where the floor touched the cube over the last step (empty off the floor).
    fn contacts(&self) -> &[Contact] {
        &[]
    }

    /// One step of commanded `volts` through healthy motors, nothing else acting.
    fn step_volts(&mut self, volts: &Vector3<f64>) -> MotorOutput {
        let input = PlantInput::volts(self.model(), volts);
        self.step(&input)
    }
}

/// Everything needed to build any plant.
#[derive(Debug, Clone)]
pub struct PlantConfig {
    /// The model to simulate.
    pub model: Model,
    /// The starting state.
    pub initial: CubeState,
    /// What holds the cube up.
    pub support: Support,
    /// Physics step, s.
    pub dt: f64,
    /// Substeps per step: Rapier's, and the exact plant's on the floor (ignored elsewhere).
    pub substeps: usize,
}

/// The cube body without the rotors' spin, as the one-body forms carry it: J - Iw A A^T about O
/// and about the centre of mass (B, kg m^2; the rotors' mass and transverse inertia stay in it).
pub(crate) struct Rotorless {
    /// About O.
    pub(crate) about_o: Matrix3<f64>,
    /// About the centre of mass.
    pub(crate) about_com: Matrix3<f64>,
}

impl Rotorless {
    /// The rotorless body of `model`.
    pub(crate) fn of(model: &Model) -> Self {
        let p = &model.params;
        let about_o = model.j - p.iw * model.a * model.a.transpose();
        let r = model.r_c;
        let shift = p.m * (r.norm_squared() * Matrix3::identity() - r * r.transpose());
        Self {
            about_com: about_o - shift,
            about_o,
        }
    }

    /// The inverse of `inertia` (one of the two), refused when the body about its centre of mass
    /// is not positive definite (a rotor too large for its cube).
    pub(crate) fn inverse(&self, inertia: &Matrix3<f64>) -> Result<Matrix3<f64>, BuildError> {
        let least = nalgebra::SymmetricEigen::new(self.about_com)
            .eigenvalues
            .min();
        inertia
            .try_inverse()
            .filter(|_| least > 0.0)
            .ok_or_else(|| {
                BuildError::MassSplit(format!(
                    "the body's inertia about its centre of mass less the rotors' axial \
                     inertia would not be positive (least principal value {least:.3e} kg m^2)"
                ))
            })
    }
}

/// Builds the plant of the given kind, held at its initial attitude until `held_s` (s) when
/// that is after the start ([`held`]).
pub fn build_held(
    kind: PlantKind,
    config: &PlantConfig,
    held_s: f64,
) -> Result<Box<dyn Plant>, BuildError> {
    if held_s > config.initial.t {
        Ok(Box::new(held::Held::new(kind, config.clone(), held_s)?))
    } else {
        build(kind, config)
    }
}

/// Builds the plant of the given kind.
pub fn build(kind: PlantKind, config: &PlantConfig) -> Result<Box<dyn Plant>, BuildError> {
    Ok(match kind {
        PlantKind::Rapier => Box::new(rapier::RapierPlant::new(config)?),
        PlantKind::RapierRigid => Box::new(rapier::GyrostatPlant::new(config)?),
        PlantKind::Exact => match config.support {
            Support::Floor(_) => Box::new(contact::ContactPlant::new(config)?),
            _ => Box::new(exact::ExactPlant::new(config)?),
        },
        PlantKind::Paper => Box::new(paper::PaperPlant::new(config)?),
    })
}

/// Parameters valid for the model but outside what the Rapier multibody reproduces, as
/// (field, rule). Parry and Rapier drop masses, inertias and products of them below their
/// thresholds, which can freeze a scaled-down cube while the exact model falls; so the
/// locked inertia Rapier holds is compared with J, and one step from a tilt with the exact
/// plant's.
pub fn rapier_fidelity(model: &Model, dt: f64, substeps: usize) -> Vec<(String, String)> {
    let tilt = crate::model::frames::quat_from_angles(&Vector3::new(0.1, -0.1, 0.0));
    let config = PlantConfig {
        model: model.clone(),
        initial: CubeState {
            q: tilt,
            ..CubeState::upright()
        },
        support: Support::Pivot,
        dt,
        substeps,
    };
    let Ok(mut rapier) = rapier::RapierPlant::new(&config) else {
        return Vec::new();
    };
    let j = rapier.locked_inertia_about_pivot();
    let inertia_error = (j - model.j).amax() / model.j.amax();
    let mass_error = (rapier.total_mass() - model.params.m).abs() / model.params.m;
    let Ok(mut exact) = exact::ExactPlant::new(&config) else {
        return Vec::new();
    };
    rapier.step_volts(&Vector3::zeros());
    exact.step_volts(&Vector3::zeros());
    let expected = exact.state().omega.norm();
    let motion_error = (rapier.state().omega - exact.state().omega).norm() / expected;
    let faithful =
        inertia_error < 1e-6 && mass_error < 1e-6 && (expected == 0.0 || motion_error < 0.01);
    if faithful {
        return Vec::new();
    }
    vec![(
        "params".into(),
        format!(
            "the rapier plant does not reproduce these masses and inertias (locked inertia off \
             by {inertia_error:.1e}, mass by {mass_error:.1e}, body rate after one step from a \
             tilt by {motion_error:.1e}, all relative): Rapier drops values below its \
             thresholds and the cube freezes or drifts while the exact model falls; scale the \
             parameters towards SI magnitudes or use the exact plant"
        ),
    )]
}

/// Seized rotors: the constraint that holds a rotor's speed relative to the cube.
///
/// With the cube's inverse inertia `m_inv` (the plant's own: exact or paper) and a rotor torque
/// lambda_k added on each seized wheel k, Omega_j' = tau_j / Iw - a_j . w' changes by
/// K lambda with K_jk = delta_jk / Iw + a_j . m_inv a_k. The lock solves K lambda = -Omega'_L
/// for the seized set L, and at the moment of seizing the same K turns the rotors' speeds into
/// the internal impulse that stops them.
pub mod lock {
    use nalgebra::{Matrix3, Vector3};

    fn gain(m_inv: &Matrix3<f64>, a: &Matrix3<f64>, iw: f64, seized: &[bool; 3]) -> Matrix3<f64> {
        let mut k = a.transpose() * m_inv * a + Matrix3::identity() / iw;
        for j in 0..3 {
            if !seized[j] {
                for i in 0..3 {
                    k[(i, j)] = if i == j { 1.0 } else { 0.0 };
                    k[(j, i)] = if i == j { 1.0 } else { 0.0 };
                }
            }
        }
        k
    }

    /// The rotor torques (N m) that cancel `wheel_accel` (rad/s^2) on the seized wheels.
    pub fn torques(
        m_inv: &Matrix3<f64>,
        a: &Matrix3<f64>,
        iw: f64,
        seized: &[bool; 3],
        wheel_accel: &Vector3<f64>,
    ) -> Vector3<f64> {
        let rhs = Vector3::from_fn(|j, _| if seized[j] { -wheel_accel[j] } else { 0.0 });
        gain(m_inv, a, iw, seized)
            .try_inverse()
            .map(|k| k * rhs)
            .unwrap_or_default()
    }

    /// The rotor torques (N m) that hold the braked and seized rotors over a step of `dt` s,
    /// each braked one limited to its brake's torque, given the motors' torques `motor` and
    /// the rotors' speeds `wheel_speed` (rad/s), through the body's inverse inertia `m_inv`
    /// about the point it turns about.
    pub fn holding(
        m_inv: &Matrix3<f64>,
        a: &Matrix3<f64>,
        iw: f64,
        input: &crate::plant::PlantInput,
        motor: &Vector3<f64>,
        wheel_speed: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let seized = input.motors.seized;
        let held: [bool; 3] = std::array::from_fn(|j| seized[j] || input.brake[j] > 0.0);
        if !held.contains(&true) {
            return Vector3::zeros();
        }
        // Cancel the motor's acceleration and the speed left, over the step.
        let accel = motor / iw + wheel_speed / dt;
        let mut torque = torques(m_inv, a, iw, &held, &accel);
        for j in 0..3 {
            if !seized[j] && held[j] {
                torque[j] = torque[j].clamp(-input.brake[j], input.brake[j]);
            }
        }
        torque
    }

    /// Whether a rotor seizes now that was free at the last step.
    pub fn newly(seized: &[bool; 3], before: &[bool; 3]) -> bool {
        (0..3).any(|j| seized[j] && !before[j])
    }

    /// The rates (w, Omega) right after the seized wheels stop, from `omega` and `wheel_speed`;
    /// the seized wheels' speeds are exactly zero.
    pub fn stopped(
        m_inv: &Matrix3<f64>,
        a: &Matrix3<f64>,
        iw: f64,
        seized: &[bool; 3],
        omega: &Vector3<f64>,
        wheel_speed: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (dw, dom) = stop(m_inv, a, iw, seized, wheel_speed);
        let mut speeds = wheel_speed + dom;
        for (w, held) in speeds.iter_mut().zip(seized) {
            if *held {
                *w = 0.0;
            }
        }
        (omega + dw, speeds)
    }

    /// The jump (dw, dOmega) that stops the seized wheels spinning at `wheel_speed`.
    pub fn stop(
        m_inv: &Matrix3<f64>,
        a: &Matrix3<f64>,
        iw: f64,
        seized: &[bool; 3],
        wheel_speed: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let impulse = torques(m_inv, a, iw, seized, wheel_speed);
        let dw = -(m_inv * (a * impulse));
        let dom = impulse / iw - a.transpose() * dw;
        (dw, dom)
    }
}
