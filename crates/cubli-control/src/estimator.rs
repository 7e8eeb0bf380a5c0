//! Attitude estimation from IMU samples: the nonlinear complementary filter of Mahony, Hamel
//! and Pflimlin (2008), and the fusion of several IMUs that feeds it.
//!
//! With u_m the measured up direction in B (the normalised specific force of a point at rest)
//! and u = R^T z the estimated one, e = u_m x u turns u towards u_m, and
//!
//! ```text
//!     w = w_gyro + b + kp e,   b' = ki e,   q' = 1/2 q (x) (0, w)
//! ```
//!
//! ki = 0 on one IMU is the complementary filter most hobby cubes run; several accelerometers at
//! known points give the specific force of the corner O exactly (Trimpe and D'Andrea, ICRA
//! 2010): every accelerometer reads f_i = f_O + A r_i for a body turning about O, so f_O is
//! their least-squares intercept, sum_i c_i f_i with weights fixed by the positions (computed
//! once, off line: the simulator's `intercept_weights`). Yaw is not observed (the estimate
//! keeps the gyro's).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::Real;

/// The rotation of the scaled axis `v` (rad): nalgebra's `UnitQuaternion::from_scaled_axis`,
/// operation for operation, with the sine and cosine of [`Real::sin_cos_portable`].
fn rotation<T: Real>(v: Vector3<T>) -> UnitQuaternion<T> {
    let half = v / T::of(2.0);
    let nn = half.norm_squared();
    let eps = T::default_epsilon();
    if nn <= eps * eps {
        return UnitQuaternion::identity();
    }
    let n = nn.sqrt_exact();
    let (sin, cos) = n.sin_cos_portable();
    UnitQuaternion::new_unchecked(Quaternion::from_parts(cos, half * (sin / n)))
}

/// `v` scaled to unit length, `None` if its norm is `min_norm` or less: nalgebra's
/// `try_normalize` with the square root of [`Real::sqrt_exact`].
fn unit<T: Real>(v: &Vector3<T>, min_norm: T) -> Option<Vector3<T>> {
    let n = T::norm_of(v);
    (n > min_norm).then(|| v.unscale(n))
}

/// The filter: its gains, the attitude estimate and the gyro-bias estimate (9 scalars).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator<T: Real> {
    kp: T,
    ki: T,
    q: UnitQuaternion<T>,
    bias: Vector3<T>,
}

impl<T: Real> Estimator<T> {
    /// A filter with gains `kp` (1/s) and `ki` (1/s^2) starting from the attitude `initial`
    /// (as after a calibration at rest).
    pub fn new(kp: T, ki: T, initial: UnitQuaternion<T>) -> Self {
        Self {
            kp,
            ki,
            q: initial,
            bias: Vector3::zeros(),
        }
    }

    /// The attitude estimate.
    pub fn attitude(&self) -> &UnitQuaternion<T> {
        &self.q
    }

    /// The gyro-bias estimate (added to the gyros), rad/s.
    pub fn bias(&self) -> &Vector3<T> {
        &self.bias
    }

    /// One update from the gyro rate `gyro` (B, rad/s) and the measured specific force of a
    /// point at rest `f` (B, m/s^2; `None` or near zero: no correction) taken now. Returns the
    /// attitude estimate for now and the bias-corrected body rate; the estimate then moves on
    /// by `dt` (s) for the next update.
    #[inline]
    pub fn update(
        &mut self,
        gyro: &Vector3<T>,
        f: Option<&Vector3<T>>,
        dt: T,
    ) -> (UnitQuaternion<T>, Vector3<T>) {
        let now = self.q;
        let rate = gyro + self.bias;
        let mut w = rate;
        // (Nested rather than a let chain: the Cortex-M build's compiler predates them.)
        if let Some(up) = f.and_then(|f| unit(f, T::of(1e-9))) {
            let estimated = self.q.inverse_transform_vector(&Vector3::z());
            let e = up.cross(&estimated);
            w += e * self.kp;
            self.bias += e * self.ki * dt;
        }
        self.q *= rotation(w * dt);
        if T::COMPENSATED {
            // nalgebra's renormalize, with the square root of `sqrt_exact`.
            let n = T::norm_of(&self.q.coords);
            self.q.as_mut_unchecked().coords.unscale_mut(n);
        }
        (now, rate)
    }
}

/// One IMU's sample in the body frame B: gyro rate (rad/s) and specific force (m/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample<T: Real> {
    /// Body rate, rad/s.
    pub gyro: Vector3<T>,
    /// Specific force, m/s^2.
    pub accel: Vector3<T>,
}

/// What the filter is fed from several IMUs: the gyros averaged (`inv_count` is one over
/// their number), and the specific force of a point at rest: the intercept of all the
/// accelerometers with `weights` (one per sample), else the first accelerometer's.
#[inline]
pub fn fuse<T: Real>(
    samples: &[ImuSample<T>],
    weights: Option<&[T]>,
    inv_count: T,
) -> (Vector3<T>, Option<Vector3<T>>) {
    let mut gyro = Vector3::zeros();
    let mut intercept = Vector3::zeros();
    for (k, s) in samples.iter().enumerate() {
        gyro += s.gyro;
        if let Some(w) = weights.and_then(|w| w.get(k)) {
            intercept += s.accel * *w;
        }
    }
    let force = match weights {
        Some(_) => Some(intercept),
        None => samples.first().map(|s| s.accel),
    };
    (gyro * inv_count, force)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ten minutes at 1 kHz at rest upright, spinning in yaw at 0.3 rad/s, the gyros biased
    /// by 0.01 rad/s in x: (tilt of the estimate, deg; |q| - 1; bias error, rad/s).
    fn ten_minutes<T: Real>() -> (f64, f64, f64) {
        let t = |x: f64| T::of(x);
        let mut e = Estimator::new(t(2.0), t(0.1), UnitQuaternion::identity());
        let gyro = Vector3::new(t(0.01), t(0.0), t(0.3));
        let up = Vector3::new(t(0.0), t(0.0), t(9.81));
        for _ in 0..600_000 {
            // Upright, the accelerometer reads up whatever the yaw: the spin itself gives the
            // filter no error, the bias does.
            e.update(&gyro, Some(&up), t(1e-3));
        }
        let q = e.attitude();
        let w = |v: Vector3<T>| Vector3::new(v.x.to_f64(), v.y.to_f64(), v.z.to_f64());
        let tilt = w(q.inverse_transform_vector(&Vector3::z()));
        let tilt = tilt.z.clamp(-1.0, 1.0).acos().to_degrees();
        let c = q.as_ref().coords;
        let norm = (c.iter().map(|x| x.to_f64() * x.to_f64()).sum::<f64>()).sqrt() - 1.0;
        let bias = (w(*e.bias()) + Vector3::new(0.01, 0.0, 0.0)).norm();
        (tilt, norm, bias)
    }

    #[test]
    fn mahony_in_f32_over_ten_minutes() {
        let (a, b) = (ten_minutes::<f64>(), ten_minutes::<f32>());
        std::println!("ten minutes: f64 {a:?}, f32 {b:?} (tilt deg, |q| - 1, bias error rad/s)");
        assert!(a.0 < 1e-6 && b.0 < 1e-3, "tilt {a:?} {b:?}");
        assert!(b.1.abs() < 1e-4, "f32 quaternion norm drifts: {}", b.1);
        assert!(b.2 < 1e-5, "f32 bias error {}", b.2);
    }
}
