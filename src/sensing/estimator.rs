//! Attitude estimators: what the controller reads instead of the true attitude. The filter is
//! the control crate's (`cubli_control::estimator`); this file holds the scene's settings and
//! the multi-accelerometer weights, computed once.
//!
//! All three integrate the gyros and pull the estimated vertical towards a measured one, the
//! nonlinear complementary filter of Mahony, Hamel and Pflimlin (2008): with u_m the measured
//! up direction in B (the normalised specific force of a point at rest) and u = R^T z the
//! estimated one, e = u_m x u turns u towards u_m, and
//!
//! ```text
//!     w = w_gyro + b + kp e,   b' = ki e,   q' = 1/2 q (x) (0, w)
//! ```
//!
//! `Complementary(gain)` is this with ki = 0 on one IMU (the filter most hobby cubes run: the
//! gyro integral, corrected towards the accelerometer's vertical at `gain` 1/s);
//! `Mahony(kp, ki)` adds the gyro-bias integral; `MultiAccel(kp, ki)` takes u_m from four or
//! more accelerometers at known points by the method of Trimpe and D'Andrea (ICRA 2010): for a
//! body turning about the fixed point O every accelerometer reads
//! f_i = f_O + A r_i with A = [w']x + [w]x^2, so f_O, which is -R^T g, is the least-squares
//! intercept of the readings against their positions, f_O = sum_i c_i f_i with weights fixed
//! by the positions: the dynamic terms cancel exactly. Yaw is not observed by any of them (the
//! estimate keeps the gyro's).

use cubli_control::estimator;
use nalgebra::{DMatrix, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::Precision;

/// Which estimator runs and its gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EstimatorSpec {
    /// Gyro integral pulled towards the first IMU's accelerometer vertical, 1/s.
    Complementary(f64),
    /// The same with a gyro-bias integral: proportional gain (1/s), integral gain (1/s^2).
    Mahony {
        /// 1/s
        kp: f64,
        /// 1/s^2
        ki: f64,
    },
    /// The vertical from all the accelerometers (at least four, not coplanar), the gyros
    /// averaged; gains as for Mahony.
    MultiAccel {
        /// 1/s
        kp: f64,
        /// 1/s^2
        ki: f64,
    },
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        EstimatorSpec::Mahony { kp: 2.0, ki: 0.1 }
    }
}

impl EstimatorSpec {
    /// (kp, ki).
    pub fn gains(&self) -> (f64, f64) {
        match *self {
            EstimatorSpec::Complementary(k) => (k, 0.0),
            EstimatorSpec::Mahony { kp, ki } | EstimatorSpec::MultiAccel { kp, ki } => (kp, ki),
        }
    }

    /// The name in summaries.
    pub fn name(&self) -> &'static str {
        match self {
            EstimatorSpec::Complementary(_) => "complementary",
            EstimatorSpec::Mahony { .. } => "mahony",
            EstimatorSpec::MultiAccel { .. } => "multi-accelerometer",
        }
    }
}

/// The weights c_i of the intercept f_O = sum c_i f_i for accelerometers at `positions` (B, m):
/// the first row of (Q Q^T)^-1 Q with Q = [1; r_1 .. r_n]. `None` when they do not span space
/// (fewer than four, or coplanar).
pub fn intercept_weights(positions: &[Vector3<f64>]) -> Option<Vec<f64>> {
    let n = positions.len();
    if n < 4 {
        return None;
    }
    let q = DMatrix::from_fn(4, n, |i, j| if i == 0 { 1.0 } else { positions[j][i - 1] });
    let qqt = &q * q.transpose();
    // Well conditioned at the scale of the cube: relative to its largest entry.
    let scale = qqt.amax();
    let inv = qqt.clone().try_inverse()?;
    if (inv.amax() * scale) > 1e12 {
        return None;
    }
    let w = inv * q;
    Some((0..n).map(|j| w[(0, j)]).collect())
}

/// The filter at run time: the control crate's, in f64 or f32.
pub enum Estimator {
    /// In f64.
    F64(estimator::Estimator<f64>),
    /// In f32: the samples rounded on the way in, the estimate widened on the way out.
    F32(estimator::Estimator<f32>),
}

impl Estimator {
    /// An estimator of `spec` computing in `precision`, starting from the attitude `initial`.
    pub fn new(spec: &EstimatorSpec, initial: UnitQuaternion<f64>, precision: Precision) -> Self {
        let (kp, ki) = spec.gains();
        match precision {
            Precision::F64 => Estimator::F64(estimator::Estimator::new(kp, ki, initial)),
            Precision::F32 => Estimator::F32(estimator::Estimator::new(
                kp as f32,
                ki as f32,
                initial.cast::<f32>(),
            )),
        }
    }

    /// One update from the fused gyro rate (B, rad/s) and specific force of a point at rest
    /// (B, m/s^2), as `cubli_control::estimator::Estimator::update`.
    pub fn update(
        &mut self,
        gyro: &Vector3<f64>,
        f: Option<&Vector3<f64>>,
        dt: f64,
    ) -> (UnitQuaternion<f64>, Vector3<f64>) {
        match self {
            Estimator::F64(e) => e.update(gyro, f, dt),
            Estimator::F32(e) => {
                let f = f.map(|f| f.cast::<f32>());
                let (q, rate) = e.update(&gyro.cast::<f32>(), f.as_ref(), dt as f32);
                (q.cast::<f64>(), rate.cast::<f64>())
            }
        }
    }

    /// The attitude estimate.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        match self {
            Estimator::F64(e) => *e.attitude(),
            Estimator::F32(e) => e.attitude().cast::<f64>(),
        }
    }

    /// The gyro-bias estimate (added to the gyros), rad/s.
    pub fn bias(&self) -> Vector3<f64> {
        match self {
            Estimator::F64(e) => *e.bias(),
            Estimator::F32(e) => e.bias().cast::<f64>(),
        }
    }
}
