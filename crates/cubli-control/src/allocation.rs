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
        hi = hi.min(upper / drive);
        lo = lo.max(lower / drive);
        if let Some(i_max) = p.i_max {
            hi = hi.min(p.kt * i_max / tau[j].abs());
        }
    }
    if lo > hi {
        return hi.min(T::one());
    }
    T::one().clamp(lo, hi)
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
