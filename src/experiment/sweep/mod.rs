//! Sweeps: many trials of a scene over axes of its fields, for each of several controllers,
//! in parallel on one machine or sharded across a batch scheduler's job array. The numbering
//! of trials is [`Design`]'s; a sweep is refused, before any trial runs, for anything that
//! would make its trials fail alike or its rows ambiguous (see [`Sweep::load`]).

mod check;
pub(crate) mod design;
pub(crate) mod folder;
pub(crate) mod merge;
pub mod optimised;
pub mod path;
pub(crate) mod report;
pub(crate) mod rows;
pub(crate) mod run;
pub(crate) mod spec;
pub(crate) mod summary;
pub(crate) mod trial;

use std::path::{Path, PathBuf};

use crate::scene::{self, Scene, SceneError, SceneSpec};
use check::{Checker, NORMAL_BOUND};
pub use design::Shard;
pub use design::{Design, Trial};
pub use folder::{Manifest, TaskTiming, Timing, outputs};
pub use merge::merge;
pub use report::summarise;
pub use run::{Ran, SweepOptions, run};
pub use spec::{Axis, AxisValue, SweepSpec, Values};
pub use trial::{LimitOutcome, TrialOutcome, rerun_trial, run_search, run_trial, search_runs};

/// A validated sweep.
pub struct Sweep {
    /// The sweep as written.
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
    /// The controller outside the simulator every trial runs with (`None`: the simulator's).
    pub remote: Option<crate::link::Remote>,
    /// The optimised limits the sweep's `reference` names, per direction.
    pub reference: Option<folder::Reference>,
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

/// The trials of `spec` (numbered as `design`) with every controller outside the simulator
/// where `remote` says, as [`Sweep::on`] runs them and a merge reads their rows back.
pub(super) fn design_on(
    spec: &mut SweepSpec,
    mut design: Design,
    remote: &crate::link::Remote,
) -> Design {
    if matches!(remote, crate::link::Remote::Process(..)) {
        spec.controllers.truncate(1);
        if let Ok(d) = Design::new(spec) {
            design = d;
        }
    }
    let label = remote.clone();
    design.labelled(move |k| label.label(k))
}

impl Sweep {
    /// The sweep with every trial's controller outside the simulator where `remote` says; its
    /// results are another sweep's (the hash changes), so they are never resumed into or
    /// merged with the simulator's. A board runs each controller it is configured with; a
    /// process runs a law of its own whatever the configuration names, so each case runs it
    /// once (as the first of the sweep's controllers, whose settings it is sent), not once per
    /// controller under names it does not compute.
    pub fn on(mut self, remote: Option<crate::link::Remote>) -> Self {
        if let Some(r) = &remote {
            self.hash = fingerprint(&[&self.hash.to_string(), &r.describe()]);
            self.design = design_on(&mut self.spec, self.design, r);
        }
        self.remote = remote;
        self
    }

    /// The sweep on its base scene changed by `change` (the command line's `--set`), which
    /// `label` describes: its results are another sweep's (the hash changes), so a sweep
    /// resumed with other fields set is refused.
    pub fn rebased(
        mut self,
        change: impl FnOnce(Scene) -> Result<Scene, SceneError>,
        label: &str,
    ) -> Result<Self, SceneError> {
        if label.is_empty() {
            return Ok(self);
        }
        self.base = change(self.base)?;
        self.base_json = path::scene_json(&self.base.spec)
            .map_err(|e| self.base.error_at("", format!("cannot be swept: {e}")))?;
        self.hash = fingerprint(&[&self.hash.to_string(), label]);
        Ok(self)
    }

    /// The error of `field` of the sweep file breaking `rule`, at its line.
    pub fn error_at(&self, field: &str, rule: &str) -> SceneError {
        SceneError::Invalid {
            source: self.source.clone(),
            line: scene::locate_field(&self.text, field),
            field: field.to_string(),
            rule: rule.to_string(),
        }
    }

    /// Reads and validates a sweep file; errors name the file, line and field. Refused up
    /// front: a plant the base scene's support cannot have, two axes (or an axis and the
    /// limit) on one field in any spelling, an axis on `seed` (each trial's seed is the
    /// sweep's), values that can leave the finite range or that the field cannot hold (a
    /// fraction for a whole number, a number for a vector), any probed value that makes the
    /// scene invalid, and a first trial whose rig cannot be built for a controller.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::load_with(path, true)
    }

    /// [`Sweep::load`], reading its `reference` only when `reference` (`cubli limit` writes
    /// the file a sweep's reference names, so it loads the sweep without it).
    pub fn load_with(path: &Path, reference: bool) -> Result<Self, SceneError> {
        let source = path.display().to_string();
        let text = scene::read_text(path)?;
        let mut spec: SweepSpec = scene::read_ron(&text, &source)?;
        if !reference {
            spec.reference = None;
        }
        let invalid = |field: &str, rule: String| SceneError::Invalid {
            source: source.clone(),
            line: scene::locate_field(&text, field),
            field: field.to_string(),
            rule,
        };
        let (base, base_text) = base_scene(path, &spec, &invalid)?;
        let design = Design::new(&spec).map_err(|(f, r)| invalid(&f, r))?;
        let base_json = path::scene_json(&base.spec)
            .map_err(|e| invalid("scene", format!("cannot be swept: {e}")))?;
        let check = Checker {
            source: &source,
            text: &text,
            base: &base,
            base_json: &base_json,
            base_text: &base_text,
        };
        check.paths(&spec)?;
        check.axes(&spec)?;
        if let Some(limit) = &spec.limit {
            check.limit(limit)?;
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        let mut files = vec![path.to_path_buf()];
        files.extend(base.files.iter().cloned());
        let (reference, reference_text) = match &spec.reference {
            None => (None, String::new()),
            Some(r) => {
                let (reference, text, file) = read_reference(path, &spec, &base, r, &invalid)?;
                files.push(file);
                (Some(reference), text)
            }
        };
        let sweep = Self {
            reference,
            hash: fingerprint(&[&text, &base_text, &reference_text]),
            spec,
            source: source.clone(),
            name,
            base,
            base_json,
            base_text,
            design,
            files,
            text: text.clone(),
            remote: None,
        };
        sweep.check_first_trial(&invalid)?;
        Ok(sweep)
    }

    /// What the scene refuses when its rig is built, the sweep refuses before any trial: the
    /// first trial's rig is built for each controller.
    fn check_first_trial(
        &self,
        invalid: &dyn Fn(&str, String) -> SceneError,
    ) -> Result<(), SceneError> {
        let first = self.trial(0);
        let scene = self
            .scene_with(&first, self.spec.limit.as_ref().map(|l| l.low))
            .map_err(|e| invalid("axes", format!("the first trial's scene: {e}")))?;
        for (k, c) in self.spec.controllers.iter().enumerate() {
            let request = crate::experiment::rig::RigRequest {
                plant: self.spec.plant,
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
        Ok(())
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
                .map(|k| {
                    Work::runs(&scene, plant, &scene.controller_spec(Some(*k)), 1)
                        .and(crate::experiment::budget::link(
                            &scene,
                            self.remote.as_ref(),
                            1,
                        ))
                        .seconds()
                })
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
            Some(l) => worst * search_runs(l) as f64,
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

/// `scene` with each field of `fields` set (by the paths sweeps use), and its seed when given
/// (a whole u64, which a number field would round), validated as a trial of a sweep is: a bad
/// path or value is an error on that field, with its line in the scene's text where the field
/// is written.
pub fn with_fields(
    scene: &Scene,
    fields: &[(&str, AxisValue)],
    seed: Option<u64>,
) -> Result<Scene, SceneError> {
    let json = path::scene_json(scene.spec()).map_err(|e| scene.error_at("", e.to_string()))?;
    with_fields_on(scene, json, fields, seed)
}

/// [`with_fields`] on `json`, the scene's spec as JSON already (for callers that set fields of
/// one scene many times).
pub fn with_fields_on(
    scene: &Scene,
    mut json: serde_json::Value,
    fields: &[(&str, AxisValue)],
    seed: Option<u64>,
) -> Result<Scene, SceneError> {
    for (p, v) in fields {
        let norm = path::normalise(p).map_err(|e| scene.error_at(p, e))?;
        if !v.is_finite() {
            return Err(scene.error_at(&norm, format!("must be finite, got {v}")));
        }
        path::set(&mut json, &norm, v).map_err(|e| scene.error_at(&norm, e))?;
    }
    let field = fields.last().map(|f| f.0).unwrap_or("");
    let mut spec: SceneSpec =
        serde_json::from_value(json).map_err(|e| scene.error_at(field, e.to_string()))?;
    if let Some(s) = seed {
        spec.seed = s;
    }
    scene::from_spec(spec, scene.text(), scene.source())
}

/// The paths of the grid axes of `spec`.
pub fn grid_axes(spec: &SweepSpec) -> Vec<String> {
    spec.axes
        .iter()
        .filter(|a| a.values.grid_len().is_some())
        .map(|a| a.path.clone())
        .collect()
}

/// The sweep's base scene, with the sweep's duration and plant, and its text.
fn base_scene(
    path: &Path,
    spec: &SweepSpec,
    invalid: &dyn Fn(&str, String) -> SceneError,
) -> Result<(Scene, String), SceneError> {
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
    let mut base = scene::from_spec(base_spec, &base_text, &scene_source).map_err(|e| match e {
        SceneError::Invalid { field, rule, .. } if field == "duration" => invalid("duration", rule),
        other => other,
    })?;
    base.files.insert(0, scene_path.clone());
    Ok((base, base_text))
}

/// The sweep's `reference`, the limit file `r` (relative to the sweep), read and checked
/// against the sweep: the reference, the file's text and its path.
fn read_reference(
    path: &Path,
    spec: &SweepSpec,
    base: &Scene,
    r: &str,
    invalid: &dyn Fn(&str, String) -> SceneError,
) -> Result<(folder::Reference, String, PathBuf), SceneError> {
    let file = path
        .parent()
        .map(|d| d.join(r))
        .unwrap_or_else(|| PathBuf::from(r));
    let text = crate::input::read_text(&file, crate::input::TABLE_LIMIT)
        .map_err(|e| invalid("reference", format!("cannot read {}: {e}", file.display())))?;
    let report: crate::experiment::limit::LimitReport =
        serde_json::from_str(&text).map_err(|e| {
            invalid(
                "reference",
                format!("{} is not a `cubli limit` result: {e}", file.display()),
            )
        })?;
    let reference =
        folder::Reference::of(spec, base, r, &report).map_err(|why| invalid("reference", why))?;
    Ok((reference, text, file))
}
