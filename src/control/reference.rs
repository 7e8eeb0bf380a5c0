//! Attitude references: what alpha, beta and gamma should be at each time.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::frames;

/// A reference signal for one attitude angle, in degrees as written in scenes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Signal {
    /// A constant angle, deg.
    Constant(f64),
    /// offset + amplitude sin(2 pi t / period), deg and s.
    Sine {
        /// Half the swing, deg.
        amplitude_deg: f64,
        /// s
        period: f64,
        #[serde(default)]
        /// Centre of the swing, deg.
        offset_deg: f64,
    },
    /// From one angle to another along a minimum-jerk profile (`cubli_control::turn`), at
    /// rest at both ends; deg and s.
    Smooth {
        /// The angle before `start_s`, deg.
        from_deg: f64,
        /// The angle from `start_s + duration_s` on, deg.
        to_deg: f64,
        /// When it starts, s.
        start_s: f64,
        /// How long it takes, s.
        duration_s: f64,
    },
    /// offset + amplitude while sin(2 pi t / period) >= 0, else offset - amplitude; deg and s.
    Square {
        /// Half the swing, deg.
        amplitude_deg: f64,
        /// s
        period: f64,
        #[serde(default)]
        /// Centre of the swing, deg.
        offset_deg: f64,
    },
}

impl Default for Signal {
    fn default() -> Self {
        Signal::Constant(0.0)
    }
}

impl Signal {
    /// Value at time `t`, rad.
    pub fn at(&self, t: f64) -> f64 {
        let deg = match *self {
            Signal::Constant(v) => v,
            Signal::Sine {
                amplitude_deg,
                period,
                offset_deg,
            } => offset_deg + amplitude_deg * (std::f64::consts::TAU * t / period).sin(),
            Signal::Smooth {
                from_deg,
                to_deg,
                start_s,
                duration_s,
            } => cubli_control::turn::Heading::new(from_deg, to_deg, start_s, duration_s).at(t),
            Signal::Square {
                amplitude_deg,
                period,
                offset_deg,
            } => {
                let phase = (t / period).rem_euclid(1.0);
                offset_deg
                    + if phase < 0.5 {
                        amplitude_deg
                    } else {
                        -amplitude_deg
                    }
            }
        };
        frames::to_rad(deg)
    }

    /// True when the signal does not change with time (step-response metrics apply).
    pub fn is_constant(&self) -> bool {
        matches!(self, Signal::Constant(_))
    }

    /// Every number of the signal with its name, for validation.
    pub fn numbers(&self) -> Vec<(&'static str, f64)> {
        match *self {
            Signal::Constant(v) => vec![("Constant", v)],
            Signal::Sine {
                amplitude_deg,
                period,
                offset_deg,
            }
            | Signal::Square {
                amplitude_deg,
                period,
                offset_deg,
            } => vec![
                ("amplitude_deg", amplitude_deg),
                ("period", period),
                ("offset_deg", offset_deg),
            ],
            Signal::Smooth {
                from_deg,
                to_deg,
                start_s,
                duration_s,
            } => vec![
                ("from_deg", from_deg),
                ("to_deg", to_deg),
                ("start_s", start_s),
                ("duration_s", duration_s),
            ],
        }
    }

    /// The period, s, for periodic signals.
    pub fn period(&self) -> Option<f64> {
        match *self {
            Signal::Constant(_) | Signal::Smooth { .. } => None,
            Signal::Sine { period, .. } | Signal::Square { period, .. } => Some(period),
        }
    }
}

/// References for (alpha, beta, gamma). Upright (all zero) by default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Reference {
    /// Reference for the first attitude angle.
    pub alpha: Signal,
    /// Reference for the second attitude angle.
    pub beta: Signal,
    /// Reference for the third attitude angle.
    pub gamma: Signal,
}

impl Reference {
    /// The reference angles at time `t`, rad.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        Vector3::new(self.alpha.at(t), self.beta.at(t), self.gamma.at(t))
    }

    /// The three signals with their axis names.
    pub fn signals(&self) -> [(&'static str, &Signal); 3] {
        [
            ("alpha", &self.alpha),
            ("beta", &self.beta),
            ("gamma", &self.gamma),
        ]
    }

    /// True when all three references are constant.
    pub fn is_constant(&self) -> bool {
        self.signals().iter().all(|(_, s)| s.is_constant())
    }
}

/// Wraps an angle difference to [-pi, pi), rad, so that yaw errors take the short way round.
pub fn wrap_angle(x: f64) -> f64 {
    (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}
