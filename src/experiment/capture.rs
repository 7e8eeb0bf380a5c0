//! The capture limit in one dimension: a reference for the largest push the upright cube can
//! recover from, in closed form up to a 1-D integration.
//!
//! A horizontal push F over T s at the top vertex (at 2 l along z_B), in the world direction
//! d, tilts the cube about the horizontal axis n = z x d. Taking that tilt theta as the only
//! degree of freedom (no yaw, no tilt about the other horizontal axis, no gyroscopic terms),
//! the whole system's angular momentum about n and each rotor's about its axis give
//!
//! ```text
//!     (I - Iw) theta'' = m g l sin(theta) + 2 l F cos(theta) - u,    u = sum_j c_j tau_j
//!     Omega_j' = tau_j / Iw - c_j theta'',    tau_j = Kt (V_j - Kb Omega_j) / Rm
//! ```
//!
//! with c_j = a_j . n (sum c_j^2 = 1), I the locked inertia about a horizontal axis through O
//! and tau_j within the driver's current limit. The motors push back at full strength from the
//! push's first instant, in one of two forms:
//! - [`Form::ZeroYaw`]: the body torque kept along n, scaled into the supply as the allocation
//!   scales it today: tau_j = s c_j, the wheel with the largest |c_j| at its limit;
//! - [`Form::YawFree`]: every motor at full voltage in the sign that opposes the tilt,
//!   V_j = v_max sign(c_j); the yaw and the other tilt this also makes are ignored.
//!
//! The push is caught when theta' comes to zero before a vertex reaches the floor, with the
//! torque then left able to hold the tilt against gravity. In three dimensions the free yaw
//! spins the cube up and the wheels' gyroscopic torques enter, so neither form is the 3-D
//! limit: they bracket what a law could get from these motors about this axis.

use nalgebra::{UnitQuaternion, Vector3};

use crate::model::{CubeState, Model};

/// How the motors oppose the tilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// The torque along the tilt axis only, scaled into the supply as a whole.
    ZeroYaw,
    /// Every motor at full voltage against the tilt; the yaw it makes is free.
    YawFree,
}

/// The 1-D problem of one push direction.
#[derive(Debug, Clone)]
pub struct Capture {
    model: Model,
    /// c_j = a_j . n.
    c: [f64; 3],
    /// The tilt at which a vertex other than the pivot reaches the floor, rad.
    fall: f64,
}

/// Integration step of the 1-D model, s.
const DT: f64 = 1e-4;
/// How long a push is followed before it counts as not caught, s.
const HORIZON: f64 = 2.0;

impl Capture {
    /// The push at `azimuth` (rad, from world x towards world y) on the cube upright at rest
    /// (z_B vertical, the body axes as at the identity attitude).
    pub fn new(model: &Model, azimuth: f64) -> Self {
        let d = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
        let n = Vector3::z().cross(&d);
        let c = [0, 1, 2].map(|j| model.a.column(j).dot(&n));
        // The first floor contact as the cube turns about n, by bisection on the tilt.
        let touches = |theta: f64| {
            let q = UnitQuaternion::from_scaled_axis(n * theta);
            let s = CubeState {
                q,
                ..CubeState::upright()
            };
            s.lowest_vertex_height(model) <= 0.0
        };
        let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if touches(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Self {
            model: model.clone(),
            c,
            fall: lo,
        }
    }

    /// The tilt at which a vertex reaches the floor, rad.
    pub fn fall_angle(&self) -> f64 {
        self.fall
    }

    /// The restoring torque u (N m) and the rotor torques at wheel speeds `omega` (rad/s).
    fn torque(&self, form: Form, omega: &[f64; 3]) -> (f64, [f64; 3]) {
        let p = &self.model.params;
        let limit = |tau: f64| match p.i_max {
            Some(i) => tau.clamp(-p.kt * i, p.kt * i),
            None => tau,
        };
        match form {
            Form::YawFree => {
                let tau = [0, 1, 2].map(|j| {
                    let v = p.v_max * self.c[j].signum();
                    limit(p.kt * (v - p.kb * omega[j]) / p.rm)
                });
                ((0..3).map(|j| self.c[j] * tau[j]).sum(), tau)
            }
            Form::ZeroYaw => {
                // tau_j = s c_j; wheel j needs V_j = Rm s c_j / Kt + Kb Omega_j within the
                // supply (and s |c_j| within the current limit): the largest s all allow.
                let mut s = f64::INFINITY;
                for (&c, &w) in self.c.iter().zip(omega) {
                    if c.abs() < 1e-12 {
                        continue;
                    }
                    let room = (p.v_max * c.signum() - p.kb * w) * p.kt / (p.rm * c);
                    s = s.min(room);
                    if let Some(i) = p.i_max {
                        s = s.min(p.kt * i / c.abs());
                    }
                }
                let s = s.max(0.0);
                (s, [0, 1, 2].map(|j| s * self.c[j]))
            }
        }
    }

    /// Whether a push of `force` N over `duration` s is caught.
    pub fn caught(&self, force: f64, duration: f64, form: Form) -> bool {
        let p = &self.model.params;
        let j_eff = p.ix - p.iw;
        let mgl = p.m * p.g * p.l;
        let (mut theta, mut rate, mut omega, mut t) = (0.0f64, 0.0f64, [0.0f64; 3], 0.0);
        while t < HORIZON {
            let (u, tau) = self.torque(form, &omega);
            let push = if t < duration { force } else { 0.0 };
            let accel = (mgl * theta.sin() + 2.0 * p.l * push * theta.cos() - u) / j_eff;
            if t >= duration && rate <= 0.0 {
                // Stopped: caught if the torque left holds the tilt against gravity.
                return u >= mgl * theta.sin();
            }
            // Semi-implicit Euler: the rates first, then the angle with the new rate.
            rate += accel * DT;
            for j in 0..3 {
                omega[j] += (tau[j] / p.iw - self.c[j] * accel) * DT;
            }
            theta += rate * DT;
            t += DT;
            if theta >= self.fall {
                return false;
            }
        }
        false
    }

    /// The largest push (N) over `duration` s that is caught, by bisection to 0.01 N between
    /// 0 and 200 N.
    pub fn limit(&self, duration: f64, form: Form) -> f64 {
        let (mut lo, mut hi) = (0.0, 200.0);
        if self.caught(hi, duration, form) {
            return hi;
        }
        while hi - lo > 0.01 {
            let mid = 0.5 * (lo + hi);
            if self.caught(mid, duration, form) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }
}
