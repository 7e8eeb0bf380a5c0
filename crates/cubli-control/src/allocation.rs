//! Turns the body torque a controller wants into wheel voltages, shared by every controller.
//!
//! The cube feels -A tau from rotor torques tau, so tau = -A^T tau_body (A is orthonormal);
//! inverting eq. (8) gives v = Rm tau / Kt + Kb Omega.
//!
//! When that asks for more than the supply limit (or the driver current limit) allows, the
//! torque is scaled down as a whole, so the cube still gets a torque in the direction asked
//! for. Clipping each motor on its own would turn a large roll command into a yaw torque.
//! Both ends of the voltage range bound the scale: a wheel beyond its no-load speed
//! (|Kb Omega| > v_max) can only brake, so a scale that would need it to drive is refused
//! rather than delivering a torque opposite to the one asked for.
//!
//! With a wheel known to have failed, the two others realise the tilt components (about x_B
//! and y_B) exactly and the yaw is what follows: at upright two wheels span the horizontal
//! plane, and tilt is what keeps the cube up.
//!
//! [`Saturation::TiltFirst`] ranks tilt before yaw with all three wheels too: a torque that
//! does not fit keeps as much of its tilt part as fits (scaled as a whole, yaw dropped), and
//! when the tilt part fits, yaw gets the largest share of its part that still fits.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use crate::Real;

/// The drive train as the allocation sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive<T> {
    /// Wheel axes in the body frame B, one per column (A of the conventions).
    pub a: Matrix3<T>,
    /// Winding resistance, ohm.
    pub rm: T,
    /// Torque constant, N m/A.
    pub kt: T,
    /// Back-EMF constant, V s/rad.
    pub kb: T,
    /// Supply limit, V.
    pub v_max: T,
    /// Driver current limit, A, if any.
    pub i_max: Option<T>,
}

impl<T: Real> Drive<T> {
    /// The drive train in another scalar type, every number rounded to it.
    pub fn cast<U: Real>(&self) -> Drive<U> {
        let c = T::cast::<U>;
        Drive {
            a: self.a.map(c),
            rm: c(self.rm),
            kt: c(self.kt),
            kb: c(self.kb),
            v_max: c(self.v_max),
            i_max: self.i_max.map(c),
        }
    }
}

/// Rotor torques (N m) that put `body_torque` (N m, about x_B, y_B, z_B) on the cube.
#[inline]
pub fn rotor_torques<T: Real>(drive: &Drive<T>, body_torque: &Vector3<T>) -> Vector3<T> {
    -(drive.a.transpose() * body_torque)
}

/// Rotor torques (N m) of the two wheels other than `failed` (0 to 2; 2 for anything above)
/// that put the tilt components (x_B, y_B) of `body_torque` on the cube; the failed wheel's
/// is zero.
pub fn rotor_torques_without<T: Real>(
    drive: &Drive<T>,
    body_torque: &Vector3<T>,
    failed: usize,
) -> Vector3<T> {
    let (k1, k2) = match failed {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (a1, a2) = (drive.a.column(k1), drive.a.column(k2));
    // -(a1 tau1 + a2 tau2) = body torque, in x and y.
    let m = Matrix2::new(-a1.x, -a2.x, -a1.y, -a2.y);
    let mut tau = Vector3::zeros();
    if let Some(inv) = m.try_inverse() {
        let t = inv * Vector2::new(body_torque.x, body_torque.y);
        tau[k1] = t.x;
        tau[k2] = t.y;
    }
    tau
}

/// The scale s of the torques s tau: 1 if the volts that needs, within [-v_max, v_max] at
/// wheel speeds `wheel_speed` (rad/s), and the driver current limit allow it; otherwise the
/// value nearest 1 that both ends of the voltage range allow (above 1 when a wheel beyond its
/// no-load speed must brake harder than asked: the direction is kept). A wheel that cannot
/// follow the direction at all (beyond its no-load speed and asked to drive) is left out; the
/// caller holds it at the supply limit nearest its back-EMF.
#[inline]
pub fn feasible_scale<T: Real>(drive: &Drive<T>, tau: &Vector3<T>, wheel_speed: &Vector3<T>) -> T {
    let p = drive;
    let zero = T::zero();
    let (mut lo, mut hi) = (zero, T::INFINITY);
    for j in 0..3 {
        let drive = p.rm / p.kt * tau[j];
        if drive == zero {
            continue;
        }
        let emf = p.kb * wheel_speed[j];
        // v = s drive + emf must stay within [-v_max, v_max].
        let (upper, lower) = if drive > zero {
            (p.v_max - emf, -p.v_max - emf)
        } else {
            (-p.v_max - emf, p.v_max - emf)
        };
        if upper / drive < zero {
            continue;
        }
        hi = hi.lesser(upper / drive);
        lo = lo.greater(lower / drive);
        if let Some(i_max) = p.i_max {
            hi = hi.lesser(p.kt * i_max / tau[j].abs());
        }
    }
    if lo > hi {
        return hi.lesser(T::one());
    }
    T::one().clamp(lo, hi)
}

/// What the allocation gives up when the asked torque does not fit the supply or the driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Saturation {
    /// The whole torque scaled down: its direction kept.
    #[default]
    Scale,
    /// The tilt part (about x_B, y_B) first, the yaw part (about z_B) with what is left.
    TiltFirst,
}

/// The volts of rotor torques `tau` (N m) at wheel speeds `wheel_speed` (rad/s), eq. (8)
/// inverted, each within the supply.
#[inline]
fn volts_of<T: Real>(p: &Drive<T>, tau: &Vector3<T>, wheel_speed: &Vector3<T>) -> Vector3<T> {
    (tau * (p.rm / p.kt) + wheel_speed * p.kb).map(|v| v.clamp(-p.v_max, p.v_max))
}

/// The largest k in [0, 1] for which the rotor torques `base + k extra` (N m) stay within
/// what the supply and driver allow at `wheel_speed` (rad/s), `base` allowed; a wheel whose
/// `base` is already beyond its bounds (beyond its no-load speed) does not limit k.
fn room<T: Real>(
    p: &Drive<T>,
    base: &Vector3<T>,
    extra: &Vector3<T>,
    wheel_speed: &Vector3<T>,
) -> T {
    let zero = T::zero();
    let mut k = T::one();
    for j in 0..3 {
        let emf = p.kb * wheel_speed[j];
        let per_volt = p.kt / p.rm;
        let (mut lo, mut hi) = ((-p.v_max - emf) * per_volt, (p.v_max - emf) * per_volt);
        if let Some(i_max) = p.i_max {
            lo = lo.greater(-p.kt * i_max);
            hi = hi.lesser(p.kt * i_max);
        }
        let (t, y) = (base[j], extra[j]);
        if t < lo || t > hi {
            continue;
        }
        if y > zero {
            k = k.lesser((hi - t) / y);
        } else if y < zero {
            k = k.lesser((lo - t) / y);
        }
    }
    k.greater(zero)
}

/// [`volts_for_body_torque`] with the saturation rule `saturation` (tilt before yaw always
/// holds with a failed wheel).
#[inline]
pub fn volts_saturating<T: Real>(
    drive: &Drive<T>,
    body_torque: &Vector3<T>,
    wheel_speed: &Vector3<T>,
    failed: Option<usize>,
    saturation: Saturation,
) -> Vector3<T> {
    if saturation == Saturation::Scale || failed.is_some() {
        return volts_for_body_torque(drive, body_torque, wheel_speed, failed);
    }
    let whole = rotor_torques(drive, body_torque);
    if feasible_scale(drive, &whole, wheel_speed) >= T::one() {
        return volts_of(drive, &whole, wheel_speed);
    }
    let zero = T::zero();
    let tilt = rotor_torques(drive, &Vector3::new(body_torque.x, body_torque.y, zero));
    let s = feasible_scale(drive, &tilt, wheel_speed);
    if s < T::one() {
        return volts_of(drive, &(tilt * s), wheel_speed);
    }
    let yaw = rotor_torques(drive, &Vector3::new(zero, zero, body_torque.z));
    let k = room(drive, &tilt, &yaw, wheel_speed);
    volts_of(drive, &(tilt + yaw * k), wheel_speed)
}

/// Wheel voltages (V) that produce `body_torque` (N m) on the cube at the measured wheel
/// speeds `wheel_speed` (rad/s), scaled as a whole to what the supply and driver allow, without
/// the wheel `failed` (if any), tilt before yaw.
#[inline]
pub fn volts_for_body_torque<T: Real>(
    drive: &Drive<T>,
    body_torque: &Vector3<T>,
    wheel_speed: &Vector3<T>,
    failed: Option<usize>,
) -> Vector3<T> {
    let p = drive;
    let tau = match failed {
        None => rotor_torques(drive, body_torque),
        Some(f) => rotor_torques_without(drive, body_torque, f),
    };
    let s = feasible_scale(drive, &tau, wheel_speed);
    // Volts within the supply: a wheel beyond its no-load speed is held at the limit nearest
    // its back-EMF (the least braking it can get).
    (tau * (s * p.rm / p.kt) + wheel_speed * p.kb).map(|v| v.clamp(-p.v_max, p.v_max))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's wheel axes (Tbf: Ry(-atan(1/sqrt 2)) Rx(45 deg)) and motors, 24 V.
    fn drive(i_max: Option<f64>) -> Drive<f64> {
        let (s2, s3, s6) = (2f64.sqrt(), 3f64.sqrt(), 6f64.sqrt());
        Drive {
            a: Matrix3::new(
                (2.0f64 / 3.0).sqrt(),
                -1.0 / s6,
                -1.0 / s6,
                0.0,
                1.0 / s2,
                -1.0 / s2,
                1.0 / s3,
                1.0 / s3,
                1.0 / s3,
            ),
            rm: 1.9,
            kt: 0.0335,
            kb: 0.0335,
            v_max: 24.0,
            i_max,
        }
    }

    /// The body torque the volts `v` put on the cube at wheel speeds `w` (eq. 8, then -A tau).
    fn felt(d: &Drive<f64>, v: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
        let tau = (v - w * d.kb) * (d.kt / d.rm);
        -(d.a * tau)
    }

    #[test]
    fn tilt_first_keeps_the_tilt_the_scale_gives_away_to_yaw() {
        let w = Vector3::new(40.0, -25.0, 10.0);
        for i_max in [None, Some(10.0)] {
            let d = drive(i_max);
            // Within the limits both rules give the same volts, bit for bit.
            let small = Vector3::new(0.05, -0.03, 0.02);
            let scale = volts_saturating(&d, &small, &w, None, Saturation::Scale);
            let tilt = volts_saturating(&d, &small, &w, None, Saturation::TiltFirst);
            assert_eq!(scale, tilt);
            // A large yaw with a tilt that fits alone: the tilt is realised whole.
            let asked = Vector3::new(0.3, -0.2, 2.0);
            let by_scale = felt(
                &d,
                &volts_saturating(&d, &asked, &w, None, Saturation::Scale),
                &w,
            );
            let v = volts_saturating(&d, &asked, &w, None, Saturation::TiltFirst);
            let by_tilt = felt(&d, &v, &w);
            assert!(v.iter().all(|x| x.abs() <= d.v_max));
            if let Some(i) = i_max {
                let current = (v - w * d.kb) / d.rm;
                assert!(
                    current.iter().all(|c| c.abs() <= i * (1.0 + 1e-12)),
                    "{current}"
                );
            }
            assert!(
                (by_tilt.xy() - asked.xy()).norm() < 1e-9,
                "{by_tilt} for {asked}"
            );
            assert!(by_scale.xy().norm() < 0.9 * asked.xy().norm(), "{by_scale}");
            // Yaw gets what is left, in its own direction, and no more than asked.
            assert!(by_tilt.z > 0.0 && by_tilt.z < asked.z, "{by_tilt}");
            // A tilt that does not fit alone: scaled in its own direction, no yaw.
            let huge = Vector3::new(6.0, -4.0, 1.0);
            let v = volts_saturating(&d, &huge, &w, None, Saturation::TiltFirst);
            let got = felt(&d, &v, &w);
            assert!(got.z.abs() < 1e-9, "{got}");
            assert!((got.x / got.y - huge.x / huge.y).abs() < 1e-9, "{got}");
        }
    }
}
