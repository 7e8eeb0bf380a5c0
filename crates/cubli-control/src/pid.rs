//! A discrete parallel PID per attitude axis with a filtered derivative and a clamped integral.
//!
//! For each axis, with e = reference - angle (rad; wrapped to the short way round):
//! u = kp e + I + kd d, I += ki e dt clamped to +-i_limit, and d the derivative of e through a
//! first-order filter of time constant tf. u is the body torque about x_B, y_B or z_B (N m).

use nalgebra::Vector3;

use crate::{Law, Measured, Real, Telemetry};

/// Gains per axis (alpha, beta, gamma). With the `serde` feature, a scene's `Pid(...)`
/// settings: every field optional (the defaults), none unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        default,
        deny_unknown_fields,
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct PidGains<T> {
    /// Proportional gains, N m/rad.
    pub kp: [T; 3],
    /// Integral gains, N m/(rad s).
    pub ki: [T; 3],
    /// Derivative gains, N m s/rad.
    pub kd: [T; 3],
    /// Derivative filter time constant, s (0: the raw difference).
    pub tf: T,
    /// Anti-windup: the integral term is clamped to this magnitude, N m.
    pub i_limit: T,
}

impl<T: Real> Default for PidGains<T> {
    /// Hand-set gains: a critically damped PD about each axis (natural frequency about
    /// 20 rad/s) with a small integral. Moderate, so they suit any cube of the paper's size;
    /// the shipped scenes carry gains tuned from these (`cubli tune --from-defaults`).
    fn default() -> Self {
        let t = T::of;
        Self {
            kp: [t(16.0), t(16.0), t(4.0)],
            ki: [t(2.0), t(2.0), t(0.5)],
            kd: [t(1.3), t(1.3), t(0.4)],
            tf: t(0.002),
            i_limit: t(0.5),
        }
    }
}

impl<T: Real> PidGains<T> {
    /// The gains in another scalar type, each rounded to it.
    pub fn cast<U: Real>(&self) -> PidGains<U> {
        let c = T::cast::<U>;
        PidGains {
            kp: self.kp.map(c),
            ki: self.ki.map(c),
            kd: self.kd.map(c),
            tf: c(self.tf),
            i_limit: c(self.i_limit),
        }
    }
}

/// Error, filtered error rate and integral state of one axis (four scalars and a flag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisState<T> {
    last_error: Option<T>,
    rate: T,
    integral: T,
    /// What rounding took from the integral's last additions (compensated sums only).
    carry: T,
}

impl<T: Real> AxisState<T> {
    /// An axis at rest: no previous error, zero rate and integral.
    pub fn at_rest() -> Self {
        Self {
            last_error: None,
            rate: T::zero(),
            integral: T::zero(),
            carry: T::zero(),
        }
    }

    /// Updates the filtered derivative with the new error (rad) over `dt` (s); returns it
    /// (rad/s). The first update has no previous error and gives zero.
    #[inline]
    pub fn update_rate(&mut self, error: T, dt: T, tf: T) -> T {
        let raw = match self.last_error {
            Some(last) => (error - last) / dt,
            None => T::zero(),
        };
        self.last_error = Some(error);
        self.rate = (tf * self.rate + dt * raw) / (tf + dt);
        self.rate
    }

    /// Adds ki e dt to the integral term and clamps it to +-`limit`; returns it (N m). In a
    /// [compensated](Real::COMPENSATED) scalar the addition is Kahan's.
    #[inline]
    pub fn integrate(&mut self, ki: T, error: T, dt: T, limit: T) -> T {
        let step = ki * error * dt;
        if T::COMPENSATED {
            let y = step - self.carry;
            let sum = self.integral + y;
            self.carry = (sum - self.integral) - y;
            self.integral = sum.clamp(-limit, limit);
            if self.integral != sum {
                self.carry = T::zero();
            }
        } else {
            self.integral = (self.integral + step).clamp(-limit, limit);
        }
        self.integral
    }
}

/// `x` (rad) wrapped into [-pi, pi). In a [compensated](Real::COMPENSATED) scalar an angle
/// already there is returned as it is: passing 0.05 rad through x + pi - pi in f32 rounds it
/// to a multiple of 2.4e-7 rad, which the derivative (divided by a 1 ms step) turns into
/// 2.4e-4 rad/s of noise.
#[inline]
pub fn wrap_angle<T: Real>(x: T) -> T {
    let (pi, tau) = (T::pi(), T::two_pi());
    if T::COMPENSATED && x >= -pi && x < pi {
        return x;
    }
    let r = (x + pi) % tau;
    // rem_euclid: the remainder taken towards minus infinity.
    let r = if r < T::zero() { r + tau.abs() } else { r };
    r - pi
}

/// Errors of the three axes, rad: `reference` minus the measured angles, wrapped.
#[inline]
pub fn attitude_error<T: Real>(reference: &Vector3<T>, angles: &Vector3<T>) -> Vector3<T> {
    (reference - angles).map(wrap_angle)
}

/// The conventional PID, one loop per attitude axis, on the attitude error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid<T> {
    gains: PidGains<T>,
    axes: [AxisState<T>; 3],
    telemetry: Telemetry<T>,
}

impl<T: Real> Pid<T> {
    /// A controller with these gains, at rest.
    pub fn new(gains: PidGains<T>) -> Self {
        Self {
            gains,
            axes: [AxisState::at_rest(); 3],
            telemetry: Telemetry::zero(),
        }
    }
}

impl<T: Real> Law<T> for Pid<T> {
    const NAME: &'static str = "pid";

    #[inline]
    fn update(&mut self, m: &Measured<T>, reference: &Vector3<T>) -> Vector3<T> {
        let g = &self.gains;
        let e = attitude_error(reference, &m.angles);
        let mut u = Vector3::zeros();
        for k in 0..3 {
            let axis = &mut self.axes[k];
            let d = axis.update_rate(e[k], m.dt, g.tf);
            let i = axis.integrate(g.ki[k], e[k], m.dt, g.i_limit);
            u[k] = g.kp[k] * e[k] + i + g.kd[k] * d;
            self.telemetry.error[k] = e[k];
            self.telemetry.error_rate[k] = d;
            self.telemetry.gains[k] = [g.kp[k], g.ki[k], g.kd[k]];
        }
        u
    }

    #[inline]
    fn telemetry(&self) -> &Telemetry<T> {
        &self.telemetry
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integral of a small steady error over ten minutes at 1 kHz.
    fn integral<T: Real>(minutes: f64) -> f64 {
        let mut axis = AxisState::<T>::at_rest();
        let (ki, e, dt, limit) = (T::of(2.0), T::of(1e-4), T::of(1e-3), T::of(0.5));
        let mut i = T::zero();
        for _ in 0..(minutes * 60_000.0) as u64 {
            i = axis.integrate(ki, e, dt, limit);
        }
        i.to_f64()
    }

    #[test]
    fn a_long_f32_integral_keeps_its_small_increments() {
        let (wide, narrow) = (integral::<f64>(10.0), integral::<f32>(10.0));
        let exact = 2.0 * 1e-4 * 600.0;
        std::println!("integral over 10 min: f64 {wide}, f32 {narrow}, exact {exact}");
        assert!((wide - exact).abs() < 1e-9 * exact);
        // Each increment (2e-7) is about 30 ulp of the sum it joins; summed plainly the f32
        // rounding piles up in one direction (percent of the sum). Compensated, what is lost
        // in one addition is carried into the next.
        assert!((narrow - exact).abs() < 1e-6 * exact, "f32 {narrow}");
    }
}
