//! Wheel brakes in the engine: a wheel joint's velocity motor held at zero with the brake
//! torque as its limit.

use rapier3d_f64::prelude::{GenericJoint, JointAxis};

/// Damping of the brake's velocity motor (acceleration-based): large enough that the rotor
/// stops within a step when the brake can hold it.
const BRAKE_GAIN: f64 = 1e6;

/// A wheel joint braked with up to `torque` (N m; zero releases it): its velocity motor held
/// at zero with the torque as its limit.
pub(super) fn hold(joint: &mut GenericJoint, torque: f64) {
    let gain = if torque > 0.0 { BRAKE_GAIN } else { 0.0 };
    joint.set_motor_velocity(JointAxis::AngX, 0.0, gain);
    joint.set_motor_max_force(JointAxis::AngX, torque);
}
