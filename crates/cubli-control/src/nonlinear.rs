//! A backstepping corner controller on the total angular momentum, in the manner of
//! Muehlebach and D'Andrea ("Nonlinear Analysis and Control of a Reaction Wheel-based 3D
//! Inverted Pendulum", CDC 2013 and its journal version): the momentum about the pivot is
//! driven only by gravity, so the body rate steers gravity's torque, which steers the momentum.
//! The derivation here is this crate's own; its structure follows theirs.
//!
//! In the body frame B, with gamma the gravity vector (m/s^2, R^T (0, 0, -g)), r = (0, 0, l) the
//! centre of mass, J the locked inertia about the pivot, M = J - Iw 1 and A the wheel axes:
//!
//! ```text
//!     H = J w + Iw A Omega                 total angular momentum about the pivot
//!     v = m r x gamma                      gravity's torque
//!     H' = H x w + v,   gamma' = gamma x w,   M w' = v - w x H + u   (u: the body torque)
//! ```
//!
//! The vertical momentum h = H . gamma/|gamma| is constant whatever the input; the rest is
//! H_perp = H - h gamma/|gamma|. With U = m r . gamma + m g l (zero upright, largest hanging
//! down), V1 = a U + |H_perp|^2 / 2 has V1' = v . (a w + H_perp), since v is normal to r and to
//! gamma. The desired rate
//!
//! ```text
//!     w_d = -(H_perp + kappa v) / a + k_yaw e_yaw z_B
//! ```
//!
//! gives V1' = -kappa |v|^2 (its z_B part does no work against v, so it turns the heading
//! freely: e_yaw is the reference yaw less gamma, the short way round). With z = w - w_d and
//! V2 = V1 + a z.M z / 2,
//!
//! ```text
//!     u = -2 v + w x H + M w_d' - lambda M z      gives   V2' = -kappa |v|^2 - a lambda z.M z,
//! ```
//!
//! w_d' from the model (H_perp' = H x w + v - h gamma/|gamma| x w, v' = m r x (gamma x w), the
//! heading's rate taken as w_z): no acceleration is measured. V2 vanishes only upright with no
//! horizontal momentum, and V2' only where v = 0 and z = 0; on that set the rate is
//! -H_perp / a plus a turn about z_B, which keeps v = 0 only if H_perp = 0. So every start but
//! those that stay hanging down comes upright with the wheels' horizontal momentum gone (the
//! vertical momentum stays, as it must), up to the drivers' limits, which no smooth law escapes.
//!
//! The four parameters: a and kappa place the linearised tilt-and-momentum loop,
//! s^2 + (kappa m g l / a) s + m g l / a, at a natural frequency w_n and damping zeta
//! (a = m g l / w_n^2, kappa = 2 zeta / w_n); lambda is how fast the rate follows w_d (1/s);
//! k_yaw how fast the heading follows its reference (1/s).

use nalgebra::{Matrix3, Vector3};

use crate::pid::attitude_error;
use crate::{Law, Measured, Real, Telemetry};

/// The law's gains in its own terms (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonlinearGains<T> {
    /// a, kg m^2: how much body rate a unit of momentum asks for (w_d = -H_perp / a).
    pub a: T,
    /// kappa, s: how much momentum a unit of gravity torque counts for in w_d.
    pub kappa: T,
    /// lambda, 1/s: the rate loop's speed.
    pub lambda: T,
    /// k_yaw, 1/s: the heading loop's speed.
    pub yaw: T,
}

impl<T: Real> NonlinearGains<T> {
    /// The gains for a natural frequency `w_n` (rad/s) and damping `zeta` of the linearised
    /// tilt-and-momentum loop on a cube of gravity moment `mgl` (N m), the rate loop at
    /// `lambda` and the heading loop at `yaw` (1/s).
    pub fn placed(mgl: T, w_n: T, zeta: T, lambda: T, yaw: T) -> Self {
        Self {
            a: mgl / (w_n * w_n),
            kappa: T::of(2.0) * zeta / w_n,
            lambda,
            yaw,
        }
    }
}

/// The cube as the law models it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonlinearModel<T> {
    /// Mass m, kg.
    pub m: T,
    /// Pivot to centre of mass l, m.
    pub l: T,
    /// Gravity g, m/s^2.
    pub g: T,
    /// The locked inertia about the pivot J, in B, kg m^2.
    pub j: Matrix3<T>,
    /// A rotor's axial inertia Iw, kg m^2.
    pub iw: T,
    /// The wheel axes in B, one per column.
    pub axes: Matrix3<T>,
}

/// The backstepping corner law (200 bytes in f32, 400 in f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nonlinear<T> {
    model: NonlinearModel<T>,
    /// M = J - Iw 1.
    m_body: Matrix3<T>,
    gains: NonlinearGains<T>,
    telemetry: Telemetry<T>,
}

impl<T: Real> Nonlinear<T> {
    /// The law for `model` with `gains`.
    pub fn new(model: NonlinearModel<T>, gains: NonlinearGains<T>) -> Self {
        Self {
            m_body: model.j - Matrix3::identity() * model.iw,
            model,
            gains,
            telemetry: Telemetry::zero(),
        }
    }

    /// The gains.
    pub fn gains(&self) -> &NonlinearGains<T> {
        &self.gains
    }
}

impl<T: Real> Law<T> for Nonlinear<T> {
    const NAME: &'static str = "nonlinear";

    #[inline]
    fn update(&mut self, m: &Measured<T>, reference: &Vector3<T>) -> Vector3<T> {
        let p = &self.model;
        let k = &self.gains;
        let w = m.omega;
        let (sa, ca) = m.angles.x.sin_cos_portable();
        let (sb, cb) = m.angles.y.sin_cos_portable();
        // gamma / g = R^T (0, 0, -1) for R = Rz Ry Rx.
        let down = Vector3::new(sb, -cb * sa, -cb * ca);
        let gravity = down * p.g;
        let r = Vector3::new(T::zero(), T::zero(), p.l);
        let v = r.cross(&gravity) * p.m;
        let h = p.j * w + p.axes * m.wheel_speed * p.iw;
        let vertical = h.dot(&down);
        let h_perp = h - down * vertical;
        let e = attitude_error(reference, &m.angles);
        let z_b = Vector3::z();
        let w_d = -(h_perp + v * k.kappa) / k.a + z_b * (k.yaw * e.z);
        let h_perp_dot = h.cross(&w) + v - down.cross(&w) * vertical;
        let v_dot = r.cross(&gravity.cross(&w)) * p.m;
        let w_d_dot = -(h_perp_dot + v_dot * k.kappa) / k.a - z_b * (k.yaw * w.z);
        let z = w - w_d;
        let u = -v * T::of(2.0) + w.cross(&h) + self.m_body * (w_d_dot - z * k.lambda);
        self.telemetry.error = e;
        self.telemetry.error_rate = -z;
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

    /// The paper's cube: m 1.4 kg, l 0.135 m, J = diag(0.0347, 0.0347, 0.0116), Iw 0.00155.
    fn paper() -> NonlinearModel<f64> {
        let s3 = 3f64.sqrt();
        let axes = Matrix3::new(
            (2.0f64 / 3.0).sqrt(),
            -1.0 / 6f64.sqrt(),
            -1.0 / 6f64.sqrt(),
            0.0,
            1.0 / 2f64.sqrt(),
            -1.0 / 2f64.sqrt(),
            1.0 / s3,
            1.0 / s3,
            1.0 / s3,
        );
        NonlinearModel {
            m: 1.4,
            l: 0.135,
            g: 9.81,
            j: Matrix3::from_diagonal(&Vector3::new(0.0347, 0.0347, 0.0116)),
            iw: 0.00155,
            axes,
        }
    }

    /// The model's own rates of H, gamma and w under the body torque u (the law's plant).
    fn derivatives(
        p: &NonlinearModel<f64>,
        down: &Vector3<f64>,
        w: &Vector3<f64>,
        h: &Vector3<f64>,
        u: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let v = Vector3::new(0.0, 0.0, p.l).cross(&(down * p.g)) * p.m;
        let m_body = p.j - Matrix3::identity() * p.iw;
        let w_dot = m_body.try_inverse().unwrap() * (v - w.cross(h) + u);
        (h.cross(w) + v, down.cross(w), w_dot)
    }

    #[test]
    fn the_lyapunov_function_falls_as_the_derivation_says() {
        // Upright, then tilted with a spin and spinning wheels: V2' = -kappa |v|^2 -
        // a lambda z.M z at any state, checked against a finite difference of V2 along the
        // model's own motion (which the law's w_d' assumes).
        let p = paper();
        let gains = NonlinearGains::placed(p.m * p.g * p.l, 6.0, 1.0, 40.0, 0.0);
        let mut law = Nonlinear::new(p, gains);
        for (angles, w, wheels) in [
            ([0.3, -0.2, 0.1], [0.4, -0.1, 0.2], [20.0, -5.0, 3.0]),
            ([1.2, 0.4, -2.0], [-1.0, 2.0, 0.5], [-40.0, 10.0, 60.0]),
        ] {
            let angles = Vector3::from(angles);
            let w = Vector3::from(w);
            let wheels = Vector3::from(wheels);
            let m = Measured {
                angles,
                omega: w,
                wheel_speed: wheels,
                dt: 1e-3,
            };
            let u = law.update(&m, &Vector3::zeros());
            let (sa, ca) = angles.x.sin_cos();
            let (sb, cb) = angles.y.sin_cos();
            let down = Vector3::new(sb, -cb * sa, -cb * ca);
            let h = p.j * w + p.axes * wheels * p.iw;
            let m_body = p.j - Matrix3::identity() * p.iw;
            let lyapunov = |down: &Vector3<f64>, w: &Vector3<f64>, h: &Vector3<f64>| {
                let r = Vector3::new(0.0, 0.0, p.l);
                let v = r.cross(&(down * p.g)) * p.m;
                let h_perp = h - down * h.dot(down);
                let u_pot = p.m * r.dot(&(down * p.g)) + p.m * p.g * p.l;
                let w_d = -(h_perp + v * gains.kappa) / gains.a;
                let z = w - w_d;
                gains.a * u_pot + h_perp.norm_squared() / 2.0 + gains.a * z.dot(&(m_body * z)) / 2.0
            };
            let (h_dot, down_dot, w_dot) = derivatives(&p, &down, &w, &h, &u);
            let eps = 1e-7;
            let ahead = lyapunov(
                &(down + down_dot * eps),
                &(w + w_dot * eps),
                &(h + h_dot * eps),
            );
            let behind = lyapunov(
                &(down - down_dot * eps),
                &(w - w_dot * eps),
                &(h - h_dot * eps),
            );
            let rate = (ahead - behind) / (2.0 * eps);
            let v = Vector3::new(0.0, 0.0, p.l).cross(&(down * p.g)) * p.m;
            let z = -law.telemetry().error_rate;
            let predicted =
                -gains.kappa * v.norm_squared() - gains.a * gains.lambda * z.dot(&(m_body * z));
            assert!(
                (rate - predicted).abs() < 1e-6 * predicted.abs().max(1e-3),
                "V2' {rate} against {predicted}"
            );
            assert!(predicted < 0.0);
        }
    }
}
