//! The cube and its three wheels in rapier3d-f64, on any [`Support`].
//!
//! The cube's body frame is B itself (origin at the corner O); each wheel is a revolute link on
//! its face normal a_j. What holds the cube decides the root of the multibody:
//! - `Pivot`: a fixed ground body is the root and the cube hangs on it by a spherical joint at
//!   O, so the joint's rotation is the attitude q;
//! - `Edge(j)`: the same with a revolute joint along the edge from O in the direction a_j;
//! - `Floor`: the cube is the root, free in six dofs, with its real box (side 2 l / sqrt 3) as a
//!   cuboid collider against a half-space z_W < 0. The colliders have no density: the bodies'
//!   mass properties stay the split of the locked inertia (`body`), exactly diag(Ix, Iy, Iz).
//!   Rapier integrates a free root's translation at its frame origin with the velocity its
//!   dynamics treats as the centre of mass's, so the floor cube's Rapier frame sits at the cube
//!   link's centre of mass (`root_offset` from O, in B); O and its velocity are read through it.
//!
//! Motor torques enter as equal and opposite torques on wheel and cube (+tau_j a_j on wheel j,
//! -sum tau_j a_j on the cube), which the link jacobians map to exactly tau_j on the wheel dof
//! and nothing on the others. Default joint damping is zeroed and sleeping is disabled: either
//! silently corrupts the dynamics. A wheel brake is the wheel joint's velocity motor held at
//! zero with the brake's torque as its limit: a constraint that holds the rotor when it can and
//! slips at the limit when it cannot.
//!
//! On the floor the cube is instead a plain rigid body carrying its wheels on impulse joints
//! (`Form::ImpulseJoints`): the multibody takes contact impulses wrongly (Rapier issue 656; the
//! numbers are at [`Form`]).
//!
//! This is the only module that imports rapier; glam stays inside it.

mod body;
mod brake;
mod external;
mod floor;
mod gyrostat;

pub use body::{BodyMass, MassSplit};
pub use gyrostat::GyrostatPlant;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::math::Vector;
use rapier3d_f64::prelude::*;

use super::{BuildError, Contact, Plant, PlantConfig, PlantInput, PlantKind, lock};
use crate::model::{CubeState, Model, MotorOutput, Support};
use body::{from_glam, mass_properties, pose_to_glam, quat_from_glam, to_glam};
use floor::add_floor;

/// How the cube carries its wheels.
///
/// On the floor the multibody answers impacts wrongly (Rapier issue 656): dropped on an edge at
/// 1.18 m/s it turns at 2.96 rad/s about the edge with 0.53 rad/s about another axis, where the
/// impulse-momentum balance about the edge gives 2.44 rad/s about the edge alone; the
/// impulse-joint form gives 2.33 rad/s and 0.14 rad/s, and holds the corner balance as well
/// as the multibody (tests `floor::*`). So the floor uses impulse joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Form {
    /// One multibody: the ground or the cube as its root, the wheels as revolute links
    /// (reduced coordinates, exact joints).
    #[default]
    Multibody,
    /// A rigid-body cube and rigid-body wheels on impulse revolute joints (floor only).
    ImpulseJoints,
}

/// The wheels' bodies and how they hang on the cube.
enum Mount {
    Multibody {
        /// The multibody's joint handle of the cube's first wheel (any link finds it).
        joint: MultibodyJointHandle,
        /// Link indices of the cube and the wheels.
        cube_link: usize,
        wheel_links: [usize; 3],
    },
    Impulse {
        joints: [ImpulseJointHandle; 3],
    },
}

/// The fastest a body may move in the engine, m/s: Rapier clamps every body's linear speed
/// to this after each solver substep, so a run that needs more does not reproduce it.
pub fn max_linear_speed() -> f64 {
    rapier3d_f64::prelude::IntegrationParameters::default().max_linear_velocity()
}

/// The cube and its wheels in Rapier, on a ball joint, a hinge or the floor.
pub struct RapierPlant {
    model: Model,
    support: Support,
    world: PhysicsWorld,
    cube: RigidBodyHandle,
    wheels: [RigidBodyHandle; 3],
    mount: Mount,
    /// The cube's box, on the floor.
    cube_collider: Option<ColliderHandle>,
    /// Where the cube body's Rapier frame sits in B: O on a pivot or an edge, the cube
    /// link's centre of mass on the floor, m.
    root_offset: Vector3<f64>,
    state: CubeState,
    work: f64,
    external_work: f64,
    dt: f64,
    /// Rotors seized at the last step.
    seized: [bool; 3],
    /// Brake torques in force at the last step, N m.
    brake: [f64; 3],
    contacts: Vec<Contact>,
}

impl RapierPlant {
    /// The plant in the form that is right for its support: the multibody on a pivot or an
    /// edge, impulse joints on the floor (see [`Form`]).
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        let form = if config.support.is_floating() {
            Form::ImpulseJoints
        } else {
            Form::Multibody
        };
        Self::with_form(config, form)
    }

    /// The plant with the floor cube carrying its wheels in the given form.
    pub fn with_form(config: &PlantConfig, form: Form) -> Result<Self, BuildError> {
        if form == Form::ImpulseJoints && !config.support.is_floating() {
            return Err(BuildError::Unsupported {
                plant: "rapier (impulse joints)",
                support: config.support.name(),
                why: "the impulse-joint form is built for the floor only",
            });
        }
        let model = config.model.clone();
        let split = MassSplit::new(&model)?;
        let mut world = PhysicsWorld::new();
        world.gravity = to_glam(&model.gravity_world());
        world.integration_parameters.dt = config.dt;
        world.integration_parameters.num_solver_iterations = config.substeps.max(1);

        let s0 = &config.initial;
        let (origin, offset) = if config.support.is_floating() {
            (s0.position, split.cube.com)
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        let cube_mass = BodyMass {
            com: split.cube.com - offset,
            ..split.cube
        };
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let cube = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_to_glam(&s0.q, &(origin + s0.q * offset)))
                .can_sleep(false)
                .additional_mass_properties(mass_properties(&cube_mass)),
        );
        let wheels = insert_wheels(&mut world, &split, s0, &origin);
        // Rapier folds additional mass properties in at the first step; the forward kinematics
        // below already needs them.
        let mut cube_collider = None;
        if let Support::Floor(floor) = config.support {
            cube_collider = Some(add_floor(&mut world, ground, cube, &model, &floor, &offset));
        }
        for h in std::iter::once(&cube).chain(wheels.iter()) {
            let colliders = &world.colliders;
            world.bodies[*h].recompute_mass_properties_from_colliders(colliders);
        }
        let revolute = |j: usize| {
            RevoluteJointBuilder::new(to_glam(&model.a.column(j).into_owned()))
                .local_anchor1(to_glam(&(split.wheels[j].com - offset)))
                .local_anchor2(Vector::ZERO)
        };
        let mount = if form == Form::ImpulseJoints {
            Mount::Impulse {
                joints: std::array::from_fn(|j| {
                    world.insert_impulse_joint(cube, wheels[j], revolute(j))
                }),
            }
        } else {
            attach_to_ground(&mut world, ground, cube, &model, config.support, &s0.q);
            let mut joint: Option<MultibodyJointHandle> = None;
            for (j, wheel) in wheels.iter().enumerate() {
                joint = world
                    .multibody_joints
                    .insert(cube, *wheel, revolute(j), true);
            }
            let joint = joint.expect("each wheel joins the cube's multibody once");
            let link = |h: RigidBodyHandle| {
                world
                    .multibody_joints
                    .rigid_body_link(h)
                    .expect("the bodies are links")
                    .id
            };
            Mount::Multibody {
                joint,
                cube_link: link(cube),
                wheel_links: wheels.map(link),
            }
        };
        let mut plant = Self {
            model,
            support: config.support,
            world,
            cube,
            wheels,
            mount,
            cube_collider,
            root_offset: offset,
            state: *s0,
            work: 0.0,
            external_work: 0.0,
            dt: config.dt,
            seized: [false; 3],
            brake: [0.0; 3],
            contacts: Vec::new(),
        };
        plant.set_initial_state(s0);
        Ok(plant)
    }

    /// The work the brakes did over the step just taken from `before`, J. A brake is the
    /// engine's joint motor, whose torque the engine does not hand back: it is read off the
    /// rotor's axial momentum, Iw (Omega_j + a_j . w)' = tau_j + brake_j (an axisymmetric rotor
    /// about its own axis), and does its work at the rotor's mean speed over the step.
    fn brake_work(&self, before: &CubeState, rotor: &Vector3<f64>) -> f64 {
        let iw = self.model.params.iw;
        let after = &self.state;
        (0..3)
            .filter(|&j| self.brake[j] > 0.0)
            .map(|j| {
                let a = self.model.a.column(j);
                let h = |s: &CubeState| iw * (s.wheel_speed[j] + a.dot(&s.omega));
                let impulse = h(after) - h(before) - rotor[j] * self.dt;
                impulse * 0.5 * (before.wheel_speed[j] + after.wheel_speed[j])
            })
            .sum()
    }

    /// Stops the rotors that have just seized at once, by the exact model's momentum balance,
    /// and counts the energy that takes as the motors' work.
    fn stop_rotors(&mut self, seized: &[bool; 3]) {
        let model = &self.model;
        // The rotors stop at once, by the exact model's momentum balance.
        let s = self.state;
        let (omega, wheel_speed) = lock::stopped(
            &model.m_eff_inv,
            &model.a,
            model.params.iw,
            seized,
            &s.omega,
            &s.wheel_speed,
        );
        let before = s.energy(model);
        self.write_velocities(&omega, &s.velocity, &wheel_speed);
        self.state = self.read_state(s.t);
        self.work += self.state.energy(&self.model) - before;
    }

    /// Puts the bodies in the given state.
    fn set_initial_state(&mut self, s: &CubeState) {
        let support = self.support;
        let Mount::Multibody {
            joint,
            cube_link,
            wheel_links,
        } = self.mount
        else {
            self.set_rigid_state(s);
            return;
        };
        let bodies = &self.world.bodies;
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(joint)
            .expect("the cube's multibody exists");
        // The root becomes fixed (0 dof) or free (6 dof) at the first forward kinematics.
        mb.forward_kinematics(bodies, true);
        mb.damping_mut().fill(0.0);
        let mut disp = vec![0.0; mb.ndofs()];
        root_displacement(mb, cube_link, &self.model, support, &s.q, &mut disp);
        for (j, id) in wheel_links.iter().enumerate() {
            let at = mb.link(*id).expect("the wheel link exists").assembly_id();
            disp[at] = s.wheel_angle[j];
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.write_velocities(&s.omega, &s.velocity, &s.wheel_speed);
        self.state = self.read_state(s.t);
    }

    /// The rigid-body form's state: poses and velocities of the cube and its wheels.
    fn set_rigid_state(&mut self, s: &CubeState) {
        for (j, h) in self.wheels.iter().enumerate() {
            let a = self.model.a.column(j).into_owned();
            let spin = UnitQuaternion::from_scaled_axis(a * s.wheel_angle[j]);
            let centre = self.model.wheel_centre(j);
            let rb = &mut self.world.bodies[*h];
            rb.set_position(
                pose_to_glam(&(s.q * spin), &(s.position + s.q * centre)),
                true,
            );
        }
        let frame = s.position + s.q * self.root_offset;
        self.world.bodies[self.cube].set_position(pose_to_glam(&s.q, &frame), true);
        self.write_velocities(&s.omega, &s.velocity, &s.wheel_speed);
        self.state = self.read_state(s.t);
    }

    /// Sets the body rates (in B, rad/s), the velocity of O (in W, m/s, on the floor) and the
    /// wheel speeds (rad/s).
    fn write_velocities(
        &mut self,
        omega: &Vector3<f64>,
        velocity: &Vector3<f64>,
        wheel_speed: &Vector3<f64>,
    ) {
        let q = self.world.bodies[self.cube].position().rotation;
        let q = quat_from_glam(q);
        let omega_world = q * omega;
        let support = self.support;
        match self.mount {
            Mount::Multibody {
                joint, wheel_links, ..
            } => {
                let bodies = &self.world.bodies;
                let Some((mb, _)) = self.world.multibody_joints.get_mut(joint) else {
                    return;
                };
                let at: [usize; 3] = std::array::from_fn(|j| {
                    mb.link(wheel_links[j])
                        .expect("the wheel link exists")
                        .assembly_id()
                });
                let mut vel = mb.generalized_velocity_mut();
                match support {
                    Support::Pivot => {
                        for i in 0..3 {
                            vel[i] = omega_world[i];
                        }
                    }
                    Support::Edge(w) => {
                        vel[0] = omega.dot(&self.model.a.column(w.index()));
                    }
                    Support::Floor(_) => {
                        let v_frame = velocity + omega_world.cross(&(q * self.root_offset));
                        for i in 0..3 {
                            vel[i] = v_frame[i];
                            vel[3 + i] = omega_world[i];
                        }
                    }
                }
                for j in 0..3 {
                    vel[at[j]] = wheel_speed[j];
                }
                mb.forward_kinematics(bodies, true);
                mb.update_rigid_bodies(&mut self.world.bodies, true);
            }
            Mount::Impulse { .. } => {
                let frame = from_glam(self.world.bodies[self.cube].position().translation);
                let origin = frame - q * self.root_offset;
                let velocity_at = |p: Vector3<f64>| velocity + omega_world.cross(&(p - origin));
                let cube = &mut self.world.bodies[self.cube];
                let com = from_glam(cube.center_of_mass());
                cube.set_linvel(to_glam(&velocity_at(com)), true);
                cube.set_angvel(to_glam(&omega_world), true);
                for (j, h) in self.wheels.iter().enumerate() {
                    let a_world = q * self.model.a.column(j).into_owned();
                    let rb = &mut self.world.bodies[*h];
                    let c = from_glam(rb.center_of_mass());
                    rb.set_linvel(to_glam(&velocity_at(c)), true);
                    rb.set_angvel(to_glam(&(omega_world + wheel_speed[j] * a_world)), true);
                }
            }
        }
    }

    fn read_state(&self, t: f64) -> CubeState {
        // (attitude, world rate, O, its velocity, (speed, angle) of each wheel)
        let (q, omega_world, position, velocity, wheels) = match self.mount {
            Mount::Multibody {
                joint,
                cube_link,
                wheel_links,
            } => {
                let (mb, _) = self
                    .world
                    .multibody_joints
                    .get(joint)
                    .expect("the cube's multibody exists");
                let link = mb.link(cube_link).expect("the cube link exists");
                let pose = link.local_to_world();
                let q = quat_from_glam(pose.rotation);
                let w = mb.joint_velocity(link);
                let (omega_world, position, velocity) = match self.support {
                    Support::Pivot => (
                        Vector3::new(w[0], w[1], w[2]),
                        Vector3::zeros(),
                        Vector3::zeros(),
                    ),
                    Support::Edge(j) => (
                        w[0] * (q * self.model.a.column(j.index()).into_owned()),
                        Vector3::zeros(),
                        Vector3::zeros(),
                    ),
                    Support::Floor(_) => {
                        let omega_world = Vector3::new(w[3], w[4], w[5]);
                        let arm = q * self.root_offset;
                        (
                            omega_world,
                            from_glam(pose.translation) - arm,
                            Vector3::new(w[0], w[1], w[2]) - omega_world.cross(&arm),
                        )
                    }
                };
                let mut wheels = [(0.0, 0.0); 3];
                for (w, id) in wheels.iter_mut().zip(&wheel_links) {
                    let wl = mb.link(*id).expect("the wheel link exists");
                    *w = (mb.joint_velocity(wl)[0], wl.joint().coords()[3]);
                }
                (q, omega_world, position, velocity, wheels)
            }
            Mount::Impulse { .. } => {
                let cube = &self.world.bodies[self.cube];
                let pose = cube.position();
                let q = quat_from_glam(pose.rotation);
                let position = from_glam(pose.translation) - q * self.root_offset;
                let omega_world = from_glam(cube.angvel());
                let com = from_glam(cube.center_of_mass());
                let velocity = from_glam(cube.linvel()) + omega_world.cross(&(position - com));
                let wheels = std::array::from_fn(|j| {
                    let rb = &self.world.bodies[self.wheels[j]];
                    let a = self.model.a.column(j).into_owned();
                    let rel = q.inverse() * quat_from_glam(rb.position().rotation);
                    (
                        (from_glam(rb.angvel()) - omega_world).dot(&(q * a)),
                        rel.scaled_axis().dot(&a),
                    )
                });
                (q, omega_world, position, velocity, wheels)
            }
        };
        CubeState {
            t,
            q,
            omega: q.inverse_transform_vector(&omega_world),
            wheel_speed: Vector3::from_fn(|j, _| wheels[j].0),
            wheel_angle: Vector3::from_fn(|j, _| wheels[j].1),
            position,
            velocity,
        }
    }

    /// Total inertia about O in B of the rapier bodies with the wheels locked, computed from the
    /// mass properties rapier holds (colliders included, not from our split), kg m^2.
    pub fn locked_inertia_about_pivot(&self) -> Matrix3<f64> {
        let r = self.state.q.to_rotation_matrix();
        let origin = self.state.position;
        let mut total = Matrix3::zeros();
        for handle in std::iter::once(&self.cube).chain(self.wheels.iter()) {
            let rb = &self.world.bodies[*handle];
            let props = &rb.mass_properties().local_mprops;
            let pose = rb.position();
            let com_world = from_glam(pose.transform_point(props.local_com)) - origin;
            let inertia_local = props.reconstruct_inertia_matrix();
            let rot = quat_from_glam(pose.rotation).to_rotation_matrix();
            let m = inertia_local.to_cols_array_2d();
            let i_local = Matrix3::from_fn(|i, j| m[j][i]);
            let i_world = rot.matrix() * i_local * rot.matrix().transpose();
            let com_body = r.inverse_transform_vector(&com_world);
            let i_body = r.matrix().transpose() * i_world * r.matrix();
            total += BodyMass {
                mass: props.mass(),
                com: com_body,
                inertia: i_body,
            }
            .about_pivot();
        }
        total
    }

    /// Total mass of the rapier bodies, kg.
    pub fn total_mass(&self) -> f64 {
        std::iter::once(&self.cube)
            .chain(self.wheels.iter())
            .map(|h| self.world.bodies[*h].mass_properties().local_mprops.mass())
            .sum()
    }
}

/// Joins the cube to the ground as the support says: a ball joint at O, a hinge along an
/// edge (its axis where the initial attitude puts it), nothing on the floor. The joint's
/// handle, if one was made.
fn attach_to_ground(
    world: &mut PhysicsWorld,
    ground: RigidBodyHandle,
    cube: RigidBodyHandle,
    model: &Model,
    support: Support,
    q0: &UnitQuaternion<f64>,
) -> Option<MultibodyJointHandle> {
    match support {
        Support::Pivot => {
            let ball = SphericalJointBuilder::new()
                .local_anchor1(Vector::ZERO)
                .local_anchor2(Vector::ZERO);
            world.multibody_joints.insert(ground, cube, ball, true)
        }
        Support::Edge(w) => {
            let a = model.a.column(w.index()).into_owned();
            let mut hinge: GenericJoint = RevoluteJointBuilder::new(to_glam(&a))
                .local_anchor1(Vector::ZERO)
                .local_anchor2(Vector::ZERO)
                .build()
                .into();
            hinge.set_local_axis1(to_glam(&(q0 * a)));
            world.multibody_joints.insert(ground, cube, hinge, true)
        }
        Support::Floor(_) => None,
    }
}

/// Writes into `disp` (the multibody's generalised coordinates, at zero after a forward
/// kinematics) the ground joint's displacement that turns the cube link to `q`: the ball's
/// rotation vector, or the hinge's angle from wherever Rapier's joint frames put its zero.
fn root_displacement(
    mb: &Multibody,
    cube_link: usize,
    model: &Model,
    support: Support,
    q: &UnitQuaternion<f64>,
    disp: &mut [f64],
) {
    match support {
        Support::Pivot => disp[..3].copy_from_slice(q.scaled_axis().as_slice()),
        Support::Edge(w) => {
            let at_zero = quat_from_glam(
                mb.link(cube_link)
                    .expect("the cube link exists")
                    .local_to_world()
                    .rotation,
            );
            let a = model.a.column(w.index()).into_owned();
            disp[0] = (at_zero.inverse() * q).scaled_axis().dot(&a);
        }
        Support::Floor(_) => {}
    }
}

/// The three wheel bodies at the initial state, their inertia about their own centres.
fn insert_wheels(
    world: &mut PhysicsWorld,
    split: &MassSplit,
    s0: &CubeState,
    origin: &Vector3<f64>,
) -> [RigidBodyHandle; 3] {
    std::array::from_fn(|j| {
        // Wheel bodies share the cube's orientation at angle zero; their inertia is expressed
        // about their own centre, so their local centre of mass is at the origin.
        let local = BodyMass {
            com: Vector3::zeros(),
            ..split.wheels[j]
        };
        world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_to_glam(&s0.q, &(origin + s0.q * split.wheels[j].com)))
                .can_sleep(false)
                .additional_mass_properties(mass_properties(&local)),
        )
    })
}

impl Plant for RapierPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Rapier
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
        let seized = input.motors.seized;
        if lock::newly(&seized, &self.seized) {
            self.stop_rotors(&seized);
        }
        self.seized = seized;
        self.set_brakes(&input.brake);
        let before = self.state;
        let out = input.motors.drive(&input.volts, &before.wheel_speed);
        // A seized rotor is held by the torque that cancels its acceleration at the start of
        // the step (the exact model's) and its remaining speed over the step.
        let mut rotor = out.torque;
        if seized.contains(&true) {
            let m = &self.model;
            let external =
                (!input.wrench.is_zero()).then(|| input.wrench.torque_about_pivot_body(&before.q));
            let (_, wheel_accel) = super::exact::accelerations_under(
                m,
                &before.q,
                &before.omega,
                &before.wheel_speed,
                &out.torque,
                &input.gravity,
                external.as_ref(),
            );
            rotor += lock::torques(
                &m.m_eff_inv,
                &m.a,
                m.params.iw,
                &seized,
                &(wheel_accel + before.wheel_speed / self.dt),
            );
        }
        let gravity = to_glam(&input.gravity);
        if self.world.gravity != gravity {
            self.world.gravity = gravity;
        }
        let mut reaction = Vector3::zeros();
        for (j, wheel) in self.wheels.iter().enumerate() {
            let axis_world = before.q * self.model.a.column(j).into_owned();
            let torque = rotor[j] * axis_world;
            reaction -= torque;
            let rb = &mut self.world.bodies[*wheel];
            rb.reset_torques(true);
            rb.add_torque(to_glam(&torque), true);
        }
        // The wrench, and an impulse spread over the step as a force (the engine's own
        // first-order way of taking a blow).
        let rb = &mut self.world.bodies[self.cube];
        rb.reset_torques(true);
        rb.reset_forces(true);
        let external = external::add_forces(rb, input, &before, self.dt);
        if !input.wrench.is_zero() {
            reaction += input.wrench.torque;
        }
        rb.add_torque(to_glam(&reaction), true);

        self.world.step();
        self.state = self.read_state(before.t + self.dt);
        if let Some(e) = external {
            self.external_work += external::work(e, &before, &self.state, self.dt);
        }
        // Torque is held over the step; the wheel speed is averaged (trapezoid).
        self.work += rotor.dot(&(before.wheel_speed + self.state.wheel_speed)) * 0.5 * self.dt;
        self.work += self.brake_work(&before, &rotor);
        if let Some(collider) = self.cube_collider {
            floor::read_contacts(&self.world, collider, self.dt, &mut self.contacts);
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
