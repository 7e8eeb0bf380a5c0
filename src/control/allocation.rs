//! Turns the body torque a controller wants into wheel voltages, shared by every controller.
//!
//! The cube feels -A tau from rotor torques tau, so tau = -A^T tau_body (A is orthonormal);
//! inverting eq. (8) gives v = Rm tau / Kt + Kb Omega.
//!
//! When that asks for more than the supply limit (or the driver current limit) allows, the
//! torque is scaled down as a whole, so the cube still gets a torque in the direction asked
//! for. Clipping each motor on its own would turn a large roll command into a yaw torque.

use nalgebra::Vector3;

use crate::model::Model;

/// Rotor torques (N m) that put `body_torque` (N m, about x_B, y_B, z_B) on the cube.
pub fn rotor_torques(model: &Model, body_torque: &Vector3<f64>) -> Vector3<f64> {
    -(model.a.transpose() * body_torque)
}

/// The largest s in [0, 1] such that the torques s tau are within the driver current limit
/// and need at most the supply voltage at wheel speeds `wheel_speed` (rad/s).
pub fn feasible_scale(model: &Model, tau: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> f64 {
    let p = &model.params;
    let mut s = 1.0f64;
    for j in 0..3 {
        let drive = p.rm / p.kt * tau[j];
        if drive == 0.0 {
            continue;
        }
        let emf = p.kb * wheel_speed[j];
        // v = s drive + emf must stay within [-v_max, v_max].
        let bound = if drive > 0.0 {
            p.v_max - emf
        } else {
            -p.v_max - emf
        };
        s = s.min((bound / drive).max(0.0));
        if let Some(i_max) = p.i_max {
            s = s.min(p.kt * i_max / tau[j].abs());
        }
    }
    s.clamp(0.0, 1.0)
}

/// Wheel voltages (V) that produce `body_torque` (N m) on the cube at the measured wheel
/// speeds `wheel_speed` (rad/s), scaled as a whole to what the supply and driver allow.
pub fn volts_for_body_torque(
    model: &Model,
    body_torque: &Vector3<f64>,
    wheel_speed: &Vector3<f64>,
) -> Vector3<f64> {
    let p = &model.params;
    let tau = rotor_torques(model, body_torque);
    let s = feasible_scale(model, &tau, wheel_speed);
    tau * (s * p.rm / p.kt) + p.kb * wheel_speed
}
