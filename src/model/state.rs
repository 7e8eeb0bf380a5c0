//! The state every plant reports, and the invariants computed from it.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::field::Field;
use super::frames;
use super::params::Model;

/// The shared state that crosses the plant boundary, so that controllers and observers never
/// know which plant runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeState {
    /// Time, s.
    pub t: f64,
    /// Orientation body to world (r_W = R(q) r_B); upright is the identity.
    pub q: UnitQuaternion<f64>,
    /// Angular velocity of the cube in B, rad/s.
    pub omega: Vector3<f64>,
    /// Wheel speeds relative to the cube (what the encoders see), rad/s.
    pub wheel_speed: Vector3<f64>,
    /// Wheel angles relative to the cube, rad.
    pub wheel_angle: Vector3<f64>,
    /// Position of the corner O (the body origin) in W, m: zero unless the cube is on the
    /// floor, where it is a free body.
    pub position: Vector3<f64>,
    /// Velocity of O in W, m/s.
    pub velocity: Vector3<f64>,
}

/// Length of [`CubeState::to_array`].
pub const STATE_LEN: usize = 13;

impl CubeState {
    /// The state a controller outside the simulator is given (a Python callable's array):
    /// t (s), q (w, x, y, z), body rates (rad/s), wheel speeds (rad/s), alpha, beta, gamma
    /// (rad).
    pub const FIELDS: [Field<CubeState>; 14] = [
        Field::new("t", "s", |s| s.t),
        Field::new("qw", "1", |s| s.q.w),
        Field::new("qx", "1", |s| s.q.i),
        Field::new("qy", "1", |s| s.q.j),
        Field::new("qz", "1", |s| s.q.k),
        Field::new("wx", "rad/s", |s| s.omega.x),
        Field::new("wy", "rad/s", |s| s.omega.y),
        Field::new("wz", "rad/s", |s| s.omega.z),
        Field::new("OmA", "rad/s", |s| s.wheel_speed.x),
        Field::new("OmB", "rad/s", |s| s.wheel_speed.y),
        Field::new("OmC", "rad/s", |s| s.wheel_speed.z),
        Field::new("alpha", "rad", |s| s.angles().x),
        Field::new("beta", "rad", |s| s.angles().y),
        Field::new("gamma", "rad", |s| s.angles().z),
    ];

    /// Upright and at rest at t = 0.
    pub fn upright() -> Self {
        Self {
            t: 0.0,
            q: UnitQuaternion::identity(),
            omega: Vector3::zeros(),
            wheel_speed: Vector3::zeros(),
            wheel_angle: Vector3::zeros(),
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
        }
    }

    /// (qw, qx, qy, qz, wx, wy, wz, OmA, OmB, OmC, phiA, phiB, phiC): the order of the
    /// trajectory CSV, and the exact plant's integration state.
    pub fn to_array(&self) -> [f64; STATE_LEN] {
        let q = self.q.coords;
        let (w, om, phi) = (&self.omega, &self.wheel_speed, &self.wheel_angle);
        [
            q.w, q.x, q.y, q.z, w.x, w.y, w.z, om.x, om.y, om.z, phi.x, phi.y, phi.z,
        ]
    }

    /// The inverse of [`CubeState::to_array`] at time `t` (s); the quaternion is normalised.
    pub fn from_array(t: f64, x: &[f64]) -> Self {
        Self {
            t,
            q: UnitQuaternion::new_normalize(Quaternion::new(x[0], x[1], x[2], x[3])),
            omega: Vector3::new(x[4], x[5], x[6]),
            wheel_speed: Vector3::new(x[7], x[8], x[9]),
            wheel_angle: Vector3::new(x[10], x[11], x[12]),
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
        }
    }

    /// Attitude angles (alpha, beta, gamma), rad.
    pub fn angles(&self) -> Vector3<f64> {
        frames::angles_from_quat(&self.q)
    }

    /// Tilt of the main diagonal from the vertical, rad.
    pub fn tilt(&self) -> f64 {
        frames::tilt(&self.q)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self.q.coords.iter().all(|c| c.is_finite())
            && self.omega.iter().all(|c| c.is_finite())
            && self.wheel_speed.iter().all(|c| c.is_finite())
            && self.wheel_angle.iter().all(|c| c.is_finite())
            && self.position.iter().all(|c| c.is_finite())
            && self.velocity.iter().all(|c| c.is_finite())
    }

    /// Height of the lowest vertex other than the pivot, m. Negative means the cube went
    /// through the floor.
    pub fn lowest_vertex_height(&self, model: &Model) -> f64 {
        model.vertices_body()[1..]
            .iter()
            .map(|v| self.position.z + (self.q * v).z)
            .fold(f64::INFINITY, f64::min)
    }

    /// Heights of the eight vertices above the floor, lowest first, m.
    pub fn vertex_heights(&self, model: &Model) -> [f64; 8] {
        let mut h = model
            .vertices_body()
            .map(|v| self.position.z + (self.q * v).z);
        h.sort_by(f64::total_cmp);
        h
    }

    /// Position of the centre of mass in W, m.
    pub fn com_position(&self, model: &Model) -> Vector3<f64> {
        self.position + self.q * model.r_c
    }

    /// Velocity of the centre of mass in W, m/s.
    pub fn com_velocity(&self, model: &Model) -> Vector3<f64> {
        self.velocity + self.q * self.omega.cross(&model.r_c)
    }

    /// Total angular momentum about O in B, H = J omega + Iw A Omega, N m s.
    pub fn angular_momentum_body(&self, model: &Model) -> Vector3<f64> {
        model.j * self.omega + model.params.iw * model.a * self.wheel_speed
    }

    /// Vertical component of the total angular momentum, (R H)_z, N m s. Conserved for any
    /// motor input.
    pub fn vertical_momentum(&self, model: &Model) -> f64 {
        (self.q * self.angular_momentum_body(model)).z
    }

    /// Total mechanical energy, J:
    /// 1/2 w.J w + Iw w.A Omega + 1/2 Iw |Omega|^2 + m g (p + R r_c)_z, and on the floor the
    /// translation of O: 1/2 m |v|^2 + m v . (R (w x r_c)).
    pub fn energy(&self, model: &Model) -> f64 {
        let p = &model.params;
        let w = &self.omega;
        let v = &self.velocity;
        let kinetic = 0.5 * w.dot(&(model.j * w))
            + p.iw * w.dot(&(model.a * self.wheel_speed))
            + 0.5 * p.iw * self.wheel_speed.norm_squared()
            + 0.5 * p.m * v.norm_squared()
            + p.m * v.dot(&(self.q * w.cross(&model.r_c)));
        let potential = p.m * p.g * self.com_position(model).z;
        kinetic + potential
    }
}
