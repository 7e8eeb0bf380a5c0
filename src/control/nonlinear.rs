//! The backstepping corner controller (`cubli_control::nonlinear`, whose documentation derives
//! it) with its four parameters as a scene names them, each a frequency or a ratio one can
//! reason about:
//!
//! - `natural_hz` and `damping`: where the linearised tilt-and-momentum loop sits
//!   (s^2 + 2 zeta w_n s + w_n^2): how fast a tilt and the wheels' horizontal momentum die out
//!   together, and how much they overshoot. Higher is stiffer and asks for more torque.
//! - `rate_hz`: how fast the body rate follows the rate the outer loop asks for; well above
//!   `natural_hz` (a cascade), below the drivers' bandwidth.
//! - `yaw_hz`: how fast the heading follows its reference; it does no work against gravity, so
//!   it can be set apart from the rest (0: the heading is left free).
//!
//! The shipped values were set from those roles, then `natural_hz` from a scan of the 10 A
//! region of attraction (docs/controllers.md): 0.3 to 0.7 Hz catch the most starts there, 1 Hz
//! two fewer, 2 Hz nearly none (the drivers saturate); natural 0.6 Hz at damping 1, the rate
//! loop at 8 Hz, the heading at 0.2 Hz.

use cubli_control::Real;
use cubli_control::nonlinear::{self, NonlinearGains, NonlinearModel};
use serde::{Deserialize, Serialize};

use super::law::Balancing;
use super::reference::Reference;
use crate::model::Model;

/// The four parameters, as a scene writes them: `Nonlinear(natural_hz: 1.0, ...)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonlinearSettings {
    /// Natural frequency of the linearised tilt-and-momentum loop, Hz.
    pub natural_hz: f64,
    /// Its damping ratio.
    pub damping: f64,
    /// The rate loop's bandwidth, Hz.
    pub rate_hz: f64,
    /// The heading loop's bandwidth, Hz (0: heading free).
    pub yaw_hz: f64,
}

impl Default for NonlinearSettings {
    fn default() -> Self {
        Self {
            natural_hz: 0.6,
            damping: 1.0,
            rate_hz: 8.0,
            yaw_hz: 0.2,
        }
    }
}

impl NonlinearSettings {
    /// The law's gains for `model` (its gravity moment m g l).
    pub fn gains(&self, model: &Model) -> NonlinearGains<f64> {
        let p = &model.params;
        let tau = std::f64::consts::TAU;
        NonlinearGains::placed(
            p.m * p.g * p.l,
            tau * self.natural_hz,
            self.damping,
            tau * self.rate_hz,
            tau * self.yaw_hz,
        )
    }
}

/// The backstepping law in `T`, with the scene's reference (its yaw; it balances upright).
pub type Nonlinear<T = f64> = Balancing<T, nonlinear::Nonlinear<T>>;

impl<T: Real> Nonlinear<T> {
    /// The law for `model` with `settings`, following `reference`'s heading.
    pub fn new(settings: &NonlinearSettings, model: &Model, reference: Reference) -> Self {
        let p = &model.params;
        let g = settings.gains(model);
        let law = nonlinear::Nonlinear::new(
            NonlinearModel {
                m: T::of(p.m),
                l: T::of(p.l),
                g: T::of(p.g),
                j: model.j.map(T::of),
                iw: T::of(p.iw),
                axes: model.a.map(T::of),
            },
            NonlinearGains {
                a: T::of(g.a),
                kappa: T::of(g.kappa),
                lambda: T::of(g.lambda),
                yaw: T::of(g.yaw),
            },
        );
        Balancing::of(law, reference)
    }
}
