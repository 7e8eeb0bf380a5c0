//! The cube's six faces and twelve edges wherever they are, for a cube that rolls across the
//! floor.
//!
//! The faces' normals are the wheel axes: face (j, +) is the plane x . a_j = s through the far
//! corner, face (j, -) the one through O, each at s/2 from the centre c along its outward normal
//! sigma a_j. Two faces with different axes j and k share the edge along the third axis a_m
//! through c + (s/2)(sigma_j a_j + sigma_k a_k).
//!
//! The balance on an edge puts the centre of mass straight above it: the rotation that takes
//! r = c - p (p the edge's point nearest c, r normal to a_m) to the vertical, which leaves a_m
//! horizontal. Every edge along a_m has the same lever |r| = s / sqrt 2 and the same locked
//! inertia a_m . J_c a_m + m |r|^2 about itself, so the edge along a_m through O stands for
//! all four: the twist about a_m from an edge's balance obeys the one pendulum equation
//! whichever of the four the cube stands on ([`seen_through_o`]).

use nalgebra::{UnitQuaternion, Vector3};

use super::params::Model;
use super::state::CubeState;
use super::support::{self, Wheel};

/// A face: the wheel whose axis is its normal, and the normal's sign (-1 for the three faces
/// through O).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    /// The wheel on the face's normal.
    pub wheel: Wheel,
    /// +1 or -1: the outward normal is `sign` a_wheel.
    pub sign: i8,
}

impl Face {
    /// The outward normal in B.
    pub fn normal(&self, model: &Model) -> Vector3<f64> {
        f64::from(self.sign) * model.a.column(self.wheel.index())
    }

    /// "+A", "-B", and so on.
    pub fn name(&self) -> String {
        format!(
            "{}{}",
            if self.sign > 0 { '+' } else { '-' },
            self.wheel.name()
        )
    }
}

/// An edge: the wheel on its direction and the face pair it joins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// The wheel whose axis the edge runs along.
    pub wheel: Wheel,
    /// The edge's point nearest the centre, in B, m.
    pub point: Vector3<f64>,
}

impl Edge {
    /// The edge shared by two faces on different axes; `None` for faces on one axis.
    pub fn between(model: &Model, f: Face, g: Face) -> Option<Self> {
        let wheel = Wheel::ALL
            .into_iter()
            .find(|w| *w != f.wheel && *w != g.wheel)
            .filter(|_| f.wheel != g.wheel)?;
        let point = model.r_c + model.side / 2.0 * (f.normal(model) + g.normal(model));
        Some(Self { wheel, point })
    }

    /// The attitude balanced on this edge: the centre of mass straight above it.
    pub fn balance(&self, model: &Model) -> UnitQuaternion<f64> {
        let up = model.r_c - self.point;
        UnitQuaternion::rotation_between(&up, &Vector3::z())
            .unwrap_or_else(UnitQuaternion::identity)
    }

    /// The twist of `q` about the edge from [`Edge::balance`], rad.
    pub fn angle(&self, model: &Model, q: &UnitQuaternion<f64>) -> f64 {
        support::twist(
            &(self.balance(model).inverse() * q),
            &support::axis(model, self.wheel),
        )
    }
}

/// The face that lies lowest (its outward normal nearest straight down) at attitude `q`.
pub fn face_down(model: &Model, q: &UnitQuaternion<f64>) -> Face {
    let mut best = (
        f64::INFINITY,
        Face {
            wheel: Wheel::A,
            sign: 1,
        },
    );
    for wheel in Wheel::ALL {
        for sign in [-1, 1] {
            let f = Face { wheel, sign };
            let height = (q * f.normal(model)).z;
            if height < best.0 {
                best = (height, f);
            }
        }
    }
    best.1
}

/// The side face of the floor face `down` whose outward normal at `q` points nearest the
/// heading `heading` (rad from x_W towards y_W), and how far from it that normal points, rad.
pub fn face_towards(
    model: &Model,
    q: &UnitQuaternion<f64>,
    down: Face,
    heading: f64,
) -> (Face, f64) {
    let mut best = (f64::INFINITY, down);
    for wheel in Wheel::ALL.into_iter().filter(|w| *w != down.wheel) {
        for sign in [-1, 1] {
            let f = Face { wheel, sign };
            let n = q * f.normal(model);
            let off = wrap(n.y.atan2(n.x) - heading).abs();
            if off < best.0 {
                best = (off, f);
            }
        }
    }
    (best.1, best.0)
}

/// The headings of the four side faces of the floor face at attitude `q`, rad from x_W.
pub fn side_headings(model: &Model, q: &UnitQuaternion<f64>) -> Vec<f64> {
    let down = face_down(model, q);
    Wheel::ALL
        .into_iter()
        .filter(|w| *w != down.wheel)
        .flat_map(|wheel| [-1, 1].map(|sign| Face { wheel, sign }))
        .map(|f| {
            let n = q * f.normal(model);
            n.y.atan2(n.x)
        })
        .collect()
}

/// The world rotation W that makes the cube standing on `edge` at `q` look as if it stood on
/// the edge along the same axis through O: W q has the same twist from that edge's balance as q
/// has from `edge`'s, and the same body rates.
pub fn seen_through_o(model: &Model, edge: &Edge) -> UnitQuaternion<f64> {
    support::edge_balance(model, edge.wheel) * edge.balance(model).inverse()
}

/// An angle brought into [-pi, pi], rad.
pub fn wrap(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    angle - TAU * ((angle + PI) / TAU).floor()
}

/// Body rate below which a cube lying on a face is still, rad/s.
pub const STILL_RATE: f64 = 0.05;
/// A face lies flat within this of straight down, rad.
pub const FLAT: f64 = 0.035;

/// Whether the cube at `s` lies flat on `face` and still.
pub fn lying_still(model: &Model, s: &CubeState, face: Face) -> bool {
    (s.q * face.normal(model)).angle(&-Vector3::z()) < FLAT && s.omega.norm() < STILL_RATE
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Pose;

    #[test]
    fn the_edges_through_o_balance_where_the_support_says() {
        let m = Model::default();
        for w in Wheel::ALL {
            let others: Vec<Wheel> = Wheel::ALL.into_iter().filter(|o| *o != w).collect();
            let f = Face {
                wheel: others[0],
                sign: -1,
            };
            let g = Face {
                wheel: others[1],
                sign: -1,
            };
            let e = Edge::between(&m, f, g).unwrap();
            assert_eq!(e.wheel, w);
            let q = support::edge_balance(&m, w);
            assert!((e.balance(&m).inverse() * q).angle() < 1e-12);
            let tilted = Pose::Edge(w, 7.0).attitude(&m);
            assert!((e.angle(&m, &tilted) - 7f64.to_radians()).abs() < 1e-12);
            assert!((seen_through_o(&m, &e).angle()) < 1e-12);
        }
    }

    #[test]
    fn every_edge_balances_its_centre_above_itself_and_looks_like_one_through_o() {
        let m = Model::default();
        for (f, g) in [(0, 1), (1, 2), (2, 0)] {
            for (sf, sg) in [(1, 1), (1, -1), (-1, 1)] {
                let f = Face {
                    wheel: Wheel::ALL[f],
                    sign: sf,
                };
                let g = Face {
                    wheel: Wheel::ALL[g],
                    sign: sg,
                };
                let e = Edge::between(&m, f, g).unwrap();
                let q = e.balance(&m);
                // The centre straight above the edge point, the edge horizontal.
                let up = q * (m.r_c - e.point);
                assert!(up.x.hypot(up.y) < 1e-12 && up.z > 0.0);
                assert!((q * support::axis(&m, e.wheel)).z.abs() < 1e-12);
                // A twist about the edge reads the same through O.
                let turned = q * UnitQuaternion::from_axis_angle(&support::axis(&m, e.wheel), 0.3);
                let seen = seen_through_o(&m, &e) * turned;
                assert!((support::edge_angle(&m, e.wheel, &seen) - 0.3).abs() < 1e-12);
                assert!((e.angle(&m, &turned) - 0.3).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_face_down_and_its_sides() {
        let m = Model::default();
        let q = Pose::Face(Wheel::B).attitude(&m);
        let down = face_down(&m, &q);
        assert_eq!(
            down,
            Face {
                wheel: Wheel::B,
                sign: -1
            }
        );
        let headings = side_headings(&m, &q);
        assert_eq!(headings.len(), 4);
        for h in &headings {
            let (f, off) = face_towards(&m, &q, down, *h);
            assert!(off < 1e-9, "{off}");
            assert_ne!(f.wheel, Wheel::B);
            assert!((q * f.normal(&m)).z.abs() < 1e-9);
        }
    }
}
