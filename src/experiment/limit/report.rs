//! What a search found and writes: a direction's limit, the report of a sweep's directions
//! (its search over a sweep is `experiment::sweep::optimised`).

use serde::{Deserialize, Serialize};

use super::basis::{Basis, differs};
use super::{LimitSettings, Tail};

/// The limit of one push direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DirectionLimit {
    /// Push direction, degrees from world x towards world y.
    pub azimuth_deg: f64,
    /// The 1-D reference with the torque kept along the tilt axis, N.
    pub zero_yaw_n: f64,
    /// The 1-D reference with every motor at full voltage against the tilt, N.
    pub yaw_free_n: f64,
    /// The largest push with a witness, N.
    pub optimised_n: f64,
    /// The smallest push tried without one, N.
    pub missed_n: f64,
    /// The witness at `optimised_n`: volts on wheels A, B, C per piece, V (without a current
    /// limit).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_v: Vec<[f64; 3]>,
    /// The witness with a current limit: currents per piece, A, driven as Rm i + Kb Omega
    /// within the supply.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub witness_a: Vec<[f64; 3]>,
    /// Runs of the plant the search took.
    pub evaluations: u64,
}

/// The limits of every direction of a limit sweep over a push's azimuth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LimitReport {
    /// The sweep's file stem.
    pub sweep: String,
    /// The path of the push's magnitude the sweep searches.
    pub path: String,
    /// Push duration, s.
    pub duration_s: f64,
    /// How hard the search tried.
    pub settings: LimitSettings,
    /// What it was computed for (see [`basis`]); a sweep that takes the report as its
    /// `reference` must have the same.
    #[serde(default, skip_serializing_if = "Basis::is_empty")]
    pub basis: Basis,
    /// Per direction, in the sweep's order.
    pub directions: Vec<DirectionLimit>,
}

/// The disturbance index K of a path `disturbances[K].force.magnitude`.
pub fn push_index(path: &str) -> Option<usize> {
    path.strip_prefix("disturbances[")
        .and_then(|p| p.strip_suffix("].force.magnitude"))
        .and_then(|k| k.parse::<usize>().ok())
}

impl LimitReport {
    /// Why this report cannot be continued as the search `other` (same sweep and push, same
    /// settings, computed for the same cube and push), if it cannot; a report written before
    /// reports carried their basis is continued on the rest alone, and gets `other`'s.
    pub fn continues_as(&self, other: &LimitReport) -> Result<(), String> {
        if self.path != other.path {
            return Err(format!(
                "it is the limit of `{}`, not `{}`",
                self.path, other.path
            ));
        }
        if self.settings != other.settings {
            return Err(format!(
                "it was searched with other settings ({}), not {}",
                settings_text(&self.settings),
                settings_text(&other.settings)
            ));
        }
        if !self.basis.is_empty() {
            differs(&self.basis, &other.basis)?;
        }
        Ok(())
    }
}

/// The settings as the command line gives them.
fn settings_text(s: &LimitSettings) -> String {
    format!(
        "--pieces {} --piece-ms {} --starts {} --iterations {} --tolerance {} --tail {}",
        s.pieces,
        crate::format::num(s.piece_s * 1e3),
        s.starts,
        s.iterations,
        crate::format::num(s.tolerance_n),
        match s.tail {
            Tail::Lqr => "lqr",
            Tail::Recovery => "recovery",
        }
    )
}

impl LimitReport {
    /// One row per direction: the 1-D references, the optimised limit and the push missed.
    pub fn table(&self) -> crate::record::table::Table {
        use crate::record::table::{Align::Right, Table};
        let mut t = Table::new(
            format!(
                "capture limit of {} ({} s push; {} pieces of {} ms, {} starts)",
                self.sweep,
                crate::format::num(self.duration_s),
                self.settings.pieces,
                crate::format::num(self.settings.piece_s * 1e3),
                self.settings.starts
            ),
            &[
                ("azimuth (deg)", Right),
                ("1-D zero yaw (N)", Right),
                ("1-D yaw free (N)", Right),
                ("optimised (N)", Right),
                ("missed (N)", Right),
                ("runs", Right),
            ],
        );
        for d in &self.directions {
            t.row(vec![
                crate::format::num(d.azimuth_deg),
                format!("{:.2}", d.zero_yaw_n),
                format!("{:.2}", d.yaw_free_n),
                format!("{:.2}", d.optimised_n),
                format!("{:.2}", d.missed_n),
                d.evaluations.to_string(),
            ]);
        }
        t
    }
}
