//! Sweeps: many trials of a scene over axes of its fields, for each of several controllers,
//! in parallel on one machine or sharded across a batch scheduler's job array.
//!
//! Trials are numbered: trial = case x controllers + controller, case = cell x samples +
//! sample, cells in row-major order of the grid axes (the first axis slowest). Each case's
//! random draws and its scene seed come from the sweep seed and the case number alone, so the
//! controllers of a case meet the same cube, and results do not depend on `--jobs` or on the
//! sharding.

pub mod path;
pub mod report;
pub mod run;
pub mod spec;
pub mod summary;

use std::path::{Path, PathBuf};

use crate::control::ControllerKind;
use crate::scene::{self, Scene, SceneError, SceneSpec};
use crate::sim::random::Stream;
pub use spec::{Axis, SweepSpec, Values};

/// A validated sweep.
pub struct Sweep {
    pub spec: SweepSpec,
    /// Where the sweep came from, for messages.
    pub source: String,
    /// The sweep file's stem, for folder names.
    pub name: String,
    /// The base scene (with the sweep's duration).
    pub base: Scene,
    base_json: serde_json::Value,
    base_text: String,
    /// Grid values per axis (`None` for a random axis), in axis order.
    grid: Vec<Option<Vec<f64>>>,
    /// Identifies the sweep's work (its file and its base scene), so that results of another
    /// sweep are not resumed or merged into it.
    pub hash: u64,
    /// The files the sweep reads.
    pub files: Vec<PathBuf>,
    /// The sweep file's text.
    pub text: String,
}

/// One trial's place in the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub index: u64,
    pub case: u64,
    pub sample: u64,
    pub controller: ControllerKind,
    /// The value of each axis, in axis order.
    pub values: Vec<f64>,
    /// The scene seed of the trial (noise and random disturbances).
    pub seed: u64,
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

impl Sweep {
    /// Reads and validates a sweep file; errors name the file, line and field.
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
        let base_text = scene::read_text(&scene_path).map_err(|e| match e {
            SceneError::Io { path, source: io } => {
                invalid("scene", format!("cannot read {}: {io}", path.display()))
            }
            other => other,
        })?;
        let base = scene::load_with_duration(Some(&scene_path), spec.duration)?;
        if spec.controllers.is_empty() {
            return Err(invalid("controllers", "names no controller".into()));
        }
        if spec.samples == 0 {
            return Err(invalid("samples", "must be at least 1".into()));
        }
        let base_json = serde_json::to_value(&base.spec)
            .map_err(|e| invalid("scene", format!("cannot be swept: {e}")))?;
        // Setting `field_path` to `v` must name a field the scene has (else the error is on
        // `path_field`) and give a valid scene (else on `value_field`).
        let probe = |field_path: &str, v: f64, path_field: &str, value_field: &str| {
            let mut json = base_json.clone();
            path::set(&mut json, field_path, v).map_err(|e| invalid(path_field, e))?;
            let trial: SceneSpec = serde_json::from_value(json)
                .map_err(|e| invalid(path_field, format!("value {v}: {e}")))?;
            scene::from_spec(trial, &base_text, &base.source)
                .map(|_| ())
                .map_err(|e| {
                    invalid(
                        value_field,
                        format!("value {v} makes the scene invalid: {e}"),
                    )
                })
        };
        let mut grid = Vec::new();
        for (k, axis) in spec.axes.iter().enumerate() {
            let field = |f: &str| format!("axes[{k}].{f}");
            let finite = |name: &str, v: f64| {
                if v.is_finite() {
                    Ok(())
                } else {
                    Err(invalid(&field(name), format!("must be finite, got {v}")))
                }
            };
            let values = match &axis.values {
                Values::Range { from, to, count } => {
                    finite("values", *from)?;
                    finite("values", *to)?;
                    if *count == 0 {
                        return Err(invalid(&field("values"), "an empty range (count 0)".into()));
                    }
                    axis.values.grid().unwrap_or_default()
                }
                Values::List(v) => {
                    if v.is_empty() {
                        return Err(invalid(&field("values"), "an empty list".into()));
                    }
                    for x in v {
                        finite("values", *x)?;
                    }
                    v.clone()
                }
                Values::Uniform { min, max } => {
                    finite("values", *min)?;
                    finite("values", *max)?;
                    if min > max {
                        return Err(invalid(
                            &field("values"),
                            format!("needs min <= max, got ({min}, {max})"),
                        ));
                    }
                    vec![*min, *max]
                }
                Values::Normal { mean, sd } => {
                    finite("values", *mean)?;
                    finite("values", *sd)?;
                    if *sd < 0.0 {
                        return Err(invalid(
                            &field("values"),
                            format!("a negative sd, got {sd}"),
                        ));
                    }
                    vec![*mean]
                }
            };
            // Every value must set a field the scene has, and give a valid scene.
            for v in values {
                probe(&axis.path, v, &field("path"), &field("values"))?;
            }
            grid.push(axis.values.grid());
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
            if limit.tolerance <= 0.0 {
                return Err(invalid(&field("tolerance"), "must be positive".into()));
            }
            if spec.axes.iter().any(|a| a.path == limit.path) {
                return Err(invalid(&field("path"), "is also an axis".into()));
            }
            for v in [limit.low, limit.high] {
                probe(&limit.path, v, &field("path"), &field("path"))?;
            }
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        let mut files = vec![path.to_path_buf()];
        files.extend(base.files.iter().cloned());
        Ok(Self {
            hash: fingerprint(&[&text, &base_text]),
            spec,
            source,
            name,
            base,
            base_json,
            base_text,
            grid,
            files,
            text,
        })
    }

    /// The paths of the grid axes.
    pub fn grid_axes(&self) -> Vec<String> {
        self.spec
            .axes
            .iter()
            .zip(&self.grid)
            .filter(|(_, g)| g.is_some())
            .map(|(a, _)| a.path.clone())
            .collect()
    }

    /// Grid cells (1 without grid axes).
    pub fn cells(&self) -> u64 {
        self.grid.iter().flatten().map(|v| v.len() as u64).product()
    }

    /// Draws per cell: the samples if any axis is random, else 1.
    pub fn samples(&self) -> u64 {
        if self.grid.iter().any(Option::is_none) {
            self.spec.samples as u64
        } else {
            1
        }
    }

    /// Number of trials.
    pub fn trials(&self) -> u64 {
        self.cells() * self.samples() * self.spec.controllers.len() as u64
    }

    /// Trial number `index`.
    pub fn trial(&self, index: u64) -> Trial {
        let nc = self.spec.controllers.len() as u64;
        let (case, c) = (index / nc, index % nc);
        let samples = self.samples();
        let (mut cell, sample) = (case / samples, case % samples);
        let mut values = vec![0.0; self.grid.len()];
        // Row-major: the last grid axis varies fastest.
        for (k, g) in self.grid.iter().enumerate().rev() {
            if let Some(g) = g {
                let n = g.len() as u64;
                values[k] = g[(cell % n) as usize];
                cell /= n;
            }
        }
        let mut draws = Stream::new(self.spec.seed, 2 * case);
        for (k, axis) in self.spec.axes.iter().enumerate() {
            match axis.values {
                Values::Uniform { min, max } => values[k] = draws.between(min, max),
                Values::Normal { mean, sd } => values[k] = mean + sd * draws.normal(),
                _ => {}
            }
        }
        Trial {
            index,
            case,
            sample,
            controller: self.spec.controllers[c as usize],
            values,
            seed: Stream::new(self.spec.seed, 2 * case + 1).next_u64(),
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
            path::set(&mut json, &axis.path, *v)?;
        }
        if let (Some(l), Some(v)) = (&self.spec.limit, limit) {
            path::set(&mut json, &l.path, v)?;
        }
        let mut spec: SceneSpec = serde_json::from_value(json).map_err(|e| e.to_string())?;
        spec.seed = trial.seed;
        scene::from_spec(spec, &self.base_text, &self.base.source).map_err(|e| e.to_string())
    }
}
