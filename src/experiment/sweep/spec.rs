//! Sweep files: a base scene, the controllers to compare, and axes over any scene field.
//!
//! ```text
//! (
//!     scene: "../push-recovery.ron",          // relative to the sweep file
//!     controllers: [FuzzyPid, Pid, Lqr],
//!     plant: Some(Exact),                      // the scene's own when absent
//!     duration: Some(3.0),                     // s, the scene's own when absent
//!     seed: 1,                                 // derives every trial's seed and draws
//!     samples: 1,                              // Monte Carlo draws per grid cell
//!     axes: [
//!         (path: "disturbances[0].force.magnitude", values: Range(from: 2.0, to: 14.0, count: 13)),
//!         (path: "disturbances[0].force.azimuth_deg", values: List([0.0, 45.0])),
//!         (path: "true_params.m", values: Uniform(min: 1.2, max: 1.4)),
//!     ],
//! )
//! ```
//!
//! A path names a field as a scene writes it: struct fields by name, list elements by
//! `[k]`, tuple elements by `.k` (`initial.attitude_deg.0`). A three-vector (a force, an
//! impulse) also takes `.magnitude` (its direction kept) and `.azimuth_deg` (turned about the
//! vertical, its horizontal length and vertical part kept). `Range` and `List` axes make a
//! grid; `Uniform` and `Normal` axes are drawn anew for each of the `samples` trials of a grid
//! cell. `samples` also replicates a cell without random axes: each sample has its own seed.
//! A `List` may hold vectors for a field that is one (`sensors.imus[0].position`).
//!
//! With `limit: (path: "disturbances[0].force.magnitude", low: 0.0, high: 30.0,
//! tolerance: 0.1)`, each case and controller is not run once but searched by bisection for
//! the largest value of that path the cube survives (the push-recovery envelope over the
//! directions of an azimuth axis, say). With `reference: "../../assets/limits/push-limit.json"`
//! (what `cubli limit` wrote for the same push), the summary gives each controller's limit per
//! direction as a share of the optimised one, and the envelope draws the optimised limit.

use serde::{Deserialize, Serialize};

use crate::control::ControllerKind;
use crate::plant::PlantKind;

/// One value of a list axis: a number, a vector for a field that takes one (a mounting
/// point, an initial attitude), or the name of a choice for a field that is one (`plant:
/// Exact`, a wheel `A`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisValue {
    /// A number.
    Number(f64),
    /// A vector of numbers.
    Vector(Vec<f64>),
    /// The name of a choice, as the scene writes it.
    Name(String),
}

impl AxisValue {
    /// The number, when it is one.
    pub fn number(&self) -> Option<f64> {
        match self {
            AxisValue::Number(v) => Some(*v),
            AxisValue::Vector(_) | AxisValue::Name(_) => None,
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            AxisValue::Number(v) => v.is_finite(),
            AxisValue::Vector(v) => v.iter().all(|x| x.is_finite()),
            AxisValue::Name(_) => true,
        }
    }
}

/// As a CSV cell: a number as Rust prints it (exact round trip), a vector as its components
/// between brackets, separated by spaces (no comma, so the cell needs no quotes).
impl std::fmt::Display for AxisValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisValue::Number(v) => write!(f, "{v}"),
            AxisValue::Vector(v) => {
                let parts: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
                write!(f, "[{}]", parts.join(" "))
            }
            AxisValue::Name(n) => f.write_str(n),
        }
    }
}

/// The values an axis takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Values {
    /// `count` evenly spaced values from `from` to `to`, both included.
    Range {
        /// First value.
        from: f64,
        /// Last value.
        to: f64,
        /// Values, evenly spaced.
        count: u64,
    },
    /// These values (numbers, or vectors for a vector field).
    List(Vec<AxisValue>),
    /// Drawn uniformly from [min, max).
    Uniform {
        /// Least value.
        min: f64,
        /// Largest value.
        max: f64,
    },
    /// Drawn from a normal distribution.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
}

impl Values {
    /// The number of grid values of a grid axis; `None` for a random one.
    pub fn grid_len(&self) -> Option<u64> {
        match self {
            Values::Range { count, .. } => Some(*count),
            Values::List(v) => Some(v.len() as u64),
            Values::Uniform { .. } | Values::Normal { .. } => None,
        }
    }

    /// Grid value `k` (below [`Values::grid_len`]) of a grid axis, computed without
    /// expanding the others.
    pub fn grid_value(&self, k: u64) -> Option<AxisValue> {
        match self {
            Values::Range { from, to, count } => Some(AxisValue::Number(match count {
                0 => return None,
                1 => *from,
                n => from + (to - from) * k as f64 / (n - 1) as f64,
            })),
            Values::List(v) => v.get(k as usize).cloned(),
            Values::Uniform { .. } | Values::Normal { .. } => None,
        }
    }
}

/// A limit search: per case and controller, the largest value of `path` the cube survives,
/// by bisection between `low` and `high` to within `tolerance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSpec {
    pub path: String,
    pub low: f64,
    pub high: f64,
    pub tolerance: f64,
}

/// One axis of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The scene field, as the scene writes it.
    pub path: String,
    /// The values the axis takes.
    pub values: Values,
}

/// A sweep file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The base scene, relative to the sweep file.
    pub scene: String,
    /// Controllers to compare (their settings from the scene, else the built-in ones).
    #[serde(default = "all_feedback")]
    pub controllers: Vec<ControllerKind>,
    /// Plant instead of the scene's own.
    #[serde(default)]
    pub plant: Option<PlantKind>,
    /// Duration instead of the scene's own, s.
    #[serde(default)]
    pub duration: Option<f64>,
    #[serde(default)]
    /// The seed the trials derive theirs from.
    pub seed: u64,
    /// Trials per grid cell and controller: the draws of the random axes, and replicates
    /// with their own seed (noise, random disturbances) whatever the axes.
    #[serde(default = "one")]
    pub samples: u64,
    #[serde(default)]
    /// The fields varied, each over its values.
    pub axes: Vec<Axis>,
    /// Search each case for the largest value survived instead of running it once.
    #[serde(default)]
    pub limit: Option<LimitSpec>,
    /// With a limit search over a push's azimuth: the optimised limits (`cubli limit`'s JSON,
    /// relative to the sweep file) each controller's limit is compared with.
    #[serde(default)]
    pub reference: Option<String>,
}

fn all_feedback() -> Vec<ControllerKind> {
    ControllerKind::FEEDBACK.to_vec()
}

fn one() -> u64 {
    1
}

/// An axis label for a scene field: what it is in words with its unit, then its path.
pub fn axis_label(path: &str) -> String {
    // The last named field (a vector's component is named by the path itself).
    let names: Vec<&str> = path
        .split(['.', '[', ']'])
        .filter(|t| !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()))
        .collect();
    let last = names.last().copied().unwrap_or(path);
    let parent = names.len().checked_sub(2).map_or("", |k| names[k]);
    let unit = match (parent, last) {
        (_, "magnitude") if path.contains("impulse") => "impulse, N s",
        (_, "magnitude") if path.contains("torque") => "torque, N m",
        (_, "magnitude") => "force, N",
        (_, "azimuth_deg") => "direction from world x, deg",
        (_, "start") => "start, s",
        (_, "duration") if path.contains('[') => "duration, s",
        (_, "duration") => "run length, s",
        (_, "dt") => "physics step, s",
        (_, "m") => "mass, kg",
        (_, "l") => "centre-of-mass distance, m",
        (_, "iw") => "wheel inertia, kg m^2",
        (_, "ix" | "iy" | "iz") => "locked inertia, kg m^2",
        (_, "kt") => "torque constant, N m/A",
        (_, "kb") => "back-EMF constant, V s/rad",
        (_, "rm") => "winding resistance, ohm",
        (_, "v_max") => "supply, V",
        (_, "i_max") => "current limit, A",
        ("params" | "true_params", "viscous") => "rotor viscous friction, N m s/rad",
        ("params" | "true_params", "coulomb") => "rotor Coulomb friction, N m",
        (_, "delay_steps") => "delay, steps",
        ("attitude", "noise") => "attitude noise (sd), deg",
        ("body_rates" | "wheel_speeds", "noise") => "noise (sd), rad/s",
        ("attitude", "bias") => "attitude bias, deg",
        (_, "noise_density") => "noise density",
        (_, "latency_s") => "latency, s",
        (_, "rate_hz") => "rate, Hz",
        (_, "attitude_deg") => "initial angle, deg",
        (_, "body_rates") => "initial body rate, rad/s",
        (_, "wheel_speeds") => "initial wheel speed, rad/s",
        (_, "position") if parent == "initial" => "initial position, m",
        (_, "position") => "position, m",
        (_, l) if l.ends_with("_deg") => "angle, deg",
        (_, l) if l.ends_with("_s") => "time, s",
        _ => return path.to_string(),
    };
    format!("{unit} ({path})")
}
