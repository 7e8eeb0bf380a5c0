//! Sweeps: many trials of a scene over axes of its fields, for each of several controllers,
//! in parallel on one machine or sharded across a batch scheduler's job array. The numbering
//! of trials is [`design`]'s; a sweep is refused, before any trial runs, for anything that
//! would make its trials fail alike or its rows ambiguous (see [`Sweep::load`]).

pub mod design;
pub mod path;
pub mod report;
pub mod rows;
pub mod run;
pub mod spec;
pub mod summary;

use std::path::{Path, PathBuf};

use crate::scene::{self, Scene, SceneError, SceneSpec};
pub use design::{Design, Trial};
pub use spec::{Axis, AxisValue, SweepSpec, Values};

/// Largest |z| of the standard normal draws: Box-Muller from a uniform with 53-bit
/// resolution never exceeds sqrt(-2 ln 2^-53) = 8.57.
const NORMAL_BOUND: f64 = 8.6;

/// A validated sweep.
pub struct Sweep {
    pub spec: SweepSpec,
    /// Where the sweep came from, for messages.
    pub source: String,
    /// The sweep file's stem, for folder names.
    pub name: String,
    /// The base scene (with the sweep's duration and plant).
    pub base: Scene,
    base_json: serde_json::Value,
    base_text: String,
    design: Design,
    /// Identifies the sweep's work (its file and its base scene), so that results of another
    /// sweep are not resumed or merged into it.
    pub hash: u64,
    /// The files the sweep reads.
    pub files: Vec<PathBuf>,
    /// The sweep file's text.
    pub text: String,
}

/// FNV-1a, 64 bits: a stable fingerprint of text (not for security).
pub fn fingerprint(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for b in part.bytes().chain([0xff]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// Whether `v` is a whole number.
fn whole(v: f64) -> bool {
    v.fract() == 0.0
}

impl Sweep {
    /// Reads and validates a sweep file; errors name the file, line and field. Refused up
    /// front: a plant the base scene's support cannot have, two axes (or an axis and the
    /// limit) on one field in any spelling, an axis on `seed` (each trial's seed is the
    /// sweep's), values that can leave the finite range or that the field cannot hold (a
    /// fraction for a whole number, a number for a vector), any probed value that makes the
    /// scene invalid, and a first trial whose rig cannot be built for a controller.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let source = path.display().to_string();
        let text = scene::read_text(path)?;
        let spec: SweepSpec = scene::read_ron(&text, &source)?;
        let invalid = |field: &str, rule: String| SceneError::Invalid {
            source: source.clone(),
            line: scene::locate_field(&text, field),
            field: field.to_string(),
            rule,
        };
        let scene_path = path
            .parent()
            .map(|d| d.join(&spec.scene))
            .unwrap_or_else(|| PathBuf::from(&spec.scene));
        let scene_source = scene_path.display().to_string();
        let base_text = scene::read_text(&scene_path).map_err(|e| match e {
            SceneError::Io { path, source: io } => {
                invalid("scene", format!("cannot read {}: {io}", path.display()))
            }
            other => other,
        })?;
        let design = Design::new(&spec).map_err(|(f, r)| invalid(&f, r))?;
        let mut base_spec: SceneSpec = scene::read_ron(&base_text, &scene_source)?;
        if let Some(d) = spec.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(invalid(
                    "duration",
                    format!("must be a finite number of seconds above 0, got {d}"),
                ));
            }
            base_spec.duration = d;
        }
        if let Some(p) = spec.plant {
            if let Some(why) = scene::unsupported(p, &base_spec.support) {
                return Err(invalid("plant", format!("{why}; the base scene's support")));
            }
            base_spec.plant = p;
        }
        let mut base =
            scene::from_spec(base_spec, &base_text, &scene_source).map_err(|e| match e {
                SceneError::Invalid { field, rule, .. } if field == "duration" => {
                    invalid("duration", rule)
                }
                other => other,
            })?;
        base.files.insert(0, scene_path.clone());
        let base_json = serde_json::to_value(&base.spec)
            .map_err(|e| invalid("scene", format!("cannot be swept: {e}")))?;
        // Setting `field_path` to `v` must give a valid scene (else the error is on `field`).
        let probe = |field_path: &str, v: &AxisValue, field: &str| {
            let mut json = base_json.clone();
            path::set(&mut json, field_path, v).map_err(|e| invalid(field, e))?;
            let trial: SceneSpec = serde_json::from_value(json)
                .map_err(|e| invalid(field, format!("value {v}: {e}")))?;
            scene::from_spec(trial, &base_text, &base.source)
                .map(|_| ())
                .map_err(|e| invalid(field, format!("value {v} makes the scene invalid: {e}")))
        };
        let mut seen: Vec<(String, String)> = Vec::new();
        let mut claim = |field: String, raw: &str| -> Result<(), SceneError> {
            let norm = path::normalise(raw).map_err(|e| invalid(&field, e))?;
            if norm == "seed" {
                return Err(invalid(
                    &field,
                    "is each trial's own seed, drawn from the sweep's `seed`; for replicates \
                     set `samples`"
                        .into(),
                ));
            }
            if let Some((other, _)) = seen.iter().find(|(_, n)| path::overlap(n, &norm)) {
                return Err(invalid(
                    &field,
                    format!("`{raw}` sets the same field as {other}; sweep each field once"),
                ));
            }
            seen.push((field, norm));
            Ok(())
        };
        for (k, axis) in spec.axes.iter().enumerate() {
            claim(format!("axes[{k}].path"), &axis.path)?;
        }
        if let Some(limit) = &spec.limit {
            claim("limit.path".into(), &limit.path)?;
        }
        for (k, axis) in spec.axes.iter().enumerate() {
            let field = format!("axes[{k}].values");
            let kind = path::kind(&base_json, &axis.path)
                .map_err(|e| invalid(&format!("axes[{k}].path"), e))?;
            for v in check_values(&axis.values, kind).map_err(|rule| invalid(&field, rule))? {
                probe(&axis.path, &v, &field)?;
            }
        }
        if let Some(limit) = &spec.limit {
            let field = |f: &str| format!("limit.{f}");
            for (name, v) in [
                ("low", limit.low),
                ("high", limit.high),
                ("tolerance", limit.tolerance),
            ] {
                if !v.is_finite() {
                    return Err(invalid(&field(name), format!("must be finite, got {v}")));
                }
            }
            if limit.low >= limit.high {
                return Err(invalid(
                    &field("high"),
                    format!("must be above low ({}), got {}", limit.low, limit.high),
                ));
            }
            if !(limit.high - limit.low).is_finite() {
                return Err(invalid(
                    &field("high"),
                    "is so far from low that their distance is not a finite number".into(),
                ));
            }
            let spacing = limit.low.abs().max(limit.high.abs()) * f64::EPSILON;
            if limit.tolerance <= 0.0 || limit.tolerance < 4.0 * spacing {
                return Err(invalid(
                    &field("tolerance"),
                    format!(
                        "must be positive and above the spacing of numbers near the limit \
                         ({:e}), got {}",
                        4.0 * spacing,
                        limit.tolerance
                    ),
                ));
            }
            let kind =
                path::kind(&base_json, &limit.path).map_err(|e| invalid(&field("path"), e))?;
            if kind != FieldKind::Real && kind != FieldKind::Unset {
                return Err(invalid(
                    &field("path"),
                    format!(
                        "a limit search needs a real number, and `{}` is not one",
                        limit.path
                    ),
                ));
            }
            for v in [limit.low, limit.high] {
                probe(&limit.path, &AxisValue::Number(v), &field("path"))?;
            }
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        let mut files = vec![path.to_path_buf()];
        files.extend(base.files.iter().cloned());
        let sweep = Self {
            hash: fingerprint(&[&text, &base_text]),
            spec,
            source: source.clone(),
            name,
            base,
            base_json,
            base_text,
            design,
            files,
            text: text.clone(),
        };
        // What the scene refuses when its rig is built, the sweep refuses before any trial.
        let first = sweep.trial(0);
        let scene = sweep
            .scene_with(&first, sweep.spec.limit.as_ref().map(|l| l.low))
            .map_err(|e| invalid("axes", format!("the first trial's scene: {e}")))?;
        for (k, c) in sweep.spec.controllers.iter().enumerate() {
            let request = crate::experiment::rig::RigRequest {
                plant: sweep.spec.plant,
                controller: Some(scene.controller_spec(Some(*c))),
                ..Default::default()
            };
            if let Err(e) = crate::experiment::rig::build(&scene, &request) {
                return Err(invalid(
                    &format!("controllers[{k}]"),
                    format!("the first trial cannot be built for {}: {e}", c.name()),
                ));
            }
        }
        Ok(sweep)
    }

    /// How trials are numbered.
    pub fn design(&self) -> &Design {
        &self.design
    }

    /// The paths of the grid axes.
    pub fn grid_axes(&self) -> Vec<String> {
        grid_axes(&self.spec)
    }

    /// Grid cells (1 without grid axes).
    pub fn cells(&self) -> u64 {
        self.design.cells()
    }

    /// Trials per cell and controller.
    pub fn samples(&self) -> u64 {
        self.design.samples()
    }

    /// Number of trials.
    pub fn trials(&self) -> u64 {
        self.design.trials()
    }

    /// Trial number `index`.
    pub fn trial(&self, index: u64) -> Trial {
        self.design.trial(index)
    }

    /// An upper bound on the time one trial takes, s (a limit search counted with every run
    /// it may take): each axis in turn is set to whichever of its extreme values (a range's
    /// ends, a list's values, a draw's reach) costs most with the others so far, so an axis on
    /// `dt`, `duration` or `substeps` is costed by its own values.
    pub fn trial_seconds(&self) -> f64 {
        use crate::experiment::budget::Work;
        let plant = self.base.spec.plant;
        let cost = |trial: &Trial| -> Option<f64> {
            let scene = self
                .scene_with(trial, self.spec.limit.as_ref().map(|l| l.high))
                .ok()?;
            self.spec
                .controllers
                .iter()
                .map(|k| Work::runs(&scene, plant, &scene.controller_spec(Some(*k)), 1).seconds())
                .reduce(f64::max)
        };
        let mut trial = self.trial(0);
        let mut worst = cost(&trial).unwrap_or(0.0);
        for (k, axis) in self.spec.axes.iter().enumerate() {
            let candidates: Vec<AxisValue> = match &axis.values {
                Values::Range { count, .. } => [0, count - 1]
                    .iter()
                    .filter_map(|i| axis.values.grid_value(*i))
                    .collect(),
                Values::List(v) if v.len() <= 64 => v.clone(),
                Values::List(v) => {
                    let numbers: Vec<f64> = v.iter().filter_map(AxisValue::number).collect();
                    let lo = numbers.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = numbers.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    vec![AxisValue::Number(lo), AxisValue::Number(hi)]
                }
                Values::Uniform { min, max } => {
                    vec![AxisValue::Number(*min), AxisValue::Number(*max)]
                }
                Values::Normal { mean, sd } => vec![
                    AxisValue::Number(mean - NORMAL_BOUND * sd),
                    AxisValue::Number(mean + NORMAL_BOUND * sd),
                ],
            };
            for v in candidates {
                let mut t = trial.clone();
                t.values[k] = v;
                if let Some(c) = cost(&t)
                    && c > worst
                {
                    worst = c;
                    trial = t;
                }
            }
        }
        match &self.spec.limit {
            Some(l) => worst * run::search_runs(l) as f64,
            None => worst,
        }
    }

    /// The scene of a trial, or why its values make no valid scene.
    pub fn scene(&self, trial: &Trial) -> Result<Scene, String> {
        self.scene_with(trial, None)
    }

    /// The scene of a trial with the limit's path set to `limit` (if any).
    pub fn scene_with(&self, trial: &Trial, limit: Option<f64>) -> Result<Scene, String> {
        let mut json = self.base_json.clone();
        for (axis, v) in self.spec.axes.iter().zip(&trial.values) {
            path::set(&mut json, &axis.path, v)?;
        }
        if let (Some(l), Some(v)) = (&self.spec.limit, limit) {
            path::set(&mut json, &l.path, &AxisValue::Number(v))?;
        }
        let mut spec: SceneSpec = serde_json::from_value(json).map_err(|e| e.to_string())?;
        spec.seed = trial.seed;
        scene::from_spec(spec, &self.base_text, &self.base.source).map_err(|e| e.to_string())
    }
}

/// The paths of the grid axes of `spec`.
pub fn grid_axes(spec: &SweepSpec) -> Vec<String> {
    spec.axes
        .iter()
        .filter(|a| a.values.grid_len().is_some())
        .map(|a| a.path.clone())
        .collect()
}

use path::FieldKind;

/// Checks an axis's values against the field they go to and returns the ones to probe on
/// the scene: every listed value, a range's ends and a few points between them, a uniform
/// axis's bounds and a normal axis's mean.
fn check_values(values: &Values, kind: FieldKind) -> Result<Vec<AxisValue>, String> {
    let finite = |v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(format!("must be finite, got {v}"))
        }
    };
    let number_field = |what: &str| match kind {
        FieldKind::Vector(n) => Err(format!(
            "go to a vector of {n}; {what} gives numbers: list vectors, or sweep one part \
             with `.k`"
        )),
        _ => Ok(()),
    };
    let integer = kind == FieldKind::Integer;
    let n = |v: f64| AxisValue::Number(v);
    match values {
        Values::Range { from, to, count } => {
            number_field("a range")?;
            finite(*from)?;
            finite(*to)?;
            if *count == 0 {
                return Err("an empty range (count 0)".into());
            }
            if !(to - from).is_finite() {
                return Err(format!(
                    "a range from {from} to {to} spans more than a finite number"
                ));
            }
            if integer
                && !(whole(*from)
                    && whole(*to)
                    && (*count == 1 || whole((to - from) / (*count - 1) as f64)))
            {
                return Err(format!(
                    "the field takes whole numbers, and a range from {from} to {to} in {count} \
                     values has fractions"
                ));
            }
            let probes = (*count).min(9);
            let mut out: Vec<AxisValue> = (0..probes)
                .filter_map(|k| {
                    let at = if probes == 1 {
                        0
                    } else {
                        k * (*count - 1) / (probes - 1)
                    };
                    values.grid_value(at)
                })
                .collect();
            out.dedup();
            Ok(out)
        }
        Values::List(v) => {
            if v.is_empty() {
                return Err("an empty list".into());
            }
            for x in v {
                if !x.is_finite() {
                    return Err(format!("must be finite, got {x}"));
                }
                match (x, kind) {
                    (AxisValue::Number(x), FieldKind::Integer) if !whole(*x) => {
                        return Err(format!("the field takes whole numbers, got {x}"));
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
                    _ => {}
                }
            }
            Ok(v.clone())
        }
        Values::Uniform { min, max } => {
            number_field("a uniform draw")?;
            if integer {
                return Err(
                    "the field takes whole numbers; a uniform draw gives fractions \
                            (use a List or a Range of whole numbers)"
                        .into(),
                );
            }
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
            Ok(vec![n(*min), n(*max)])
        }
        Values::Normal { mean, sd } => {
            number_field("a normal draw")?;
            if integer {
                return Err(
                    "the field takes whole numbers; a normal draw gives fractions \
                            (use a List or a Range of whole numbers)"
                        .into(),
                );
            }
            finite(*mean)?;
            finite(*sd)?;
            if *sd < 0.0 {
                return Err(format!("a negative sd, got {sd}"));
            }
            let reach = sd * NORMAL_BOUND;
            if !(mean.abs() + reach).is_finite() {
                return Err(format!(
                    "draws reach {NORMAL_BOUND} sd from the mean, and mean {mean} with sd {sd} \
                     leaves the finite numbers"
                ));
            }
            Ok(vec![n(*mean)])
        }
    }
}
