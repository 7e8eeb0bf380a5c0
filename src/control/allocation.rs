//! Turns the body torque a controller wants into wheel voltages, shared by every controller.
//!
//! The cube feels -A tau from rotor torques tau, so tau = -A^T tau_body (A is orthonormal);
//! inverting eq. (8) gives v = Rm tau / Kt + Kb Omega. The plant clips to the supply limit.

use nalgebra::Vector3;

use crate::model::Model;

/// Rotor torques (N m) that put `body_torque` (N m, about x_B, y_B, z_B) on the cube.
pub fn rotor_torques(model: &Model, body_torque: &Vector3<f64>) -> Vector3<f64> {
    -(model.a.transpose() * body_torque)
}

/// Wheel voltages (V, before the supply limit) that produce `body_torque` (N m) on the cube at
/// the measured wheel speeds `wheel_speed` (rad/s).
pub fn volts_for_body_torque(
    model: &Model,
    body_torque: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
) -> Vector3<f64> {
    let p = &model.params;
    rotor_torques(model, body_torque) * (p.rm / p.kt) + p.kb * wheel_speed
}
