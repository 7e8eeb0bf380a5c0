//! The wheel brakes as a physical law: the torque a friction brake holds while it engages.

use serde::{Deserialize, Serialize};

/// A friction brake on each rotor: it holds the rotor to the cube with up to `torque`, which
/// builds up linearly over `engage_s` after it is engaged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeSpec {
    /// Most torque the brake holds, N m.
    pub torque: f64,
    /// Time from engaging to full torque, s.
    pub engage_s: f64,
}

impl BrakeSpec {
    /// The torque the brake holds `since` seconds after engaging, N m.
    pub fn holding(&self, since: f64) -> f64 {
        if since < 0.0 {
            0.0
        } else if self.engage_s <= 0.0 {
            self.torque
        } else {
            self.torque * (since / self.engage_s).min(1.0)
        }
    }
}
