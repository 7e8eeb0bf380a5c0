//! Discrete LQR on the linearisation of the exact model about upright, designed at start-up
//! from the scene's parameters and step.
//!
//! The input is the body torque u (N m) that allocation realises exactly. Linearised, with
//! M = J - Iw 1 and w_b = A Omega the wheel speeds along the body axes:
//!
//! ```text
//!     theta' = w,   M w' = diag(mgl, mgl, 0) theta + u,   w_b' = -u / Iw - w'
//! ```
//!
//! The vertical angular momentum Iz w_z + Iw w_b,z cannot be changed by any input, so the
//! design uses the reduced state x = (theta, w, w_b,x, w_b,y): eight states, three inputs.
//! Discretised with a zero-order hold over dt; the Riccati equation is solved by the doubling
//! algorithm.

use cubli_control::Real;
use cubli_control::lqr::{self, NU, NX};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use super::law::Balancing;
use super::reference::Reference;
use crate::model::Model;
type MatX = SMatrix<f64, NX, NX>;
type MatXU = SMatrix<f64, NX, NU>;
type MatU = SMatrix<f64, NU, NU>;

/// Weights of the quadratic cost sum x^T Q x + u^T R u.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LqrSettings {
    /// Weights on the attitude errors (alpha, beta, gamma), 1/rad^2.
    pub q_angle: [f64; 3],
    /// Weights on the body rates, s^2/rad^2.
    pub q_rate: [f64; 3],
    /// Weight on the wheel speeds along x_B and y_B, s^2/rad^2.
    pub q_wheel: f64,
    /// Weight on the body torque, 1/(N m)^2.
    pub r: f64,
}

impl Default for LqrSettings {
    /// Hand-set weights by Bryson's rule, 1 / (acceptable value)^2: about 1 deg of attitude
    /// (2 in yaw), 20 deg/s of rate (40 in yaw), 100 rad/s of wheel speed, 1 N m of torque.
    fn default() -> Self {
        Self {
            q_angle: [4000.0, 4000.0, 1000.0],
            q_rate: [10.0, 10.0, 2.0],
            q_wheel: 1e-4,
            r: 1.0,
        }
    }
}

/// Why a design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    #[error("the LQR weights must be positive (r) and non-negative (q); got {0}")]
    /// A weight is negative, or r is not positive.
    Weights(String),
    #[error("the Riccati iteration did not converge: {0}")]
    /// The discrete Riccati iteration did not settle.
    Riccati(String),
}

/// The continuous-time linearisation (A, B) in the reduced state.
pub fn linearisation(model: &Model) -> (MatX, MatXU) {
    let p = &model.params;
    let m_inv = Matrix3::from_diagonal(&Vector3::new(
        1.0 / (p.ix - p.iw),
        1.0 / (p.iy - p.iw),
        1.0 / (p.iz - p.iw),
    ));
    let mgl = p.m * p.g * p.l;
    let g = Matrix3::from_diagonal(&Vector3::new(mgl, mgl, 0.0));
    let mut a = MatX::zeros();
    let mut b = MatXU::zeros();
    a.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    let w_theta = m_inv * g;
    a.fixed_view_mut::<3, 3>(3, 0).copy_from(&w_theta);
    b.fixed_view_mut::<3, 3>(3, 0).copy_from(&m_inv);
    // Wheel speed rows (x and y only): -u/Iw - w'.
    for r in 0..2 {
        for c in 0..3 {
            a[(6 + r, c)] = -w_theta[(r, c)];
            b[(6 + r, c)] = -m_inv[(r, c)] - if r == c { 1.0 / p.iw } else { 0.0 };
        }
    }
    (a, b)
}

/// Zero-order-hold discretisation over `dt` through the exponential of [[A, B], [0, 0]] dt.
pub fn discretise(a: &MatX, b: &MatXU, dt: f64) -> (MatX, MatXU) {
    let mut m = SMatrix::<f64, { NX + NU }, { NX + NU }>::zeros();
    m.fixed_view_mut::<NX, NX>(0, 0).copy_from(&(a * dt));
    m.fixed_view_mut::<NX, NU>(0, NX).copy_from(&(b * dt));
    let e = m.exp();
    (
        e.fixed_view::<NX, NX>(0, 0).into_owned(),
        e.fixed_view::<NX, NU>(0, NX).into_owned(),
    )
}

/// Solves the discrete algebraic Riccati equation by the structure-preserving doubling
/// algorithm and returns the gain K of u = -K x (any state and input sizes).
pub fn dlqr<const N: usize, const M: usize>(
    ad: &SMatrix<f64, N, N>,
    bd: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, M, N>, LqrError> {
    let r_inv = r
        .try_inverse()
        .ok_or_else(|| LqrError::Riccati("R is singular".into()))?;
    let mut ak = *ad;
    let mut gk = bd * r_inv * bd.transpose();
    let mut hk = *q;
    let id = SMatrix::<f64, N, N>::identity();
    for _ in 0..100 {
        let w = (id + gk * hk)
            .try_inverse()
            .ok_or_else(|| LqrError::Riccati("I + G H is singular".into()))?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).norm() / h_next.norm().max(1e-300);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if change < 1e-13 {
            let p = hk;
            let s = r + bd.transpose() * p * bd;
            let s_inv = s
                .try_inverse()
                .ok_or_else(|| LqrError::Riccati("R + B^T P B is singular".into()))?;
            return Ok(s_inv * bd.transpose() * p * ad);
        }
    }
    Err(LqrError::Riccati("no convergence in 100 doublings".into()))
}

/// Zero-order-hold discretisation over `dt` of any size, through the exponential of
/// [[A, B], [0, 0]] dt.
pub fn discretise_any<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    dt: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, M>) {
    let mut m = nalgebra::DMatrix::<f64>::zeros(N + M, N + M);
    m.view_mut((0, 0), (N, N)).copy_from(&(a * dt));
    m.view_mut((0, N), (N, M)).copy_from(&(b * dt));
    let e = m.exp();
    (
        e.fixed_view::<N, N>(0, 0).into_owned(),
        e.fixed_view::<N, M>(0, N).into_owned(),
    )
}

/// The gain K of u = -K x, x = (theta error, w, w_b,x, w_b,y), for `model` at step `dt` (s).
pub fn design(
    settings: &LqrSettings,
    model: &Model,
    dt: f64,
) -> Result<SMatrix<f64, NU, NX>, LqrError> {
    let s = settings;
    let weights: Vec<f64> = s
        .q_angle
        .iter()
        .chain(&s.q_rate)
        .chain([&s.q_wheel])
        .copied()
        .collect();
    if !(s.r > 0.0 && s.r.is_finite()) || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(LqrError::Weights(format!("{s:?}")));
    }
    let (a, b) = linearisation(model);
    let (ad, bd) = discretise(&a, &b, dt);
    let mut qd = SVector::<f64, NX>::zeros();
    for i in 0..3 {
        qd[i] = s.q_angle[i];
        qd[3 + i] = s.q_rate[i];
    }
    qd[6] = s.q_wheel;
    qd[7] = s.q_wheel;
    let q = MatX::from_diagonal(&qd);
    let r = MatU::identity() * s.r;
    dlqr(&ad, &bd, &q, &r)
}

/// Full-state feedback u = -K (x - x_ref) on the linearised corner balance, in `T`, with the
/// gain designed here.
pub type Lqr<T = f64> = Balancing<T, lqr::Lqr<T>>;

impl<T: Real> Lqr<T> {
    /// Designs the controller for `model` at step `dt` (s).
    pub fn new(
        settings: &LqrSettings,
        model: &Model,
        reference: Reference,
        dt: f64,
    ) -> Result<Self, LqrError> {
        let gain = design(settings, model, dt)?;
        Ok(Balancing::of(
            lqr::Lqr::new(gain.map(T::of), model.a.map(T::of)),
            reference,
        ))
    }

    /// The gain K of u = -K x, x = (theta error, w, w_b,x, w_b,y), in `T`.
    pub fn gain(&self) -> &SMatrix<T, NU, NX> {
        self.law().gain()
    }
}
