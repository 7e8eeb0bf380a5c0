//! The paper's fuzzy self-tuning PID: per axis, e and ec (its filtered rate) are scaled by
//! ke and kec onto the fuzzy universes; the rule base returns (dkp, dki, dkd), and
//! kp = kp0 + ku_p dkp (likewise ki, kd), floored at zero, re-evaluated every step.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::fuzzy::{Defuzz, FuzzyEngine};
use super::fuzzy_table::GainTable;
use super::pid::{AxisState, PidSettings, attitude_error};
use super::reference::Reference;
use super::{Command, Controller, Telemetry};
use crate::model::CubeState;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
/// The fuzzy self-tuning PID's base gains and universes (the paper's section 3).
pub struct FuzzyPidSettings {
    /// The base gains kp0, ki0, kd0, the derivative filter and the integral clamp.
    pub base: PidSettings,
    /// Scale of e onto the input universe, 1/rad.
    pub ke: [f64; 3],
    /// Scale of ec onto the input universe, s/rad.
    pub kec: [f64; 3],
    /// Scale of dkp onto kp, N m/rad per unit of dkp.
    pub ku_p: [f64; 3],
    /// Scale of dki onto ki, N m/(rad s) per unit of dki.
    pub ku_i: [f64; 3],
    /// Scale of dkd onto kd, N m s/rad per unit of dkd.
    pub ku_d: [f64; 3],
    /// How the gain corrections are defuzzified.
    pub defuzz: Defuzz,
    /// A rule file (relative to the scene file); the paper's embedded rules when absent.
    pub rules: Option<String>,
}

impl Default for FuzzyPidSettings {
    /// Hand-set: the PID defaults as base gains; ke and kec map 5 deg (10 deg in yaw) and
    /// 1 rad/s (2 rad/s) onto the end of the universe; moderate corrections.
    fn default() -> Self {
        Self {
            base: PidSettings::default(),
            ke: [69.0, 69.0, 34.0],
            kec: [6.0, 6.0, 3.0],
            ku_p: [1.0, 1.0, 0.3],
            ku_i: [5.0, 5.0, 2.0],
            ku_d: [0.1, 0.1, 0.03],
            defuzz: Defuzz::Centroid,
            rules: None,
        }
    }
}

/// The paper's fuzzy self-tuning PID, one loop per axis: base gains corrected each step by the rule base.
pub struct FuzzyPid {
    settings: FuzzyPidSettings,
    engine: FuzzyEngine,
    /// The tabulated corrections, when `defuzz` is `Table`.
    table: Option<Arc<GainTable>>,
    reference: Reference,
    axes: [AxisState; 3],
    telemetry: Telemetry,
}

impl FuzzyPid {
    /// A controller with these settings, rule base and attitude reference.
    pub fn new(settings: FuzzyPidSettings, engine: FuzzyEngine, reference: Reference) -> Self {
        let table = match settings.defuzz {
            Defuzz::Table(cells) => Some(GainTable::shared(&engine, cells)),
            _ => None,
        };
        Self {
            settings,
            engine,
            table,
            reference,
            axes: [AxisState::default(); 3],
            telemetry: Telemetry::default(),
        }
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &FuzzyPidSettings {
        &self.settings
    }

    /// The gains (kp, ki, kd) of axis `k` for error `e` (rad) and rate `ec` (rad/s).
    pub fn gains(&self, k: usize, e: f64, ec: f64) -> [f64; 3] {
        let s = &self.settings;
        let (x, y) = (s.ke[k] * e, s.kec[k] * ec);
        let d = match &self.table {
            Some(t) => t.eval(x, y),
            None => self.engine.infer(x, y, s.defuzz),
        };
        [
            (s.base.kp[k] + s.ku_p[k] * d[0]).max(0.0),
            (s.base.ki[k] + s.ku_i[k] * d[1]).max(0.0),
            (s.base.kd[k] + s.ku_d[k] * d[2]).max(0.0),
        ]
    }
}

impl Controller for FuzzyPid {
    fn name(&self) -> &'static str {
        "fuzzy-pid"
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        let e = attitude_error(&self.reference, measured);
        let (tf, limit) = (self.settings.base.tf, self.settings.base.i_limit);
        let mut u = Vector3::zeros();
        for k in 0..3 {
            let ec = self.axes[k].update_rate(e[k], dt, tf);
            let [kp, ki, kd] = self.gains(k, e[k], ec);
            let i = self.axes[k].integrate(ki, e[k], dt, limit);
            u[k] = kp * e[k] + i + kd * ec;
            self.telemetry.error[k] = e[k];
            self.telemetry.error_rate[k] = ec;
            self.telemetry.gains[k] = [kp, ki, kd];
        }
        Command::BodyTorque(u)
    }

    fn telemetry(&self) -> Option<&Telemetry> {
        Some(&self.telemetry)
    }
}
