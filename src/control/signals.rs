//! A controller's own signals: the channels it names once (name and unit) and their values at
//! every step, recorded beside the true state (CSV columns after the fixed ones, `--json`,
//! Rerun plots). The built-in laws name their telemetry (errors, error rates, gains); a peer
//! outside the simulator names up to 16 of its own in its ready frame.

use super::Telemetry;

/// The most channels a run records: a peer's 16 and a board's telemetry beside them.
pub const MAX_SIGNALS: usize = 32;

/// One signal: its name (a CSV column, a plot's path) and unit ("" for none).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Channel {
    /// ASCII letters, digits, `_`, `.`, `-`.
    pub name: String,
    /// Printable ASCII without a comma.
    pub unit: String,
}

impl Channel {
    /// A channel named `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }

    /// Whether it is an attitude angle in rad (plotted beside the true attitude): its name
    /// says angle, alpha, beta or gamma.
    pub fn is_angle(&self) -> bool {
        let n = self.name.to_ascii_lowercase();
        self.unit == "rad"
            && ["angle", "alpha", "beta", "gamma"]
                .iter()
                .any(|a| n.contains(a))
    }
}

/// `named` (name, unit) as channels, checked by the step protocol's rules (a name of ASCII
/// letters, digits, `_`, `.`, `-`, at most 32 bytes, none repeated; a unit of printable ASCII
/// without a comma; at most 16): else which one is refused and why.
pub fn checked(named: &[(String, String)]) -> Result<Vec<Channel>, String> {
    let mut ready = cubli_protocol::message::Ready::default();
    for (k, (name, unit)) in named.iter().enumerate() {
        cubli_protocol::message::Channel::new(name, unit)
            .and_then(|c| ready.name(c))
            .map_err(|why| format!("signal {k} ({name:?}): {why}"))?;
    }
    Ok(named.iter().map(|(n, u)| Channel::new(n, u)).collect())
}

/// The values of a step's channels, in their order (NaN where the step gave none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signals {
    values: [f64; MAX_SIGNALS],
    n: u8,
}

impl Default for Signals {
    fn default() -> Self {
        Self {
            values: [f64::NAN; MAX_SIGNALS],
            n: 0,
        }
    }
}

impl Signals {
    /// Appends `values` (those past [`MAX_SIGNALS`] are dropped).
    pub fn extend(&mut self, values: impl IntoIterator<Item = f64>) {
        for v in values {
            if let Some(slot) = self.values.get_mut(usize::from(self.n)) {
                *slot = v;
                self.n += 1;
            }
        }
    }

    /// The values given, in order.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..usize::from(self.n)]
    }

    /// Value `k`, NaN where the step gave fewer.
    pub fn get(&self, k: usize) -> f64 {
        self.as_slice().get(k).copied().unwrap_or(f64::NAN)
    }
}

/// The axes' names in channel names.
const AXES: [&str; 3] = ["alpha", "beta", "gamma"];

/// The channels of a law's [`Telemetry`]: `error_alpha` .. `error_gamma` (rad),
/// `error_rate_*` (rad/s), then `kp_*`, `ki_*`, `kd_*` per axis.
pub fn telemetry_channels() -> Vec<Channel> {
    let mut out = Vec::with_capacity(15);
    for (what, unit) in [("error", "rad"), ("error_rate", "rad/s")] {
        out.extend(AXES.map(|a| Channel::new(format!("{what}_{a}"), unit)));
    }
    for (gain, unit) in [
        ("kp", "N m/rad"),
        ("ki", "N m/(rad s)"),
        ("kd", "N m s/rad"),
    ] {
        out.extend(AXES.map(|a| Channel::new(format!("{gain}_{a}"), unit)));
    }
    out
}

/// The values of `t` in the order of [`telemetry_channels`] (all NaN for `None`).
pub fn telemetry_values(t: Option<&Telemetry>) -> impl Iterator<Item = f64> {
    let mut v = [f64::NAN; 15];
    if let Some(t) = t {
        v[..3].copy_from_slice(t.error.as_slice());
        v[3..6].copy_from_slice(t.error_rate.as_slice());
        for (g, k) in (0..3).zip([6, 9, 12]) {
            for a in 0..3 {
                v[k + a] = t.gains[a][g];
            }
        }
    }
    v.into_iter()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn the_telemetry_s_values_follow_its_channels() {
        let t = Telemetry {
            error: Vector3::new(1.0, 2.0, 3.0),
            error_rate: Vector3::new(4.0, 5.0, 6.0),
            gains: [[10.0, 11.0, 12.0], [20.0, 21.0, 22.0], [30.0, 31.0, 32.0]],
        };
        let names: Vec<String> = telemetry_channels().into_iter().map(|c| c.name).collect();
        let values: Vec<f64> = telemetry_values(Some(&t)).collect();
        let at = |n: &str| values[names.iter().position(|x| x == n).unwrap()];
        assert_eq!(at("error_gamma"), 3.0);
        assert_eq!(at("error_rate_alpha"), 4.0);
        assert_eq!(at("kp_beta"), 20.0);
        assert_eq!(at("kd_gamma"), 32.0);
        assert_eq!(at("ki_alpha"), 11.0);
        assert!(telemetry_values(None).all(f64::is_nan));
        let mut s = Signals::default();
        s.extend((0..40).map(f64::from));
        assert_eq!(s.as_slice().len(), MAX_SIGNALS);
        assert!(Signals::default().get(3).is_nan());
        assert!(Channel::new("angle_est", "rad").is_angle());
        let named = |n: &[&str]| {
            n.iter()
                .map(|x| (x.to_string(), String::new()))
                .collect::<Vec<_>>()
        };
        assert_eq!(checked(&named(&["a", "b"])).unwrap().len(), 2);
        assert!(
            checked(&named(&["a", "a"]))
                .unwrap_err()
                .contains("repeats channel 0")
        );
        assert!(checked(&named(&["a b"])).unwrap_err().contains("signal 0"));
        assert!(!Channel::new("pwm_alpha", "1").is_angle());
    }
}
