//! The recovery law around a balance controller (scene field `recovery`): the control
//! crate's switching law on the unstable mode (`cubli_control::recovery`), in force while the
//! divergence is large, the balance controller's command otherwise. The balance controller
//! runs every step either way, so its filters follow the state it takes over.

use cubli_control::Real;
use cubli_control::recovery::{self, RecoveryGains};
use serde::{Deserialize, Serialize};

use super::law::reading;
use super::{Command, Controller, Telemetry};
use crate::model::{CubeState, Model};

/// When the recovery law takes over and hands back (scene field `recovery`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecoverySettings {
    /// Divergence |s| = |omega_xy + lambda theta| above which the law takes over, rad/s.
    pub engage: f64,
    /// |s| below which it hands back to the balance controller, rad/s.
    pub release: f64,
    /// Width of the proportional band of a wheel nearly across s (0 to 1).
    pub band: f64,
    /// |omega_z| above which the law's yaw torque may no longer add to the yaw rate, rad/s
    /// (none by default: measured on the push limit, a budget of 3 to 6 rad/s only lowers it).
    pub yaw_budget: Option<f64>,
}

impl Default for RecoverySettings {
    fn default() -> Self {
        Self {
            engage: 0.4,
            release: 0.2,
            band: 0.1,
            yaw_budget: None,
        }
    }
}

impl RecoverySettings {
    /// The crate's gains for `model`: lambda = sqrt(m g l / J'), J' = (Ix + Iy) / 2 - Iw; the
    /// capture bound from one wheel's stall torque, Kt min(v_max / Rm, i_max).
    pub fn gains<T: Real>(&self, model: &Model) -> RecoveryGains<T> {
        let p = &model.params;
        let j = 0.5 * (p.ix + p.iy) - p.iw;
        let lambda = (p.m * p.g * p.l / j).sqrt();
        let stall = p.kt * p.i_max.map_or(p.v_max / p.rm, |i| i.min(p.v_max / p.rm));
        RecoveryGains {
            capture: T::of(stall / (j * lambda)),
            lambda: T::of(lambda),
            engage: T::of(self.engage),
            release: T::of(self.release),
            band: T::of(self.band),
            yaw_budget: self.yaw_budget.map_or(T::INFINITY, T::of),
        }
    }
}

/// A balance controller with the recovery law in front of it.
pub struct Recovery<T: Real> {
    law: recovery::Recovery<T>,
    balance: Box<dyn Controller>,
}

impl<T: Real> Recovery<T> {
    /// `balance` behind the recovery law of `settings` for `model`.
    pub fn new(settings: &RecoverySettings, model: &Model, balance: Box<dyn Controller>) -> Self {
        let law = recovery::Recovery::new(
            settings.gains(model),
            super::allocation::drive(model).cast(),
        );
        Self { law, balance }
    }
}

impl<T: Real> Controller for Recovery<T> {
    fn name(&self) -> &'static str {
        self.balance.name()
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let command = self.balance.update(measured, dt);
        match self.law.update(&reading::<T>(measured, dt)) {
            Some(volts) => Command::Volts(volts.map(T::to_f64)),
            None => command,
        }
    }

    fn channels(&self) -> Vec<super::Channel> {
        super::signals::telemetry_channels()
    }

    fn telemetry(&self) -> Option<Telemetry> {
        self.balance.telemetry()
    }
}
