//! The floor in the engine: a half-space under the world and the cube's box against it.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use super::body::pose_to_glam;
use crate::model::Model;
use crate::model::support::Floor;

/// The floor and the cube's box: a half-space below z_W = 0 on the ground body and a cuboid of
/// side s centred on the centre of mass with its faces normal to the wheel axes. Neither has
/// density: the cube's mass properties are its split of the locked inertia.
pub(super) fn add_floor(
    world: &mut PhysicsWorld,
    ground: RigidBodyHandle,
    cube: RigidBodyHandle,
    model: &Model,
    floor: &Floor,
    offset: &Vector3<f64>,
) -> ColliderHandle {
    let plane = ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(Vector::Z))
        .friction(floor.friction)
        .restitution(floor.restitution)
        .density(0.0);
    world.insert_collider(plane, Some(ground));
    let h = model.side / 2.0;
    let frame = UnitQuaternion::from_matrix(&model.a);
    let cuboid = ColliderBuilder::cuboid(h, h, h)
        .position(pose_to_glam(&frame, &(model.r_c - offset)))
        .friction(floor.friction)
        .restitution(floor.restitution)
        .density(0.0);
    world.insert_collider(cuboid, Some(cube))
}
