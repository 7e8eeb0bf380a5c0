//! The cube as one Rapier body with its wheels as rotors inside it (a gyrostat): the fast form
//! for contact.
//!
//! The body carries everything but the rotors' spin: mass m, centre of mass r_c and the
//! inertia J_b = J - Iw A A^T (the locked inertia less each rotor's axial inertia; their mass
//! and transverse inertia stay in the body). Rotor j spins at Omega_j relative to the body, its
//! absolute spin s_j = a_j . w + Omega_j. With the rotors' momentum h_r = Iw A s (in B), the
//! body obeys
//!
//! ```text
//! J_b w' + w x J_b w = tau_ext - A tau - w x h_r        (Euler, in B)
//! Iw s_j' = tau_j                                      (each rotor, about its axis)
//! ```
//!
//! Rapier integrates the first with its own gyroscopic term w x J_b w (for a free body its
//! explicit, momentum-preserving one; for a multibody link its Coriolis terms). The plant adds
//! the rest, -A tau - w x h_r = -R^T d(R h_r)/dt, as an external torque held over the step: the
//! change of the rotors' world-frame momentum R h_r over the step, with h_r at its end known
//! exactly (h_r += A tau dt) and R at its end predicted at the starting rate; what the
//! prediction missed is given to the body over the next step, so the total momentum is kept.
//! After the step each rotor moves by Omega_j += tau_j dt / Iw - a_j . (w_after - w_before)
//! (so an impact, which cannot torque a free rotor about its axis, leaves its absolute spin
//! alone). A brake or a seized
//! rotor is a rotor torque: the one that stops the rotor over the step (through the coupling
//! K = I / Iw + A^T J_b^-1 A), limited to the brake's torque.
//!
//! Supports: the floor (a free rigid body, its box against the half-space, as the multibody
//! plant's floor), a pivot or an edge (a multibody of one link on a ball joint or a hinge at
//! O, reduced coordinates as the default plant's).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use super::body::{BodyMass, from_glam, mass_properties, pose_to_glam, quat_from_glam, to_glam};
use super::external;
use super::floor::{add_floor, read_contacts};
use super::{attach_to_ground, root_displacement};
use crate::model::{CubeState, Model, MotorOutput, Support};
use crate::plant::{
    BuildError, Contact, Plant, PlantConfig, PlantInput, PlantKind, Rotorless, lock,
};

/// How the body hangs.
enum Root {
    /// Free on the floor: a rigid body, its frame at the centre of mass.
    Free,
    /// A multibody link on a ball joint or a hinge at O.
    Joint {
        joint: MultibodyJointHandle,
        link: usize,
    },
}

/// The cube as one rigid body and three rotors (see the module doc).
pub struct GyrostatPlant {
    model: Model,
    support: Support,
    world: PhysicsWorld,
    cube: RigidBodyHandle,
    root: Root,
    collider: Option<ColliderHandle>,
    /// Where the body's Rapier frame sits in B: the centre of mass on the floor, O on a joint.
    root_offset: Vector3<f64>,
    /// The inverse of the body's inertia about the point it turns about (the centre of mass
    /// when free, O on a joint), in B: the rotor-body coupling a brake solves with.
    body_inertia_inv: Matrix3<f64>,
    state: CubeState,
    /// The rotors' momentum the body should have given up over the last step and did not
    /// (the turn of the step predicted at its starting rate), world frame, N m s: given up
    /// over the next, so that the total is kept.
    momentum_debt: Vector3<f64>,
    work: f64,
    external_work: f64,
    dt: f64,
    contacts: Vec<Contact>,
}

impl GyrostatPlant {
    /// The plant on the scene's support, in the state `config.initial`.
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        let model = config.model.clone();
        let p = &model.params;
        let r = model.r_c;
        let body = Rotorless::of(&model);
        let about_com = body.about_com;
        let free = config.support.is_floating();
        let offset = if free { r } else { Vector3::zeros() };
        let turn_about = if free { about_com } else { body.about_o };
        let body_inertia_inv = body.inverse(&turn_about)?;
        let mass = BodyMass {
            mass: p.m,
            com: r - offset,
            inertia: about_com,
        };
        let mut world = PhysicsWorld::new();
        world.gravity = to_glam(&model.gravity_world());
        world.integration_parameters.dt = config.dt;
        world.integration_parameters.num_solver_iterations = config.substeps.max(1);
        let s0 = &config.initial;
        let origin = if free { s0.position } else { Vector3::zeros() };
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let cube = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_to_glam(&s0.q, &(origin + s0.q * offset)))
                .can_sleep(false)
                .additional_mass_properties(mass_properties(&mass)),
        );
        let mut collider = None;
        if let Support::Floor(floor) = config.support {
            collider = Some(add_floor(&mut world, ground, cube, &model, &floor, &offset));
        }
        let colliders = &world.colliders;
        world.bodies[cube].recompute_mass_properties_from_colliders(colliders);
        let root = if free {
            Root::Free
        } else {
            let joint = attach_to_ground(&mut world, ground, cube, &model, config.support, &s0.q)
                .expect("a pivot or an edge joins the cube to the ground");
            let link = world
                .multibody_joints
                .rigid_body_link(cube)
                .expect("the cube is a link")
                .id;
            Root::Joint { joint, link }
        };
        let mut plant = Self {
            model,
            support: config.support,
            world,
            cube,
            root,
            collider,
            root_offset: offset,
            body_inertia_inv,
            state: *s0,
            momentum_debt: Vector3::zeros(),
            work: 0.0,
            external_work: 0.0,
            dt: config.dt,
            contacts: Vec::new(),
        };
        plant.set_state(s0);
        Ok(plant)
    }

    /// The locked inertia about O in B that the plant holds: Rapier's body (its mass
    /// properties as Rapier keeps them, colliders included) with the rotors' axial inertia
    /// added back, kg m^2.
    pub fn locked_inertia_about_pivot(&self) -> Matrix3<f64> {
        let rb = &self.world.bodies[self.cube];
        let props = &rb.mass_properties().local_mprops;
        let m = props.reconstruct_inertia_matrix().to_cols_array_2d();
        let body = BodyMass {
            mass: props.mass(),
            com: from_glam(props.local_com) + self.root_offset,
            inertia: Matrix3::from_fn(|i, j| m[j][i]),
        };
        let a = &self.model.a;
        body.about_pivot() + self.model.params.iw * a * a.transpose()
    }

    /// The body's mass as Rapier holds it, kg.
    pub fn total_mass(&self) -> f64 {
        self.world.bodies[self.cube]
            .mass_properties()
            .local_mprops
            .mass()
    }

    /// Puts the body in state `s` (the rotors are the plant's own numbers).
    fn set_state(&mut self, s: &CubeState) {
        match self.root {
            Root::Free => {
                let frame = s.position + s.q * self.root_offset;
                let rb = &mut self.world.bodies[self.cube];
                rb.set_position(pose_to_glam(&s.q, &frame), true);
                let w = s.q * s.omega;
                let com = frame;
                rb.set_linvel(to_glam(&(s.velocity + w.cross(&(com - s.position)))), true);
                rb.set_angvel(to_glam(&w), true);
            }
            Root::Joint { joint, link } => {
                let bodies = &self.world.bodies;
                let (mb, _) = self
                    .world
                    .multibody_joints
                    .get_mut(joint)
                    .expect("the cube's multibody exists");
                // The root becomes fixed at the first forward kinematics.
                mb.forward_kinematics(bodies, true);
                mb.damping_mut().fill(0.0);
                let mut disp = vec![0.0; mb.ndofs()];
                root_displacement(mb, link, &self.model, self.support, &s.q, &mut disp);
                mb.apply_displacements(&disp);
                let w = s.q * s.omega;
                let mut vel = mb.generalized_velocity_mut();
                match self.support {
                    Support::Edge(e) => vel[0] = s.omega.dot(&self.model.a.column(e.index())),
                    _ => (0..3).for_each(|i| vel[i] = w[i]),
                }
                mb.forward_kinematics(bodies, true);
                mb.update_rigid_bodies(&mut self.world.bodies, true);
            }
        }
        self.state = CubeState {
            wheel_speed: s.wheel_speed,
            wheel_angle: s.wheel_angle,
            ..self.read_body(s.t)
        };
    }

    /// The body's attitude, rates, O and its velocity at time `t`, the rotors as they were.
    fn read_body(&self, t: f64) -> CubeState {
        let (q, omega_world, position, velocity) = match self.root {
            Root::Free => {
                let rb = &self.world.bodies[self.cube];
                let pose = rb.position();
                let q = quat_from_glam(pose.rotation);
                let position = from_glam(pose.translation) - q * self.root_offset;
                let w = from_glam(rb.angvel());
                let com = from_glam(rb.center_of_mass());
                let velocity = from_glam(rb.linvel()) + w.cross(&(position - com));
                (q, w, position, velocity)
            }
            Root::Joint { joint, link } => {
                let (mb, _) = self
                    .world
                    .multibody_joints
                    .get(joint)
                    .expect("the cube's multibody exists");
                let l = mb.link(link).expect("the cube link exists");
                let q = quat_from_glam(l.local_to_world().rotation);
                let v = mb.joint_velocity(l);
                let w = match self.support {
                    Support::Edge(e) => v[0] * (q * self.model.a.column(e.index()).into_owned()),
                    _ => Vector3::new(v[0], v[1], v[2]),
                };
                (q, w, Vector3::zeros(), Vector3::zeros())
            }
        };
        CubeState {
            t,
            q,
            omega: q.inverse_transform_vector(&omega_world),
            position,
            velocity,
            ..self.state
        }
    }
}

impl Plant for GyrostatPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::RapierRigid
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn state(&self) -> CubeState {
        self.state
    }

    fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        let before = self.state;
        let (a, iw) = (self.model.a, self.model.params.iw);
        let out = input.motors.drive(&input.volts, &before.wheel_speed);
        let held = lock::holding(
            &self.body_inertia_inv,
            &a,
            iw,
            input,
            &out.torque,
            &before.wheel_speed,
            self.dt,
        );
        let rotor = out.torque + held;
        let gravity = to_glam(&input.gravity);
        if self.world.gravity != gravity {
            self.world.gravity = gravity;
        }
        // The rotors' momentum (world frame) before and, turned at the present rate, after:
        // the body takes what they gain, and what the prediction missed last step.
        let h0 = iw * a * (a.transpose() * before.omega + before.wheel_speed);
        let h1 = h0 + a * rotor * self.dt;
        let turned = before.q * UnitQuaternion::from_scaled_axis(before.omega * self.dt);
        let predicted = before.q * h0 - turned * h1;
        let on_body = (predicted + self.momentum_debt) / self.dt;
        let rb = &mut self.world.bodies[self.cube];
        rb.reset_torques(true);
        rb.reset_forces(true);
        rb.add_torque(to_glam(&on_body), true);
        if !input.wrench.is_zero() || input.impulse.is_some() {
            rb.add_torque(to_glam(&input.wrench.torque), true);
        }
        let external = external::add_forces(rb, input, &before, self.dt);

        self.world.step();
        let body = self.read_body(before.t + self.dt);
        self.momentum_debt = before.q * h0 - body.q * h1 - predicted;
        let speed = before.wheel_speed + rotor * (self.dt / iw)
            - a.transpose() * (body.omega - before.omega);
        self.state = CubeState {
            wheel_speed: speed,
            wheel_angle: before.wheel_angle + speed * self.dt,
            ..body
        };
        if let Some(e) = external {
            self.external_work += external::work(e, &before, &self.state, self.dt);
        }
        self.work += rotor.dot(&(before.wheel_speed + speed)) * 0.5 * self.dt;
        if let Some(collider) = self.collider {
            read_contacts(&self.world, collider, self.dt, &mut self.contacts);
        }
        out
    }

    fn motor_work(&self) -> f64 {
        self.work
    }

    fn external_work(&self) -> f64 {
        self.external_work
    }
}
