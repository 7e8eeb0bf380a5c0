//! What acts on the cube from outside, as both Rapier plants apply it: the wrench's force and
//! an impulse spread over the step as forces at their points (the engine's own first-order way
//! of taking a blow), and the work they do.

use nalgebra::Vector3;
use rapier3d_f64::prelude::RigidBody;

use super::body::to_glam;
use crate::model::CubeState;
use crate::plant::PlantInput;

/// Adds `input`'s wrench force and impulse (over `dt` s) to `rb` at their points of the cube,
/// which is at `before`. Returns their torque about O, the wrench's pure torque included, and
/// their total force (world frame), for [`work`]; `None` when neither acts. The pure torque
/// itself is the caller's to add.
pub(super) fn add_forces(
    rb: &mut RigidBody,
    input: &PlantInput,
    before: &CubeState,
    dt: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let w = &input.wrench;
    let wrench = (!w.is_zero()).then_some((w.force, w.point));
    let blow = input.impulse.map(|i| (i.linear / dt, i.point));
    if wrench.is_none() && blow.is_none() {
        return None;
    }
    let (mut torque, mut force_total) = (w.torque, Vector3::zeros());
    for (force, point) in [wrench, blow].into_iter().flatten() {
        let arm = before.q * point;
        rb.add_force_at_point(to_glam(&force), to_glam(&(arm + before.position)), true);
        force_total += force;
        torque += arm.cross(&force);
    }
    Some((torque, force_total))
}

/// The work over a step of `dt` s of a torque about O and a force at O (world frame), held
/// from `before` to `after`: the power's trapezoid over the world rates and O's velocity, J.
pub(super) fn work(
    (torque, force): (Vector3<f64>, Vector3<f64>),
    before: &CubeState,
    after: &CubeState,
    dt: f64,
) -> f64 {
    let w0 = before.q * before.omega;
    let w1 = after.q * after.omega;
    let v = before.velocity + after.velocity;
    (torque.dot(&(w0 + w1)) + force.dot(&v)) * 0.5 * dt
}
