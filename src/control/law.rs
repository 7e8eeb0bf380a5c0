//! The control crate's corner laws in the loop: one adapter ([`Balancing`]) for the PID, the
//! fuzzy PID and the LQR, each a [`cubli_control::Law`] in the scalar `T`. It reads the
//! measured state in `T` (the attitude angles computed in `T` from the attitude rounded to it,
//! as a board computes them from its estimate) and follows the scene's reference.
//!
//! The PID, one loop per attitude axis with e = reference - angle (rad; yaw wrapped to the
//! short way round): u = kp e + I + kd d, I += ki e dt clamped to +-i_limit, d the derivative
//! of e through a first-order filter of time constant tf; u is the body torque about x_B, y_B
//! or z_B (N m). The fuzzy PID retunes kp, ki, kd each step (`fuzzy_pid`); the LQR is
//! designed from the scene (`lqr`).

use std::marker::PhantomData;

use cubli_control::pid::{self, PidGains};
use cubli_control::{Law, Measured, Real};
use nalgebra::Vector3;

use super::reference::Reference;
use super::{Command, Controller, Telemetry};
use crate::model::CubeState;

/// A law of the control crate in `T`, with the scene's reference: a [`Controller`].
#[derive(Clone)]
pub struct Balancing<T, L> {
    law: L,
    reference: Reference,
    real: PhantomData<fn() -> T>,
}

impl<T: Real, L: Law<T>> Balancing<T, L> {
    /// `law` following `reference`.
    pub fn of(law: L, reference: Reference) -> Self {
        Self {
            law,
            reference,
            real: PhantomData,
        }
    }

    /// The law inside.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The law inside, taken out.
    pub fn into_law(self) -> L {
        self.law
    }
}

impl<T: Real, L: Law<T> + Send> Controller for Balancing<T, L> {
    fn name(&self) -> &'static str {
        L::NAME
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let m = reading(measured, dt);
        let u = self.law.update(&m, &target(&self.reference, measured.t));
        Command::BodyTorque(u.map(T::to_f64))
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        Some(self.law.telemetry().to_f64())
    }
}

/// The conventional PID per attitude axis, in `T`.
pub type Pid<T = f64> = Balancing<T, pid::Pid<T>>;

impl<T: Real> Pid<T> {
    /// A PID with these gains (rounded to `T`) and attitude reference.
    pub fn new(gains: PidGains<f64>, reference: Reference) -> Self {
        Balancing::of(pid::Pid::new(gains.cast()), reference)
    }
}

/// What the control crate's laws read of `measured` with the control period `dt` (s), in
/// `T`: the attitude angles (computed in `T` from the attitude rounded to it), body rates and
/// wheel speeds.
pub(crate) fn reading<T: Real>(measured: &CubeState, dt: f64) -> Measured<T> {
    Measured::from_attitude(
        &measured.q.cast::<T>(),
        measured.omega.map(T::of),
        measured.wheel_speed.map(T::of),
        T::of(dt),
    )
}

/// The reference at time `t` (s), in `T`.
pub(crate) fn target<T: Real>(reference: &Reference, t: f64) -> Vector3<T> {
    reference.at(t).map(T::of)
}
