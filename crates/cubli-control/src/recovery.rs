//! Recovery from a large push: a switching law on the cube's unstable mode that drives every
//! motor at full torque against it, with a budget on the yaw it spins up, until the balance
//! law can take over.
//!
//! Upright on its corner the tilt theta (the rotation vector taking the vertical to z_B, in
//! B) has one unstable mode per horizontal axis: linearised, theta'' = lambda^2 theta - u / J'
//! with lambda^2 = m g l / J' and J' = (Ix + Iy) / 2 - Iw, so the divergent component
//!
//! ```text
//!     s = omega_xy + lambda theta          (rad/s, in B)
//! ```
//!
//! grows as e^(lambda t) unless the restoring torque exceeds J' lambda |s|. Wheel j's
//! reaction torque on the body is -a_j tau_j, so it opposes s when tau_j has the sign of
//! c_j = a_j . s / |s|: each wheel runs at the most torque its supply, back-EMF and current
//! limit allow in that sign (proportionally within `band` of c_j = 0, so that a wheel across
//! s does not chatter). That also spins the cube about z_B, and at a yaw rate the wheels'
//! momenta turn into gyroscopic torques about the tilt axes; so once |omega_z| exceeds
//! `yaw_budget` the yaw torque -sum_j a_jz tau_j may no longer add to it: the wheels that give
//! the least tilt per unit of yaw (smallest |c_j / a_jz|) are turned back first until it
//! does not (the exact optimum of the linear programme: most tilt torque for that yaw). The
//! law engages when |s| exceeds `engage` while the tilt grows (theta . omega_xy > 0), or
//! while it shrinks with |s| beyond `capture`, what one wheel's stall torque could remove (a
//! cube the balance law swings back within its means has a large s too, and stays its own),
//! and hands back below `release`.
//!
//! The 3-D optimum of a push's catch (the simulator's `cubli limit`) has this shape: the wheels
//! against the tilt at full voltage from the first step, the wheel nearly across the push
//! turned back once the cube yaws.

use nalgebra::Vector3;

use crate::allocation::Drive;
use crate::{Measured, Real};

/// The recovery law's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryGains<T> {
    /// Rate of the unstable mode, lambda = sqrt(m g l / J'), 1/s.
    pub lambda: T,
    /// |s| above which the law takes over, rad/s.
    pub engage: T,
    /// |s| below which it hands back, rad/s (below `engage`).
    pub release: T,
    /// Width of the proportional band about c_j = 0 (0 to 1).
    pub band: T,
    /// |omega_z| above which the yaw torque may not add to the yaw rate, rad/s.
    pub yaw_budget: T,
    /// |s| the balance law cannot remove even at one wheel's full stall torque, rad/s:
    /// Kt min(v_max / Rm, i_max) / (J' lambda).
    pub capture: T,
}

/// The switching law and whether it is in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery<T> {
    gains: RecoveryGains<T>,
    drive: Drive<T>,
    active: bool,
    s: Vector3<T>,
}

impl<T: Real> Recovery<T> {
    /// The law for the drive train `drive`.
    pub fn new(gains: RecoveryGains<T>, drive: Drive<T>) -> Self {
        Self {
            gains,
            drive,
            active: false,
            s: Vector3::zeros(),
        }
    }

    /// The divergent component s of `m`, rad/s, in B (its z part zero).
    pub fn divergence(&self, m: &Measured<T>) -> Vector3<T> {
        let (theta, rate) = tilt(m);
        rate + theta * self.gains.lambda
    }

    /// The volts while the law is in force, `None` while the balance law should act.
    pub fn update(&mut self, m: &Measured<T>) -> Option<Vector3<T>> {
        let (theta, rate) = tilt(m);
        self.s = rate + theta * self.gains.lambda;
        let size = T::norm_of(&self.s);
        if self.active && size < self.gains.release {
            self.active = false;
        } else if !self.active
            && size > self.gains.engage
            && (theta.dot(&rate) > T::zero() || size > self.gains.capture)
        {
            // While the tilt grows, or shrinks so fast that it will overshoot beyond what the
            // motors can stop: a cube the balance law swings back within its means (the start
            // of the paper's experiment) has a large s too, and is the balance law's own.
            self.active = true;
        }
        if !self.active {
            return None;
        }
        Some(self.volts(&(self.s / size), m))
    }

    /// The volts against the unit divergence `dir` at the state `m`.
    fn volts(&self, dir: &Vector3<T>, m: &Measured<T>) -> Vector3<T> {
        let d = &self.drive;
        let (zero, one) = (T::zero(), T::one());
        // Each wheel's torque range (N m) at its speed: the supply, then the driver's limit.
        let range = |j: usize| {
            let torque = |v: T| d.kt * (v - d.kb * m.wheel_speed[j]) / d.rm;
            let (mut lo, mut hi) = (torque(-d.v_max), torque(d.v_max));
            if let Some(i) = d.i_max {
                lo = lo.greater(-d.kt * i);
                hi = hi.lesser(d.kt * i);
            }
            (lo.lesser(zero), hi.greater(zero))
        };
        let c = Vector3::from_fn(|j, _| d.a.column(j).dot(dir));
        let band = self.gains.band;
        let mut tau = Vector3::from_fn(|j, _| {
            let f = if band > zero {
                c[j] / band
            } else {
                c[j] * T::of(1e30)
            };
            let f = f.clamp(-one, one);
            let (lo, hi) = range(j);
            if f >= zero { f * hi } else { -f * lo }
        });
        let wz = m.omega.z;
        if wz.abs() > self.gains.yaw_budget {
            let sign = if wz > zero { one } else { -one };
            // The yaw torque's share along the yaw rate, to bring to zero if positive.
            let along =
                |tau: &Vector3<T>| -(0..3).fold(zero, |y, j| y + d.a[(2, j)] * tau[j]) * sign;
            // Least tilt lost per unit of yaw first.
            let mut order = [0usize, 1, 2];
            let cost = |j: usize| {
                let z = d.a[(2, j)].abs();
                if z > zero {
                    c[j].abs() / z
                } else {
                    T::INFINITY
                }
            };
            order.sort_unstable_by(|&i, &j| cost(i).total_cmp(&cost(j)));
            for j in order {
                let excess = along(&tau);
                let z = d.a[(2, j)];
                if excess <= zero || z == zero {
                    break;
                }
                // d(along)/d(tau_j) = -z sign: move tau_j by excess / |z| in sign(z sign).
                let (lo, hi) = range(j);
                let step = excess / z.abs();
                tau[j] = if z * sign > zero {
                    (tau[j] + step).lesser(hi)
                } else {
                    (tau[j] - step).greater(lo)
                };
            }
        }
        Vector3::from_fn(|j, _| d.rm * tau[j] / d.kt + d.kb * m.wheel_speed[j])
    }

    /// Whether the law was in force at the last update.
    pub fn active(&self) -> bool {
        self.active
    }

    /// The divergent component at the last update, rad/s, in B.
    pub fn last_divergence(&self) -> Vector3<T> {
        self.s
    }
}

/// The tilt theta (rad) and the tilt rate omega_xy (rad/s) of `m`, in B (z parts zero).
fn tilt<T: Real>(m: &Measured<T>) -> (Vector3<T>, Vector3<T>) {
    let (sa, ca) = m.angles.x.sin_cos_portable();
    let (sb, cb) = m.angles.y.sin_cos_portable();
    // The vertical seen in B, u = R^T z_W; theta is along u x z_B = (u_y, -u_x, 0).
    let u = Vector3::new(-sb, cb * sa, cb * ca);
    let across = (u.y * u.y + u.x * u.x).sqrt_exact();
    let angle = across.atan2_portable(u.z);
    let theta = if across > T::zero() {
        Vector3::new(u.y, -u.x, T::zero()) * (angle / across)
    } else {
        Vector3::zeros()
    };
    (theta, Vector3::new(m.omega.x, m.omega.y, T::zero()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn drive(a: Matrix3<f64>) -> Drive<f64> {
        Drive {
            a,
            rm: 0.464,
            kt: 0.0251,
            kb: 0.0251,
            v_max: 24.0,
            i_max: None,
        }
    }

    fn law() -> Recovery<f64> {
        let gains = RecoveryGains {
            lambda: 7.5,
            engage: 2.0,
            release: 0.5,
            band: 0.1,
            yaw_budget: 1.0,
            capture: 5.0,
        };
        Recovery::new(gains, drive(Matrix3::identity()))
    }

    fn at(angles: [f64; 3], omega: [f64; 3]) -> Measured<f64> {
        Measured {
            angles: Vector3::from(angles),
            omega: Vector3::from(omega),
            wheel_speed: Vector3::zeros(),
            dt: 1e-3,
        }
    }

    #[test]
    fn small_tilts_give_the_linear_divergence() {
        let r = law();
        let s = r.divergence(&at([0.01, -0.02, 0.3], [0.1, 0.2, 5.0]));
        // Exact to second order in the angles: lambda |alpha| |beta| = 1.5e-3 bounds the rest.
        assert!((s.x - (0.1 + 7.5 * 0.01)).abs() < 1.5e-3, "{s}");
        assert!((s.y - (0.2 - 7.5 * 0.02)).abs() < 1.5e-3, "{s}");
        assert_eq!(s.z, 0.0);
    }

    #[test]
    fn engages_above_and_releases_below_with_hysteresis() {
        let mut r = law();
        assert_eq!(r.update(&at([0.01, 0.0, 0.0], [1.5, 0.0, 0.0])), None);
        // Swung back fast towards upright: s is large, but the tilt shrinks, and the motors
        // can stop it (|s| = 2.6 below the capture bound of 5)...
        assert_eq!(r.update(&at([0.05, 0.0, 0.0], [-3.0, 0.0, 0.0])), None);
        // ...but not when it comes back faster than they can stop.
        assert!(r.update(&at([0.05, 0.0, 0.0], [-6.0, 0.0, 0.0])).is_some());
        let mut r = law();
        let v = r.update(&at([0.01, 0.0, 0.0], [3.0, -0.1, 0.0])).unwrap();
        // Wheel x along s: full voltage in s's sign; wheel y nearly across: proportional;
        // wheel z across: nothing.
        assert_eq!(v.x, 24.0);
        assert!(v.y < 0.0 && v.y > -24.0, "{v}");
        assert_eq!(v.z, 0.0);
        assert!(r.update(&at([0.0; 3], [1.0, 0.0, 0.0])).is_some());
        assert!(r.active());
        assert_eq!(r.update(&at([0.0; 3], [0.4, 0.0, 0.0])), None);
    }

    #[test]
    fn the_torque_opposes_the_divergence() {
        let mut r = law();
        let a = Matrix3::new(0.8, -0.4, -0.4, 0.0, 0.69, -0.69, 0.58, 0.58, 0.58);
        r.drive = drive(a);
        let v = r.update(&at([0.2, 0.1, 0.0], [2.0, 1.0, 0.0])).unwrap();
        // The body torque -A tau with tau in the volts' signs points against s.
        let torque = -(a * v);
        assert!(torque.dot(&r.last_divergence()) < 0.0);
    }
}

#[cfg(test)]
mod budget_tests {
    use super::*;
    use nalgebra::Matrix3;

    /// The shipped geometry: z_B along the main diagonal, the wheels 120 deg apart.
    fn diagonal() -> Matrix3<f64> {
        let (h, z) = ((2.0f64 / 3.0).sqrt(), (1.0f64 / 3.0).sqrt());
        let col = |deg: f64| {
            let r = deg.to_radians();
            Vector3::new(h * r.cos(), h * r.sin(), z)
        };
        Matrix3::from_columns(&[col(0.0), col(120.0), col(240.0)])
    }

    fn law(budget: f64) -> Recovery<f64> {
        let gains = RecoveryGains {
            lambda: 7.5,
            engage: 2.0,
            release: 0.5,
            band: 0.1,
            yaw_budget: budget,
            capture: 5.0,
        };
        let drive = Drive {
            a: diagonal(),
            rm: 0.464,
            kt: 0.0251,
            kb: 0.0251,
            v_max: 24.0,
            i_max: None,
        };
        Recovery::new(gains, drive)
    }

    fn tipping(wz: f64) -> Measured<f64> {
        // Tipping about x, wheel A's horizontal part: every wheel has a share of the tilt.
        Measured {
            angles: Vector3::new(0.01, 0.0, 0.0),
            omega: Vector3::new(5.0, 0.0, wz),
            wheel_speed: Vector3::zeros(),
            dt: 1e-3,
        }
    }

    fn yaw(v: &Vector3<f64>) -> f64 {
        // The body torque is -A tau with tau proportional to v at rest.
        -(diagonal() * v).z
    }

    #[test]
    fn within_the_budget_every_wheel_runs_flat_out() {
        let mut r = law(1.0);
        let v = r.update(&tipping(0.5)).unwrap();
        assert!(v.iter().all(|x| (x.abs() - 24.0).abs() < 1e-9), "{v}");
        assert!(yaw(&v).abs() > 1.0, "the free yaw is spent: {v}");
    }

    #[test]
    fn over_the_budget_the_yaw_no_longer_adds_to_the_rate() {
        let mut free = law(1e9);
        let v_free = free.update(&tipping(2.0)).unwrap();
        let wz = -yaw(&v_free).signum() * 2.0;
        let mut r = law(1.0);
        // Spinning the way the free law would push it: the yaw torque is cut to zero.
        let v = r.update(&tipping(-wz)).unwrap();
        assert!(yaw(&v) * (-wz).signum() <= 1e-9, "{v}");
        // The tilt torque left still opposes s.
        let s = r.last_divergence();
        assert!(-(diagonal() * v).dot(&s) < 0.0, "{v}");
        // Spinning the other way, nothing changes.
        let mut r = law(1.0);
        assert_eq!(r.update(&tipping(wz)).unwrap(), v_free);
    }
}
