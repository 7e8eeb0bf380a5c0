//! The capture limit in three dimensions: per push direction, the largest push for which some
//! admissible voltage history keeps the cube from falling, found by optimisation on the exact
//! plant.
//!
//! The history: piecewise-constant volts per wheel over `pieces` pieces of `piece_s` from the
//! push's first step, V_j = v_max sin(z_j) (within the supply by construction), then the
//! scene's LQR with tilt-first saturation to the end of the scene. Where the driver limits the
//! current the pieces are currents instead, i_j = i_max sin(z_j) driven as Rm i + Kb Omega
//! within the supply: volts far beyond the current limit's clamp leave the objective flat.
//! With [`Tail::Recovery`] the recovery law stands in front of that LQR. The first start after
//! the last witness is always the recovery law's own history, each piece's commands averaged. For one push F, L-BFGS
//! (argmin; forward-difference gradient, each piece's difference run from a checkpoint at its
//! start) minimises
//!
//! ```text
//!     J(z) = sum over steps of dt/T [max(0, h_m - h(t)) / h_0]^2      (over `follow_s`)
//! ```
//!
//! with h the height of the lowest vertex other than the pivot, h_0 its height upright and
//! h_m = h_0 / 20 a margin. A history under which every vertex stays above the floor to the
//! end of the scene (the fall rule of every run) is a witness that F can be caught. From the
//! 1-D zero-yaw reference, F is raised (or lowered) in steps of 10 % until a witness is
//! missing (or found), then bisected to `tolerance_n`; each search starts from the last
//! witness, then from every motor at `START_FRACTION` of full voltage against the tilt (the
//! 1-D yaw-free form), then from the zero-yaw form, then from deterministic perturbations of
//! the first.
//!
//! The result is a lower bound on the true limit (a witness is a proof; a missing one is not):
//! more pieces, a longer window, more starts or more iterations can only raise it, which is
//! how convergence is judged.

mod basis;
mod case;
mod optimise;
mod replay;
mod report;
mod search;

pub use basis::{Basis, basis, differs};
pub use case::Case;
pub use replay::replay;
pub use report::{DirectionLimit, LimitReport, push_index};
pub use search::Search;

use serde::{Deserialize, Serialize};

/// How hard the search tries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitSettings {
    /// Pieces of constant volts from the push's first step.
    pub pieces: usize,
    /// Length of a piece, s.
    pub piece_s: f64,
    /// Starts tried per push before it counts as not caught.
    pub starts: usize,
    /// L-BFGS iterations per start.
    pub iterations: u64,
    /// Bisection tolerance on the push, N.
    pub tolerance_n: f64,
    /// Time after the push's start the objective covers, s (the witness check covers the
    /// whole scene).
    pub follow_s: f64,
    /// What takes over after the pieces.
    #[serde(default)]
    pub tail: Tail,
}

/// What takes over after the pieces: any controller is an admissible continuation, and a
/// better one can only raise the limit found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Tail {
    /// The scene's LQR, tilt first.
    #[default]
    Lqr,
    /// The same with the recovery law (its defaults) in front of it.
    Recovery,
}

impl Default for LimitSettings {
    fn default() -> Self {
        Self {
            pieces: 30,
            piece_s: 0.01,
            starts: 3,
            iterations: 40,
            tolerance_n: 0.05,
            follow_s: 1.0,
            tail: Tail::Lqr,
        }
    }
}
