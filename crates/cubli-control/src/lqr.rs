//! Full-state feedback on the linearised corner balance: u = -K x with the state
//! x = (-e, omega, (A Omega)_x, (A Omega)_y): the attitude error e (rad), the body rates
//! (rad/s) and the horizontal components of the wheel momentum direction (rad/s). The gain K
//! is designed elsewhere (the simulator's Riccati iteration) and handed over.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::pid::attitude_error;
use crate::{Law, Measured, Real, Telemetry};

/// States of the linearised model.
pub const NX: usize = 8;
/// Inputs (body torques).
pub const NU: usize = 3;

/// Applies a designed gain (24 gains, the wheel axes and the telemetry: 384 bytes in f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lqr<T> {
    gain: SMatrix<T, NU, NX>,
    a: Matrix3<T>,
    telemetry: Telemetry<T>,
}

impl<T: Real> Lqr<T> {
    /// The controller u = -K x for the gain `gain` and the wheel axes `a` (in B, one per
    /// column).
    pub fn new(gain: SMatrix<T, NU, NX>, a: Matrix3<T>) -> Self {
        Self {
            gain,
            a,
            telemetry: Telemetry::zero(),
        }
    }

    /// The gain K.
    pub fn gain(&self) -> &SMatrix<T, NU, NX> {
        &self.gain
    }
}

impl<T: Real> Law<T> for Lqr<T> {
    const NAME: &'static str = "lqr";

    #[inline]
    fn update(&mut self, m: &Measured<T>, reference: &Vector3<T>) -> Vector3<T> {
        let e = attitude_error(reference, &m.angles);
        let wb = self.a * m.wheel_speed;
        let x = SVector::<T, NX>::from_column_slice(&[
            -e.x, -e.y, -e.z, m.omega.x, m.omega.y, m.omega.z, wb.x, wb.y,
        ]);
        let u = -(self.gain * x);
        self.telemetry.error = e;
        self.telemetry.error_rate = -m.omega;
        Vector3::new(u[0], u[1], u[2])
    }

    #[inline]
    fn telemetry(&self) -> &Telemetry<T> {
        &self.telemetry
    }
}
