//! The floor in the engine: a half-space under the world and the cube's box against it.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use super::body::{from_glam, pose_to_glam};
use crate::model::Model;
use crate::model::support::Floor;
use crate::plant::Contact;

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

/// The contact points and forces between the cube's `collider` and the floor over the last
/// step of `dt` seconds, into `out`.
pub(super) fn read_contacts(
    world: &PhysicsWorld,
    collider: ColliderHandle,
    dt: f64,
    out: &mut Vec<Contact>,
) {
    out.clear();
    for pair in world.contact_pairs_with(collider) {
        let own = pair.collider1 == collider;
        for m in pair.solver_manifolds() {
            // The manifold's normal points from collider 1 to collider 2; the floor pushes the
            // cube along -normal when the cube is collider 1.
            let normal = from_glam(m.data.normal) * if own { -1.0 } else { 1.0 };
            let shape_pose =
                world.colliders[if own { pair.collider1 } else { pair.collider2 }].position();
            for p in &m.points {
                if p.data.impulse <= 0.0 {
                    continue;
                }
                let local = if own { p.local_p1 } else { p.local_p2 };
                out.push(Contact {
                    point: from_glam(shape_pose.transform_point(local)),
                    force: normal * (p.data.impulse / dt),
                });
            }
        }
    }
}
