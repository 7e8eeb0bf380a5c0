//! The paper's fuzzy self-tuning PID: per axis, e and ec (its filtered rate) are scaled by
//! ke and kec onto the fuzzy universes; the rule base returns (dkp, dki, dkd), and
//! kp = kp0 + ku_p dkp (likewise ki, kd), floored at zero, re-evaluated every step.

use std::sync::Arc;

use cubli_control::Real;
use cubli_control::fuzzy::{Corrections, Inference};
use cubli_control::fuzzy_pid::{self, FuzzyPidGains};
use cubli_control::pid::PidGains;
use serde::{Deserialize, Serialize};

use super::fuzzy::{Defuzz, FuzzyEngine};
use super::fuzzy_table::GainTable;
use super::law::Balancing;
use super::reference::Reference;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
/// The fuzzy self-tuning PID's base gains and universes (the paper's section 3).
pub struct FuzzyPidSettings {
    /// The base gains kp0, ki0, kd0, the derivative filter and the integral clamp.
    pub base: PidGains<f64>,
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
            base: PidGains::default(),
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

impl FuzzyPidSettings {
    /// The gains as the control crate takes them.
    pub fn gains(&self) -> FuzzyPidGains<f64> {
        FuzzyPidGains {
            base: self.base,
            ke: self.ke,
            kec: self.kec,
            ku_p: self.ku_p,
            ku_i: self.ku_i,
            ku_d: self.ku_d,
        }
    }
}

/// Where the corrections come from: the engine (exact centroid, sampled or weighted average)
/// or the table made of its exact centroid (read in f64, then rounded to `T`).
#[derive(Debug, Clone)]
pub enum Source<T> {
    /// The rule base, evaluated each time.
    Engine(Box<Inference<T>>),
    /// Its tabulated centroid, shared between controllers.
    Table(Arc<GainTable>),
}

impl<T: Real> Corrections<T> for Source<T> {
    #[inline]
    fn corrections(&self, e: T, ec: T) -> [T; 3] {
        match self {
            Source::Engine(i) => i.corrections(e, ec),
            Source::Table(t) => t.eval(e.to_f64(), ec.to_f64()).map(T::of),
        }
    }
}

/// The paper's fuzzy self-tuning PID, one loop per axis, in `T`.
pub type FuzzyPid<T = f64> = Balancing<T, fuzzy_pid::FuzzyPid<T, Source<T>>>;

impl<T: Real> FuzzyPid<T> {
    /// A controller with these settings, rule base and attitude reference.
    pub fn new(settings: FuzzyPidSettings, engine: FuzzyEngine, reference: Reference) -> Self {
        let source = match settings.defuzz {
            Defuzz::Table(cells) => Source::Table(GainTable::shared(&engine, cells)),
            d => Source::Engine(Box::new(Inference {
                engine: engine.engine().cast(),
                defuzz: d.engine(),
            })),
        };
        Balancing::of(
            fuzzy_pid::FuzzyPid::new(settings.gains().cast(), source),
            reference,
        )
    }
}
