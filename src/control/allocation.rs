//! Turns the body torque a controller wants into wheel voltages, shared by every controller:
//! the control crate's allocation (`cubli_control::allocation`, where the method is told) with
//! the drive train of a model.
//!
//! The cube feels -A tau from rotor torques tau, so tau = -A^T tau_body; the volts invert
//! eq. (8), scaled as a whole to what the supply and the driver allow; with a failed wheel
//! the other two realise the tilt components.

use cubli_control::Real;
use cubli_control::allocation::{self, Drive};
use nalgebra::Vector3;

use super::Saturation;
use crate::model::Model;

/// The drive train of `model`: wheel axes, motor constants, limits.
pub fn drive(model: &Model) -> Drive<f64> {
    let p = &model.params;
    Drive {
        a: model.a,
        rm: p.rm,
        kt: p.kt,
        kb: p.kb,
        v_max: p.v_max,
        i_max: p.i_max,
    }
}

/// Rotor torques (N m) that put `body_torque` (N m, about x_B, y_B, z_B) on the cube.
pub fn rotor_torques(model: &Model, body_torque: &Vector3<f64>) -> Vector3<f64> {
    allocation::rotor_torques(&drive(model), body_torque)
}

/// Rotor torques (N m) of the two wheels other than `failed` that put the tilt components
/// (x_B, y_B) of `body_torque` on the cube; the failed wheel's is zero.
pub fn rotor_torques_without(
    model: &Model,
    body_torque: &Vector3<f64>,
    failed: usize,
) -> Vector3<f64> {
    allocation::rotor_torques_without(&drive(model), body_torque, failed)
}

/// The scale s of the torques s tau the supply and driver allow at `wheel_speed` (rad/s)
/// (see `cubli_control::allocation::feasible_scale`).
pub fn feasible_scale(model: &Model, tau: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> f64 {
    allocation::feasible_scale(&drive(model), tau, wheel_speed)
}

/// Wheel voltages (V) that produce `body_torque` (N m) on the cube at the measured wheel
/// speeds `wheel_speed` (rad/s), scaled as a whole to what the supply and driver allow.
pub fn volts_for_body_torque(
    model: &Model,
    body_torque: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
) -> Vector3<f64> {
    volts_for_body_torque_without(model, body_torque, wheel_speed, None)
}

/// [`volts_for_body_torque_without`] with the saturation rule `saturation`, computed in `T`
/// (the torque and speeds rounded to it, the volts widened back; exact in f64).
pub fn volts_in<T: Real>(
    model: &Model,
    body_torque: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
    failed: Option<usize>,
    saturation: Saturation,
) -> Vector3<f64> {
    let d = drive(model).cast::<T>();
    let (t, w) = (body_torque.map(T::of), wheel_speed.map(T::of));
    allocation::volts_saturating(&d, &t, &w, failed, saturation.rule()).map(T::to_f64)
}

/// [`volts_for_body_torque`] without the wheel `failed` (if any), tilt before yaw.
pub fn volts_for_body_torque_without(
    model: &Model,
    body_torque: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
    failed: Option<usize>,
) -> Vector3<f64> {
    allocation::volts_for_body_torque(&drive(model), body_torque, wheel_speed, failed)
}
