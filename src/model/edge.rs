//! The cube on one edge: a reaction-wheel pendulum with one degree of freedom.
//!
//! On the edge along a_j (through O, horizontal at the balance) the cube turns by theta about
//! a_j, counted from the balance; the centre of mass sits d = l sqrt(2/3) from the edge, and
//! the wheel j on that axis is the only one that drives it (the other two axes are normal to
//! a_j). With I_e = a_j . J a_j the locked inertia about the edge and tau the motor torque on
//! rotor j:
//!
//! ```text
//!     (I_e - Iw) theta'' = m g d sin(theta) - tau,     Omega_j' = tau / Iw - theta''
//! ```
//!
//! This is the exact model constrained to the hinge (its equation projected on a_j, where the
//! hinge's reaction torque has no component), written in the one angle.

use nalgebra::{UnitQuaternion, Vector3};

use super::params::Model;
use super::state::CubeState;
use super::support::{self, Wheel};

/// The constants of the pendulum on the edge along a wheel axis.
#[derive(Debug, Clone, Copy)]
pub struct EdgeModel {
    /// The wheel on the edge axis.
    pub wheel: Wheel,
    /// Locked inertia about the edge, kg m^2.
    pub inertia: f64,
    /// Rotor inertia about its axis, kg m^2.
    pub iw: f64,
    /// m g d, the gravity torque per unit sin(theta), N m.
    pub mgd: f64,
}

/// (theta, theta', Omega_j, phi_j): angle from the balance (rad), its rate (rad/s), the wheel's
/// speed and angle relative to the cube.
pub type EdgeState = [f64; 4];

impl EdgeModel {
    /// The pendulum of `model` on the edge of `wheel`.
    pub fn new(model: &Model, wheel: Wheel) -> Self {
        let p = &model.params;
        Self {
            wheel,
            inertia: support::edge_inertia(model, wheel),
            iw: p.iw,
            mgd: p.m * p.g * support::edge_lever(model, wheel),
        }
    }

    /// (theta'', Omega_j') for rotor torque `tau` (N m) at angle `theta` (rad).
    pub fn accelerations(&self, theta: f64, tau: f64) -> (f64, f64) {
        let theta_dd = (self.mgd * theta.sin() - tau) / (self.inertia - self.iw);
        (theta_dd, tau / self.iw - theta_dd)
    }

    /// The edge state of a cube state (exact when the cube is on the hinge).
    pub fn from_cube(&self, model: &Model, s: &CubeState) -> EdgeState {
        let j = self.wheel.index();
        [
            support::edge_angle(model, self.wheel, &s.q),
            s.omega.dot(&model.a.column(j)),
            s.wheel_speed[j],
            s.wheel_angle[j],
        ]
    }

    /// The cube state of an edge state at time `t` (s); the other wheels at rest.
    pub fn to_cube(&self, model: &Model, x: &EdgeState, t: f64) -> CubeState {
        let j = self.wheel.index();
        let a = support::axis(model, self.wheel);
        let mut s = CubeState {
            t,
            q: support::edge_balance(model, self.wheel) * UnitQuaternion::from_axis_angle(&a, x[0]),
            omega: a.into_inner() * x[1],
            ..CubeState::upright()
        };
        s.wheel_speed = Vector3::zeros();
        s.wheel_speed[j] = x[2];
        s.wheel_angle[j] = x[3];
        s
    }

    /// One RK4 step of `dt` (s) with the rotor torque given by `tau(Omega_j)` (N m), so that
    /// back-EMF is evaluated at every stage.
    pub fn step(&self, x: &EdgeState, dt: f64, tau: impl Fn(f64) -> f64) -> EdgeState {
        crate::numerics::rk4(x, dt, |y| {
            let (theta_dd, wheel_dd) = self.accelerations(y[0], tau(y[2]));
            [y[1], theta_dd, wheel_dd, y[2]]
        })
    }
}
