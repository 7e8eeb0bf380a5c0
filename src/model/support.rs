//! What holds the cube up, and the poses it rests or balances in.
//!
//! The corner O is the body origin. On a `Pivot` it is held by a ball joint; on an `Edge` the
//! edge from O along a wheel axis a_j is a hinge (the cube edges through O run along the face
//! normals, so the wheel on that axis drives the hinge: a reaction-wheel pendulum); on the
//! `Floor` the cube is a free body standing by contact and friction on the plane z_W = 0.
//!
//! Poses: the corner balance is the identity; the balance on edge j turns the cube about
//! k = a_j x z_B by -acos(sqrt(2/3)) = -35.26 deg, which lays a_j horizontal with the centre of
//! mass above the edge; lying on face j (the face x . a_j = 0 through O, outward normal -a_j)
//! takes a_j to the vertical by the smallest rotation.

use nalgebra::{Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::frames;
use super::params::Model;
use super::state::CubeState;

/// A wheel, as a scene names it (and the edge or face along its axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Wheel {
    /// The wheel on body axis x.
    A,
    /// The wheel on body axis y.
    B,
    /// The wheel on body axis z.
    C,
}

impl Wheel {
    /// The three wheels in order.
    pub const ALL: [Wheel; 3] = [Wheel::A, Wheel::B, Wheel::C];

    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// "A", "B" or "C".
    pub fn name(self) -> &'static str {
        ["A", "B", "C"][self.index()]
    }
}

/// Contact with the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Floor {
    /// Coulomb friction coefficient (Rapier combines the floor's and the cube's by their mean;
    /// both get this one).
    pub friction: f64,
    /// Restitution coefficient, 0 (plastic) to 1 (elastic).
    pub restitution: f64,
}

impl Default for Floor {
    fn default() -> Self {
        Self {
            friction: 0.8,
            restitution: 0.0,
        }
    }
}

/// What holds the cube up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Support {
    /// A ball joint at the corner O (the paper's case).
    #[default]
    Pivot,
    /// A hinge along the edge from O in the direction of this wheel's axis.
    Edge(Wheel),
    /// The floor z_W = 0: the cube is a free body on it.
    Floor(Floor),
}

impl Support {
    /// The support as scenes name it.
    pub fn name(&self) -> &'static str {
        match self {
            Support::Pivot => "pivot",
            Support::Edge(_) => "edge",
            Support::Floor(_) => "floor",
        }
    }

    /// True when the body origin O moves (only on the floor).
    pub fn is_floating(&self) -> bool {
        matches!(self, Support::Floor(_))
    }

    /// Whether the cube has fallen: on a pivot or an edge, when a vertex other than those the
    /// support holds goes below the floor plane; on the floor, when it lies on a face (four
    /// vertices within [`ON_FLOOR`] of the floor).
    pub fn fallen(&self, model: &Model, state: &CubeState) -> bool {
        match self {
            Support::Pivot => state.lowest_vertex_height(model) < 0.0,
            Support::Edge(w) => {
                let held = |v: &Vector3<f64>| {
                    let along = v.dot(&model.a.column(w.index()));
                    (v - along * model.a.column(w.index())).norm() < 1e-9 * model.side
                };
                model
                    .vertices_body()
                    .iter()
                    .filter(|v| !held(v))
                    .any(|v| (state.q * v).z < 0.0)
            }
            Support::Floor(_) => state.vertex_heights(model)[3] < ON_FLOOR,
        }
    }
}

/// A vertex this close to the floor touches it, m.
pub const ON_FLOOR: f64 = 1e-3;

/// What the controller balances the cube on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Balance {
    /// The corner O (the paper's case).
    #[default]
    Corner,
    /// The edge along this wheel's axis.
    Edge(Wheel),
    /// Lying on the face through O whose normal is this wheel's axis (where a fall ends).
    Face(Wheel),
    /// Lying on whichever face is lowest (where a walk ends).
    Floor,
}

impl Balance {
    /// How far the cube is from this balance, rad: the tilt of the main diagonal for the
    /// corner; for an edge |theta|, or how far the diagonal's tilt is from the edge balance's
    /// where that is more (theta alone is zero upright on the corner too; near the edge the
    /// tilt differs from the balance's only to second order in theta).
    pub fn error(&self, model: &Model, state: &CubeState) -> f64 {
        match *self {
            Balance::Corner => state.tilt(),
            Balance::Edge(w) => {
                let off_edge = (state.tilt() - frames::tilt(&edge_balance(model, w))).abs();
                edge_angle(model, w, &state.q).abs().max(off_edge)
            }
            // The face lies flat when its axis points straight up.
            Balance::Face(w) => (state.q * axis(model, w)).angle(&Vector3::z()),
            // The lowest face's normal is the axis nearest the vertical, either way.
            Balance::Floor => (0..3)
                .map(|j| (state.q * model.a.column(j)).z.abs())
                .fold(0.0, f64::max)
                .min(1.0)
                .acos(),
        }
    }
}

/// When a run stops before its duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stop {
    /// The cube has fallen ([`Support::fallen`]).
    Fallen,
    /// The cube has been at rest for [`REST_TIME`]: body rate under [`REST_RATE`] and the
    /// corner O slower than [`REST_SPEED`] (the wheels may still spin).
    AtRest,
}

/// At rest for this long, s.
pub const REST_TIME: f64 = 0.2;
/// Body rate below which the cube is at rest, rad/s.
pub const REST_RATE: f64 = 0.01;
/// Speed of O below which the cube is at rest, m/s.
pub const REST_SPEED: f64 = 1e-3;

impl Support {
    /// The stops a scene gets unless it says otherwise: the fall on a pivot or an edge (the
    /// floor is not modelled there), none on the floor (the run goes on through contact).
    pub fn default_stops(&self) -> Vec<Stop> {
        match self {
            Support::Floor(_) => Vec::new(),
            _ => vec![Stop::Fallen],
        }
    }
}

/// A named pose of the cube, O on the floor plane in each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Pose {
    /// Balanced on the corner O: the identity.
    #[default]
    Corner,
    /// On the edge along this wheel's axis, turned this many degrees about the axis from
    /// the edge balance.
    Edge(Wheel, f64),
    /// Lying on the face through O whose normal is this wheel's axis.
    Face(Wheel),
}

impl Pose {
    /// The attitude of the pose.
    pub fn attitude(&self, model: &Model) -> UnitQuaternion<f64> {
        match *self {
            Pose::Corner => UnitQuaternion::identity(),
            Pose::Edge(w, deg) => {
                let a = axis(model, w);
                edge_balance(model, w)
                    * UnitQuaternion::from_axis_angle(&a, super::frames::to_rad(deg))
            }
            Pose::Face(w) => UnitQuaternion::rotation_between(&axis(model, w), &Vector3::z())
                .unwrap_or_else(UnitQuaternion::identity),
        }
    }
}

/// The wheel axis a_j in B.
pub fn axis(model: &Model, wheel: Wheel) -> Unit<Vector3<f64>> {
    Unit::new_normalize(model.a.column(wheel.index()).into_owned())
}

/// The attitude balanced on the edge along a_j: a_j horizontal, the centre of mass above the
/// edge.
pub fn edge_balance(model: &Model, wheel: Wheel) -> UnitQuaternion<f64> {
    let a = axis(model, wheel);
    let k = Unit::new_normalize(a.cross(&Vector3::z()));
    // a_j . z_B = 1/sqrt 3 at the corner balance: the elevation of a_j is asin(1/sqrt 3).
    let elevation = (a.z).asin();
    UnitQuaternion::from_axis_angle(&k, -elevation)
}

/// The angle (rad) of attitude `q` about the edge along a_j, from the edge balance: the
/// rotation from the balance to q projected on a_j (exact on the hinge).
pub fn edge_angle(model: &Model, wheel: Wheel, q: &UnitQuaternion<f64>) -> f64 {
    twist(
        &(edge_balance(model, wheel).inverse() * q),
        &axis(model, wheel),
    )
}

/// The rotation angle of `q` about `axis` in its swing-twist split (q = swing twist, the swing
/// normal to the axis), rad.
pub fn twist(q: &UnitQuaternion<f64>, axis: &Unit<Vector3<f64>>) -> f64 {
    let c = q.coords;
    let sign = if c.w < 0.0 { -1.0 } else { 1.0 };
    2.0 * (sign * Vector3::new(c.x, c.y, c.z).dot(axis)).atan2(sign * c.w)
}

/// Distance from the edge along a_j to the centre of mass, m: l sqrt(2/3).
pub fn edge_lever(model: &Model, wheel: Wheel) -> f64 {
    let a = axis(model, wheel);
    (model.r_c - a.dot(&model.r_c) * a.into_inner()).norm()
}

/// Locked inertia about the edge along a_j (through O), a_j . J a_j, kg m^2.
pub fn edge_inertia(model: &Model, wheel: Wheel) -> f64 {
    let a = axis(model, wheel);
    a.dot(&(model.j * a.into_inner()))
}
