//! The cube and its three wheels as a rapier3d-f64 multibody.
//!
//! A fixed ground body is the root; the cube hangs on it by a spherical joint at the corner O;
//! each wheel is a revolute link on its face normal a_j. The cube's body frame is B itself
//! (origin at O), so the spherical joint's rotation is the attitude q.
//!
//! Motor torques enter as equal and opposite torques on wheel and cube (+tau_j a_j on wheel j,
//! -sum tau_j a_j on the cube), which the link jacobians map to exactly tau_j on the wheel dof
//! and nothing on the ball dofs. Default joint damping is zeroed and sleeping is disabled:
//! either silently corrupts the dynamics.
//!
//! This is the only module that imports rapier; glam stays inside it.

use nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Rotation, Vector};
use rapier3d_f64::prelude::*;

use super::{Plant, PlantConfig, PlantInput, PlantKind, lock};
use crate::model::{CubeState, Model, MotorOutput};

/// Wheel mass as a fraction of the total mass. Any axisymmetric rotor gives the same dynamics
/// once the locked inertia J is fixed; the cube link takes the remainder.
const WHEEL_MASS_FRACTION: f64 = 0.1;
/// Wheel transverse inertia about its centre as a fraction of Iw (a thin disc: 1/2).
const WHEEL_TRANSVERSE_FRACTION: f64 = 0.5;

/// Why the multibody cannot be built from the parameters.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(
        "the rapier plant cannot split the parameters into cube and wheels: {0} \
         (increase ix, iy, iz or decrease iw)"
    )]
    MassSplit(String),
}

/// Mass properties of one body about its own centre of mass, in the cube frame B.
#[derive(Debug, Clone, Copy)]
pub struct BodyMass {
    pub mass: f64,
    /// Centre of mass in B, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of B, kg m^2.
    pub inertia: Matrix3<f64>,
}

impl BodyMass {
    /// Inertia about the corner O, axes of B (parallel-axis theorem).
    pub fn about_pivot(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + self.mass * (c.norm_squared() * Matrix3::identity() - c * c.transpose())
    }
}

/// How the locked system is split into a cube link and three wheels.
#[derive(Debug, Clone, Copy)]
pub struct MassSplit {
    pub cube: BodyMass,
    pub wheels: [BodyMass; 3],
}

impl MassSplit {
    /// Splits the model so that the locked total has mass m, centre of mass r_c and inertia
    /// about O exactly J = diag(Ix, Iy, Iz).
    pub fn new(model: &Model) -> Result<Self, BuildError> {
        let p = &model.params;
        let wheel_mass = WHEEL_MASS_FRACTION * p.m;
        let transverse = WHEEL_TRANSVERSE_FRACTION * p.iw;
        let wheels: [BodyMass; 3] = std::array::from_fn(|j| {
            let a = model.a.column(j).into_owned();
            BodyMass {
                mass: wheel_mass,
                com: model.wheel_centre(j),
                inertia: transverse * Matrix3::identity() + (p.iw - transverse) * a * a.transpose(),
            }
        });
        let cube_mass = p.m - 3.0 * wheel_mass;
        let wheel_moment: Vector3<f64> = wheels.iter().map(|w| w.mass * w.com).sum();
        let cube_com = (p.m * model.r_c - wheel_moment) / cube_mass;
        let wheels_about_pivot: Matrix3<f64> = wheels.iter().map(BodyMass::about_pivot).sum();
        let shift = cube_mass
            * (cube_com.norm_squared() * Matrix3::identity() - cube_com * cube_com.transpose());
        let cube_inertia = model.j - wheels_about_pivot - shift;
        let eig = SymmetricEigen::new(cube_inertia);
        let l = eig.eigenvalues;
        if l.min() <= 0.0 {
            return Err(BuildError::MassSplit(format!(
                "the cube link's inertia about its centre of mass would not be positive \
                 (principal values {:.3e}, {:.3e}, {:.3e} kg m^2)",
                l[0], l[1], l[2]
            )));
        }
        if (0..3).any(|i| l[i] > l[(i + 1) % 3] + l[(i + 2) % 3]) {
            return Err(BuildError::MassSplit(format!(
                "the cube link's inertia would violate the triangle inequality \
                 (principal values {:.3e}, {:.3e}, {:.3e} kg m^2)",
                l[0], l[1], l[2]
            )));
        }
        Ok(Self {
            cube: BodyMass {
                mass: cube_mass,
                com: cube_com,
                inertia: cube_inertia,
            },
            wheels,
        })
    }
}

fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn quat_from_glam(r: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(r.w, r.x, r.y, r.z))
}

/// Rapier mass properties (in the body's local frame, here B) from a `BodyMass`.
///
/// The principal frame comes from nalgebra's symmetric eigen-decomposition made right-handed:
/// parry's own `with_inertia_matrix` picks wrong axes when two principal values are equal.
fn mass_properties(body: &BodyMass) -> MassProperties {
    let eig = SymmetricEigen::new(body.inertia);
    let mut axes = eig.eigenvectors;
    if axes.determinant() < 0.0 {
        axes.column_mut(2).neg_mut();
    }
    let frame = UnitQuaternion::from_matrix(&axes);
    let c = frame.coords;
    MassProperties::with_principal_inertia_frame(
        to_glam(&body.com),
        body.mass,
        to_glam(&eig.eigenvalues),
        Rotation::from_xyzw(c.x, c.y, c.z, c.w).normalize(),
    )
}

pub struct RapierPlant {
    model: Model,
    world: PhysicsWorld,
    cube: RigidBodyHandle,
    wheels: [RigidBodyHandle; 3],
    /// The multibody's joint handle of the cube (any link handle finds the multibody).
    cube_joint: MultibodyJointHandle,
    /// Link indices of the wheels in the multibody (fixed once built).
    wheel_links: [usize; 3],
    state: CubeState,
    work: f64,
    external_work: f64,
    dt: f64,
    /// Rotors seized at the last step.
    seized: [bool; 3],
}

impl RapierPlant {
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        let model = config.model.clone();
        let split = MassSplit::new(&model)?;
        let mut world = PhysicsWorld::new();
        world.gravity = to_glam(&model.gravity_world());
        world.integration_parameters.dt = config.dt;
        world.integration_parameters.num_solver_iterations = config.substeps.max(1);

        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let cube = world.insert_body(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(mass_properties(&split.cube)),
        );
        let wheels: [RigidBodyHandle; 3] = std::array::from_fn(|j| {
            // Wheel bodies share the cube's orientation; their inertia is expressed about their
            // own centre, so their local centre of mass is at the origin.
            let local = BodyMass {
                com: Vector3::zeros(),
                ..split.wheels[j]
            };
            world.insert_body(
                RigidBodyBuilder::dynamic()
                    .translation(to_glam(&split.wheels[j].com))
                    .can_sleep(false)
                    .additional_mass_properties(mass_properties(&local)),
            )
        });
        // Rapier folds additional mass properties in at the first step; the forward kinematics
        // below already needs them.
        for h in std::iter::once(&cube).chain(wheels.iter()) {
            let colliders = &world.colliders;
            world.bodies[*h].recompute_mass_properties_from_colliders(colliders);
        }
        let ball = SphericalJointBuilder::new()
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO);
        let cube_joint = world
            .multibody_joints
            .insert(ground, cube, ball, true)
            .expect("a new ground-cube pair forms a valid multibody");
        for (j, wheel) in wheels.iter().enumerate() {
            let axis = to_glam(&model.a.column(j).into_owned());
            let revolute = RevoluteJointBuilder::new(axis)
                .local_anchor1(to_glam(&split.wheels[j].com))
                .local_anchor2(Vector::ZERO);
            world
                .multibody_joints
                .insert(cube, *wheel, revolute, true)
                .expect("each wheel joins the cube's multibody once");
        }

        let wheel_links = wheels.map(|w| {
            world
                .multibody_joints
                .rigid_body_link(w)
                .expect("each wheel is a link")
                .id
        });
        let mut plant = Self {
            model,
            world,
            cube,
            wheels,
            cube_joint,
            wheel_links,
            state: config.initial,
            work: 0.0,
            external_work: 0.0,
            dt: config.dt,
            seized: [false; 3],
        };
        plant.set_initial_state(&config.initial);
        Ok(plant)
    }

    /// Puts the multibody in the given state: spherical-joint rotation and world angular
    /// velocity, wheel angles and speeds.
    fn set_initial_state(&mut self, s: &CubeState) {
        let bodies = &self.world.bodies;
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.cube_joint)
            .expect("the cube joint exists");
        // The root becomes fixed (0 dof) at the first forward kinematics.
        mb.forward_kinematics(bodies, true);
        for d in mb.damping_mut().iter_mut() {
            *d = 0.0;
        }
        let rotvec = s.q.scaled_axis();
        let disp = [
            rotvec.x,
            rotvec.y,
            rotvec.z,
            s.wheel_angle.x,
            s.wheel_angle.y,
            s.wheel_angle.z,
        ];
        mb.apply_displacements(&disp);
        let omega_world = s.q * s.omega;
        let mut vel = mb.generalized_velocity_mut();
        for i in 0..3 {
            vel[i] = omega_world[i];
            vel[3 + i] = s.wheel_speed[i];
        }
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.state = self.read_state(s.t);
    }

    /// Sets the body rates (in B, rad/s) and the wheel speeds (rad/s) of the multibody.
    fn set_velocities(&mut self, omega: &Vector3<f64>, wheel_speed: &Vector3<f64>) {
        let t = self.state.t;
        let omega_world = self.state.q * omega;
        let bodies = &self.world.bodies;
        if let Some((mb, _)) = self.world.multibody_joints.get_mut(self.cube_joint) {
            let mut vel = mb.generalized_velocity_mut();
            for i in 0..3 {
                vel[i] = omega_world[i];
                vel[3 + i] = wheel_speed[i];
            }
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(&mut self.world.bodies, true);
        }
        self.state = self.read_state(t);
    }

    fn read_state(&self, t: f64) -> CubeState {
        let (mb, cube_link) = self
            .world
            .multibody_joints
            .get(self.cube_joint)
            .expect("the cube joint exists");
        let link = mb.link(cube_link).expect("the cube link exists");
        let q = quat_from_glam(link.local_to_world().rotation);
        let w = mb.joint_velocity(link);
        let omega = q.inverse_transform_vector(&Vector3::new(w[0], w[1], w[2]));
        let mut wheel_speed = Vector3::zeros();
        let mut wheel_angle = Vector3::zeros();
        for (j, id) in self.wheel_links.iter().enumerate() {
            let wl = mb.link(*id).expect("the wheel link exists");
            wheel_speed[j] = mb.joint_velocity(wl)[0];
            wheel_angle[j] = wl.joint().coords()[3];
        }
        CubeState {
            t,
            q,
            omega,
            wheel_speed,
            wheel_angle,
        }
    }

    /// Total inertia about O in B of the rapier bodies with the wheels locked, computed from the
    /// mass properties rapier holds (not from our split), kg m^2.
    pub fn locked_inertia_about_pivot(&self) -> Matrix3<f64> {
        let r = self.state.q.to_rotation_matrix();
        let mut total = Matrix3::zeros();
        for handle in std::iter::once(&self.cube).chain(self.wheels.iter()) {
            let rb = &self.world.bodies[*handle];
            let props = &rb.mass_properties().local_mprops;
            let pose = rb.position();
            let com_world = from_glam(pose.transform_point(props.local_com));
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

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        let seized = input.motors.seized;
        let model = &self.model;
        if lock::newly(&seized, &self.seized) {
            // The rotors stop at once, by the exact model's momentum balance.
            let s = self.state;
            let (omega, wheel_speed) = lock::stopped(
                &model.m_eff_inv,
                &model.a,
                model.params.iw,
                &seized,
                &s.omega,
                &s.wheel_speed,
            );
            let before = s.energy(model);
            self.set_velocities(&omega, &wheel_speed);
            self.work += self.state.energy(&self.model) - before;
        }
        self.seized = seized;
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
        let wrench = (!input.wrench.is_zero()).then_some((input.wrench.force, input.wrench.point));
        if wrench.is_some() {
            reaction += input.wrench.torque;
        }
        let blow = input.impulse.map(|i| (i.linear / self.dt, i.point));
        let forces = [wrench, blow];
        let mut external = forces
            .iter()
            .any(Option::is_some)
            .then_some(input.wrench.torque);
        for (force, point) in forces.into_iter().flatten() {
            let point = before.q * point;
            rb.add_force_at_point(to_glam(&force), to_glam(&point), true);
            if let Some(t) = external.as_mut() {
                *t += point.cross(&force);
            }
        }
        rb.add_torque(to_glam(&reaction), true);

        self.world.step();
        self.state = self.read_state(before.t + self.dt);
        if let Some(t) = external {
            // Power of the external torque about O, trapezoid over the step (world rates).
            let w0 = before.q * before.omega;
            let w1 = self.state.q * self.state.omega;
            self.external_work += t.dot(&(w0 + w1)) * 0.5 * self.dt;
        }
        // Torque is held over the step; the wheel speed is averaged (trapezoid).
        self.work += rotor.dot(&(before.wheel_speed + self.state.wheel_speed)) * 0.5 * self.dt;
        out
    }

    fn motor_work(&self) -> f64 {
        self.work
    }

    fn external_work(&self) -> f64 {
        self.external_work
    }
}
