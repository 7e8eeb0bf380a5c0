//! The paper's fuzzy self-tuning PID: per axis, e and ec (its filtered rate) are scaled by
//! ke and kec onto the fuzzy universes; the rule base returns (dkp, dki, dkd), and
//! kp = kp0 + ku_p dkp (likewise ki, kd), floored at zero, re-evaluated every step.

use nalgebra::Vector3;

use crate::fuzzy::Corrections;
use crate::pid::{AxisState, PidGains, attitude_error};
use crate::{Law, Measured, Real, Telemetry};

/// The fuzzy self-tuning PID's base gains and scales (the paper's section 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzyPidGains<T> {
    /// The base gains kp0, ki0, kd0, the derivative filter and the integral clamp.
    pub base: PidGains<T>,
    /// Scale of e onto the input universe, 1/rad.
    pub ke: [T; 3],
    /// Scale of ec onto the input universe, s/rad.
    pub kec: [T; 3],
    /// Scale of dkp onto kp, N m/rad per unit of dkp.
    pub ku_p: [T; 3],
    /// Scale of dki onto ki, N m/(rad s) per unit of dki.
    pub ku_i: [T; 3],
    /// Scale of dkd onto kd, N m s/rad per unit of dkd.
    pub ku_d: [T; 3],
}

impl<T: Real> FuzzyPidGains<T> {
    /// The gains in another scalar type, each rounded to it.
    pub fn cast<U: Real>(&self) -> FuzzyPidGains<U> {
        let c = |v: [T; 3]| v.map(T::cast::<U>);
        FuzzyPidGains {
            base: self.base.cast(),
            ke: c(self.ke),
            kec: c(self.kec),
            ku_p: c(self.ku_p),
            ku_i: c(self.ku_i),
            ku_d: c(self.ku_d),
        }
    }
}

/// The fuzzy self-tuning PID, one loop per axis, its corrections from `C` (an
/// [`Inference`](crate::fuzzy::Inference) or a table of one).
#[derive(Debug, Clone)]
pub struct FuzzyPid<T, C> {
    gains: FuzzyPidGains<T>,
    corrections: C,
    axes: [AxisState<T>; 3],
    telemetry: Telemetry<T>,
}

impl<T: Real, C: Corrections<T>> FuzzyPid<T, C> {
    /// A controller with these gains and corrections, at rest.
    pub fn new(gains: FuzzyPidGains<T>, corrections: C) -> Self {
        Self {
            gains,
            corrections,
            axes: [AxisState::at_rest(); 3],
            telemetry: Telemetry::zero(),
        }
    }

    /// The gains it was built with.
    pub fn base(&self) -> &FuzzyPidGains<T> {
        &self.gains
    }

    /// The source of its corrections.
    #[inline]
    pub fn corrections(&self) -> &C {
        &self.corrections
    }

    /// The gains (kp, ki, kd) of axis `k` (0 to 2) for error `e` (rad) and rate `ec` (rad/s).
    #[inline]
    pub fn gains(&self, k: usize, e: T, ec: T) -> [T; 3] {
        let s = &self.gains;
        let k = k.min(2);
        let (x, y) = (s.ke[k] * e, s.kec[k] * ec);
        let d = self.corrections.corrections(x, y);
        let zero = T::zero();
        [
            (s.base.kp[k] + s.ku_p[k] * d[0]).greater(zero),
            (s.base.ki[k] + s.ku_i[k] * d[1]).greater(zero),
            (s.base.kd[k] + s.ku_d[k] * d[2]).greater(zero),
        ]
    }
}

impl<T: Real, C: Corrections<T>> Law<T> for FuzzyPid<T, C> {
    const NAME: &'static str = "fuzzy-pid";

    #[inline]
    fn update(&mut self, m: &Measured<T>, reference: &Vector3<T>) -> Vector3<T> {
        let e = attitude_error(reference, &m.angles);
        let (tf, limit) = (self.gains.base.tf, self.gains.base.i_limit);
        let mut u = Vector3::zeros();
        for k in 0..3 {
            let ec = self.axes[k].update_rate(e[k], m.dt, tf);
            let [kp, ki, kd] = self.gains(k, e[k], ec);
            let i = self.axes[k].integrate(ki, e[k], m.dt, limit);
            u[k] = kp * e[k] + i + kd * ec;
            self.telemetry.error[k] = e[k];
            self.telemetry.error_rate[k] = ec;
            self.telemetry.gains[k] = [kp, ki, kd];
        }
        u
    }

    #[inline]
    fn telemetry(&self) -> &Telemetry<T> {
        &self.telemetry
    }
}
