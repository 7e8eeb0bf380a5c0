//! Whether a run met its scene's goal, which is more than lasting its duration: on the floor
//! a cube that topples onto a face lasts the run too, and a jump-up that falls back reports a
//! completed run. A goal holds when
//! - the run was not stopped by a fall or a non-finite state,
//! - at the end the cube is within `final_error_deg` of its balance: the angle between its
//!   diagonal and the reference's at a corner, |theta| on an edge (deg), and
//! - a supervisory controller reached every stage named in `stages` (for the jump-up, by
//!   default, its last one: balancing on the corner, which it reaches only through the others),
//! - a walk took every step of its path (each the cube still on a new face).

use serde::{Deserialize, Serialize};

use super::Ending;
use crate::control::{ControllerKind, Reference};
use crate::model::{Balance, CubeState, Model, frames};

/// Default tolerance of the final balance error, deg.
pub const DEFAULT_FINAL_ERROR_DEG: f64 = 2.0;

/// A scene's goal as written (`goal: (final_error_deg: 1.0)`); absent fields take the
/// defaults of the module documentation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalSpec {
    /// Largest balance error at the end, deg (2 by default).
    pub final_error_deg: Option<f64>,
    /// Stages of a supervisory controller the run must reach (the jump-up's last by default).
    pub stages: Option<Vec<String>>,
}

/// The goal with its defaults filled in for the controller that runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    pub final_error_deg: f64,
    pub stages: Vec<String>,
    /// The steps a walk must take.
    pub steps: Option<usize>,
}

impl GoalSpec {
    pub fn resolve(&self, controller: ControllerKind) -> Goal {
        let stages = match (&self.stages, controller) {
            (Some(s), _) => s.clone(),
            (None, ControllerKind::JumpUp) => {
                vec![crate::control::jump::Phase::HoldCorner.name().to_string()]
            }
            (None, _) => Vec::new(),
        };
        Goal {
            final_error_deg: self.final_error_deg.unwrap_or(DEFAULT_FINAL_ERROR_DEG),
            stages,
            steps: None,
        }
    }
}

/// What the goal's check found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    pub success: bool,
    /// The rule and, when it failed, which part of it, in words.
    pub reason: String,
}

/// The final balance error, deg: against the reference's vertical at a corner, the distance
/// from the edge balance on an edge ([`Balance::error`]).
pub fn final_error_deg(
    model: &Model,
    balance: Balance,
    reference: &Reference,
    last: &CubeState,
) -> f64 {
    match balance {
        Balance::Corner => {
            let r = frames::quat_from_angles(&reference.at(last.t));
            let z = nalgebra::Vector3::z();
            frames::to_deg((last.q * z).angle(&(r * z)))
        }
        // Off the edge too (upright on the corner the angle about the edge is zero).
        Balance::Edge(_) | Balance::Face(_) | Balance::Floor => {
            frames::to_deg(balance.error(model, last))
        }
    }
}

impl Goal {
    /// Judges a run that ended with `ending` in `last`, having entered `stages` and taken
    /// `steps` steps of a walk.
    pub fn judge(
        &self,
        ending: Ending,
        final_error_deg: f64,
        stages: &[&str],
        steps: usize,
    ) -> Verdict {
        let missing: Vec<&String> = self
            .stages
            .iter()
            .filter(|s| !stages.contains(&s.as_str()))
            .collect();
        let failure = match ending {
            Ending::Fell { t } => Some(format!("the cube fell at {t:.3} s")),
            Ending::NonFinite { t, .. } => Some(format!("the state became non-finite at {t:.3} s")),
            Ending::Lost { t, .. } => Some(format!("the controller gave no command at {t:.3} s")),
            _ if final_error_deg.is_nan() || final_error_deg > self.final_error_deg => {
                Some(format!(
                    "{} deg from the balance at the end, more than {} deg",
                    crate::format::num(final_error_deg),
                    self.final_error_deg
                ))
            }
            _ if !missing.is_empty() => Some(format!(
                "never reached the stage \"{}\"",
                missing
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join("\", \"")
            )),
            _ if self.steps.is_some_and(|n| steps < n) => Some(format!(
                "took {steps} of the path's {} steps",
                self.steps.unwrap_or(0)
            )),
            _ => None,
        };
        let mut rule = format!(
            "no fall, within {} deg of the balance at the end",
            self.final_error_deg
        );
        for s in &self.stages {
            rule.push_str(&format!(", stage \"{s}\" reached"));
        }
        if let Some(n) = self.steps {
            rule.push_str(&format!(", {n} steps walked"));
        }
        match failure {
            None => Verdict {
                success: true,
                reason: format!("met ({rule}: {} deg)", crate::format::num(final_error_deg)),
            },
            Some(why) => Verdict {
                success: false,
                reason: format!("not met: {why} (goal: {rule})"),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_fails_on_a_fall_a_final_error_or_a_missing_stage() {
        let goal = GoalSpec::default().resolve(ControllerKind::JumpUp);
        let last = crate::control::jump::Phase::HoldCorner.name();
        assert!(goal.judge(Ending::Completed, 0.5, &[last], 0).success);
        assert!(!goal.judge(Ending::Completed, 0.5, &[], 0).success);
        assert!(!goal.judge(Ending::Completed, 5.0, &[last], 0).success);
        assert!(!goal.judge(Ending::Fell { t: 1.0 }, 0.5, &[last], 0).success);
        let plain = GoalSpec::default().resolve(ControllerKind::Lqr);
        assert!(plain.judge(Ending::AtRest { t: 1.0 }, 1.9, &[], 0).success);
        assert!(!plain.judge(Ending::Completed, f64::NAN, &[], 0).success);
        let walk = Goal {
            steps: Some(4),
            ..plain
        };
        assert!(walk.judge(Ending::Completed, 0.1, &[], 4).success);
        assert!(!walk.judge(Ending::Completed, 0.1, &[], 3).success);
    }
}
