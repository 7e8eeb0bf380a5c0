//! What a sweep is refused for before its first trial: its paths (normalised, each field swept
//! once, never the seed), its values (finite, of the field's kind, valid in the scene where
//! probed) and its limit search (finite bounds, a tolerance above the spacing of numbers).

use super::path::{self, FieldKind};
use super::spec::{AxisValue, LimitSpec, SweepSpec, Values};
use crate::scene::{self, Scene, SceneError, SceneSpec};

/// Largest |z| of the standard normal draws: Box-Muller from a uniform with 53-bit
/// resolution never exceeds sqrt(-2 ln 2^-53) = 8.57.
pub(super) const NORMAL_BOUND: f64 = 8.6;

/// The sweep file and its base scene, for checking a sweep against them.
pub(super) struct Checker<'a> {
    pub source: &'a str,
    pub text: &'a str,
    pub base: &'a Scene,
    pub base_json: &'a serde_json::Value,
    pub base_text: &'a str,
}

impl Checker<'_> {
    /// An error on `field` of the sweep file, with its line.
    fn invalid(&self, field: &str, rule: String) -> SceneError {
        SceneError::Invalid {
            source: self.source.to_string(),
            line: scene::locate_field(self.text, field),
            field: field.to_string(),
            rule,
        }
    }

    /// Setting `field_path` to `v` must give a valid scene (else the error is on `field`).
    fn probe(&self, field_path: &str, v: &AxisValue, field: &str) -> Result<(), SceneError> {
        let mut json = self.base_json.clone();
        path::set(&mut json, field_path, v).map_err(|e| self.invalid(field, e))?;
        let trial: SceneSpec = serde_json::from_value(json)
            .map_err(|e| self.invalid(field, format!("value {v}: {e}")))?;
        scene::from_spec(trial, self.base_text, self.base.source())
            .map(|_| ())
            .map_err(|e| self.invalid(field, format!("value {v} makes the scene invalid: {e}")))
    }

    /// Each field is swept once, in any spelling, and never the seed.
    pub fn paths(&self, spec: &SweepSpec) -> Result<(), SceneError> {
        let mut seen: Vec<(String, String)> = Vec::new();
        let paths = spec
            .axes
            .iter()
            .enumerate()
            .map(|(k, a)| (format!("axes[{k}].path"), a.path.as_str()))
            .chain(
                spec.limit
                    .iter()
                    .map(|l| ("limit.path".to_string(), l.path.as_str())),
            );
        for (field, raw) in paths {
            let norm = path::normalise(raw).map_err(|e| self.invalid(&field, e))?;
            if norm == "seed" {
                return Err(self.invalid(
                    &field,
                    "is each trial's own seed, drawn from the sweep's `seed`; for replicates \
                     set `samples`"
                        .into(),
                ));
            }
            if let Some((other, _)) = seen.iter().find(|(_, n)| path::overlap(n, &norm)) {
                return Err(self.invalid(
                    &field,
                    format!("`{raw}` sets the same field as {other}; sweep each field once"),
                ));
            }
            seen.push((field, norm));
        }
        Ok(())
    }

    /// Every axis's values suit its field, and the probed ones give valid scenes.
    pub fn axes(&self, spec: &SweepSpec) -> Result<(), SceneError> {
        for (k, axis) in spec.axes.iter().enumerate() {
            let field = format!("axes[{k}].values");
            let kind = path::kind(self.base_json, &axis.path)
                .map_err(|e| self.invalid(&format!("axes[{k}].path"), e))?;
            let probes = check_values(&axis.values, kind).map_err(|r| self.invalid(&field, r))?;
            for v in probes {
                self.probe(&axis.path, &v, &field)?;
            }
        }
        Ok(())
    }

    /// A limit search has finite bounds in order, a tolerance it can reach, a real field, and
    /// valid scenes at both bounds.
    pub fn limit(&self, limit: &LimitSpec) -> Result<(), SceneError> {
        let field = |f: &str| format!("limit.{f}");
        for (name, v) in [
            ("low", limit.low),
            ("high", limit.high),
            ("tolerance", limit.tolerance),
        ] {
            if !v.is_finite() {
                return Err(self.invalid(&field(name), format!("must be finite, got {v}")));
            }
        }
        if limit.low >= limit.high {
            return Err(self.invalid(
                &field("high"),
                format!(
                    "must be above low ({}), got {}",
                    crate::format::written(limit.low),
                    crate::format::written(limit.high)
                ),
            ));
        }
        if !(limit.high - limit.low).is_finite() {
            return Err(self.invalid(
                &field("high"),
                "is so far from low that their distance is not a finite number".into(),
            ));
        }
        let spacing = limit.low.abs().max(limit.high.abs()) * f64::EPSILON;
        if limit.tolerance <= 0.0 || limit.tolerance < 4.0 * spacing {
            return Err(self.invalid(
                &field("tolerance"),
                format!(
                    "must be positive and above the spacing of numbers near the limit \
                     ({:e}), got {}",
                    4.0 * spacing,
                    crate::format::written(limit.tolerance)
                ),
            ));
        }
        let kind =
            path::kind(self.base_json, &limit.path).map_err(|e| self.invalid(&field("path"), e))?;
        if kind != FieldKind::Real && kind != FieldKind::Unset {
            return Err(self.invalid(
                &field("path"),
                format!(
                    "a limit search needs a real number, and `{}` is not one",
                    limit.path
                ),
            ));
        }
        for v in [limit.low, limit.high] {
            self.probe(&limit.path, &AxisValue::Number(v), &field("path"))?;
        }
        Ok(())
    }
}

/// Whether `v` is a whole number.
fn whole(v: f64) -> bool {
    v.fract() == 0.0
}

fn finite(v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("must be finite, got {v}"))
    }
}

/// Numbers cannot go to a vector field.
fn numbers_fit(kind: FieldKind, what: &str) -> Result<(), String> {
    match kind {
        FieldKind::Vector(n) => Err(format!(
            "go to a vector of {n}; {what} gives numbers: list vectors, or sweep one part \
             with `.k`"
        )),
        _ => Ok(()),
    }
}

/// Checks an axis's values against the field they go to and returns the ones to probe on
/// the scene: every listed value, a range's ends and a few points between them, a uniform
/// axis's bounds and a normal axis's mean.
fn check_values(values: &Values, kind: FieldKind) -> Result<Vec<AxisValue>, String> {
    match values {
        Values::Range { from, to, count } => check_range(values, *from, *to, *count, kind),
        Values::List(v) => check_list(v, kind),
        Values::Uniform { min, max } => {
            check_draw(kind, "a uniform draw")?;
            finite(*min)?;
            finite(*max)?;
            if min > max {
                return Err(format!("needs min <= max, got ({min}, {max})"));
            }
            if !(max - min).is_finite() {
                return Err(format!(
                    "draws between {min} and {max} leave the finite numbers"
                ));
            }
            Ok(vec![AxisValue::Number(*min), AxisValue::Number(*max)])
        }
        Values::Normal { mean, sd } => {
            check_draw(kind, "a normal draw")?;
            finite(*mean)?;
            finite(*sd)?;
            if *sd < 0.0 {
                return Err(format!(
                    "a negative sd, got {}",
                    crate::format::written(*sd)
                ));
            }
            if !(mean.abs() + sd * NORMAL_BOUND).is_finite() {
                return Err(format!(
                    "draws reach {NORMAL_BOUND} sd from the mean, and mean {mean} with sd {sd} \
                     leaves the finite numbers"
                ));
            }
            Ok(vec![AxisValue::Number(*mean)])
        }
    }
}

/// A random draw needs a real field.
fn check_draw(kind: FieldKind, what: &str) -> Result<(), String> {
    numbers_fit(kind, what)?;
    if kind == FieldKind::Integer {
        return Err(format!(
            "the field takes whole numbers; {what} gives fractions (use a List or a Range of \
             whole numbers)"
        ));
    }
    Ok(())
}

fn check_range(
    values: &Values,
    from: f64,
    to: f64,
    count: u64,
    kind: FieldKind,
) -> Result<Vec<AxisValue>, String> {
    numbers_fit(kind, "a range")?;
    finite(from)?;
    finite(to)?;
    if count == 0 {
        return Err("an empty range (count 0)".into());
    }
    if !(to - from).is_finite() {
        return Err(format!(
            "a range from {from} to {to} spans more than a finite number"
        ));
    }
    if kind == FieldKind::Integer
        && !(whole(from) && whole(to) && (count == 1 || whole((to - from) / (count - 1) as f64)))
    {
        return Err(format!(
            "the field takes whole numbers, and a range from {from} to {to} in {count} values \
             has fractions"
        ));
    }
    let probes = count.min(9);
    let mut out: Vec<AxisValue> = (0..probes)
        .filter_map(|k| {
            let at = if probes == 1 {
                0
            } else {
                k * (count - 1) / (probes - 1)
            };
            values.grid_value(at)
        })
        .collect();
    out.dedup();
    Ok(out)
}

fn check_list(v: &[AxisValue], kind: FieldKind) -> Result<Vec<AxisValue>, String> {
    if v.is_empty() {
        return Err("an empty list".into());
    }
    for x in v {
        if !x.is_finite() {
            return Err(format!("must be finite, got {x}"));
        }
        match (x, kind) {
            (AxisValue::Number(x), FieldKind::Integer) if !whole(*x) => {
                return Err(format!(
                    "the field takes whole numbers, got {}",
                    crate::format::written(*x)
                ));
            }
            (AxisValue::Number(_), FieldKind::Vector(n)) => {
                return Err(format!(
                    "go to a vector of {n}, got a number; list vectors such as ({})",
                    vec!["0.0"; n].join(", ")
                ));
            }
            (AxisValue::Vector(_), FieldKind::Integer | FieldKind::Real) => {
                return Err(format!("go to a number, got the vector {x}"));
            }
            (AxisValue::Vector(x), FieldKind::Vector(n)) if x.len() != n => {
                return Err(format!("go to a vector of {n}, got one of {}", x.len()));
            }
            (AxisValue::Name(x), FieldKind::Integer | FieldKind::Real | FieldKind::Vector(_)) => {
                return Err(format!("go to a number or a vector, got the name {x}"));
            }
            _ => {}
        }
    }
    Ok(v.to_vec())
}
