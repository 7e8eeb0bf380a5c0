//! Wheel brakes in the engine: a wheel joint's velocity motor held at zero with the brake
//! torque as its limit.

use rapier3d_f64::prelude::{GenericJoint, JointAxis};

use super::Mount;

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

impl super::RapierPlant {
    /// Engages or releases the wheel brakes (holding torques, N m; zero releases).
    pub(super) fn set_brakes(&mut self, brake: &[f64; 3]) {
        if *brake == self.brake {
            return;
        }
        self.brake = *brake;
        match self.mount {
            Mount::Multibody {
                joint, wheel_links, ..
            } => {
                if let Some((mb, _)) = self.world.multibody_joints.get_mut(joint) {
                    for (j, id) in wheel_links.iter().enumerate() {
                        if let Some(link) = mb.link_mut(*id) {
                            hold(&mut link.joint.data, brake[j]);
                        }
                    }
                }
            }
            Mount::Impulse { joints } => {
                for (j, h) in joints.iter().enumerate() {
                    if let Some(joint) = self.world.impulse_joints.get_mut(*h, true) {
                        hold(&mut joint.data, brake[j]);
                    }
                }
            }
        }
    }
}
