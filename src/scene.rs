//! Scenes: RON files describing one simulation, read with serde and validated into plain data.
//!
//! Every field has a default (the paper's Table 1 for the parameters), so a scene names only
//! what it changes. Syntax errors carry the file, line and column; physically impossible values
//! carry the field, the rule broken and, where the field is written in the file, its line.

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use ron::extensions::Extensions;
use serde::{Deserialize, Serialize};

use crate::control::fuzzy::{self, FuzzyEngine, RuleBase};
use crate::control::{Controller, ControllerKind, ControllerSpec, Defuzz, Reference};
use crate::model::{CubeState, Model, Params, frames};
use crate::plant::{PlantConfig, PlantKind};

/// The scene shipped inside the binary, used when no scene file is given.
pub const DEFAULT_SCENE: &str = include_str!("../scenes/paper-balance.ron");
/// The name reported for the embedded default scene.
pub const DEFAULT_SCENE_NAME: &str = "scenes/paper-balance.ron (embedded)";

/// Initial conditions as written in a scene.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSpec {
    /// (alpha, beta, gamma), degrees: R = Rz(gamma) Ry(beta) Rx(alpha).
    pub attitude_deg: [f64; 3],
    /// Body angular velocity (wx, wy, wz) in B, rad/s.
    pub body_rates: [f64; 3],
    /// Wheel speeds (OmA, OmB, OmC) relative to the cube, rad/s.
    pub wheel_speeds: [f64; 3],
}

/// A scene file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneSpec {
    /// Which plant runs the scene.
    pub plant: PlantKind,
    /// Physics step, s.
    pub dt: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Rapier substeps per physics step.
    pub substeps: usize,
    pub initial: InitialSpec,
    /// Overrides of the paper's Table 1.
    pub params: Params,
    /// The controller the scene runs by default.
    pub controller: ControllerSpec,
    /// Settings of other controllers, used by `--controller` and `compare`.
    pub alternatives: Vec<ControllerSpec>,
    /// Attitude references (upright by default).
    pub reference: Reference,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            plant: PlantKind::Rapier,
            dt: 1e-3,
            duration: 2.0,
            substeps: 4,
            initial: InitialSpec::default(),
            params: Params::default(),
            controller: ControllerSpec::default(),
            alternatives: Vec::new(),
            reference: Reference::default(),
        }
    }
}

/// A validated scene with its units resolved.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where the scene came from, for messages and file names.
    pub source: String,
    pub spec: SceneSpec,
    pub model: Model,
    pub initial: CubeState,
    /// Compiled rule bases of the scene's fuzzy PIDs, by their `rules` path.
    engines: Vec<(Option<String>, FuzzyEngine)>,
}

impl Scene {
    /// The short name of the scene: its file stem.
    pub fn name(&self) -> String {
        Path::new(self.source.split(' ').next().unwrap_or("scene"))
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    }

    /// The same scene with another duration (s), checked by the scene's own rules; the error
    /// names the command-line option.
    pub fn with_duration(&self, duration: f64) -> Result<Scene, String> {
        let mut scene = self.clone();
        scene.spec.duration = duration;
        match validate(&scene.spec) {
            Err((field, rule)) if field == "duration" => Err(format!("--duration {rule}")),
            _ => Ok(scene),
        }
    }

    /// Number of physics steps in the run.
    pub fn steps(&self) -> u64 {
        (self.spec.duration / self.spec.dt).round() as u64
    }

    /// The settings for controller `kind`: the scene's own controller if it is of that kind,
    /// else the first alternative of that kind, else the built-in defaults. `None` picks the
    /// scene's own controller.
    pub fn controller_spec(&self, kind: Option<ControllerKind>) -> ControllerSpec {
        let Some(kind) = kind else {
            return self.spec.controller.clone();
        };
        std::iter::once(&self.spec.controller)
            .chain(&self.spec.alternatives)
            .find(|c| c.kind() == kind)
            .cloned()
            .unwrap_or_else(|| kind.default_spec())
    }

    /// Builds a controller for this scene's model, step and reference.
    pub fn build_controller(
        &self,
        spec: &ControllerSpec,
    ) -> Result<Box<dyn Controller>, crate::control::lqr::LqrError> {
        let engine = || match spec {
            ControllerSpec::FuzzyPid(s) => self.engine(&s.rules),
            _ => FuzzyEngine::paper(),
        };
        spec.build(&self.model, self.spec.reference, self.spec.dt, engine)
    }

    /// The compiled rule base for a `rules` path of this scene (the paper's when absent).
    pub fn engine(&self, rules: &Option<String>) -> FuzzyEngine {
        self.engines
            .iter()
            .find(|(p, _)| p == rules)
            .map(|(_, e)| e.clone())
            .unwrap_or_else(FuzzyEngine::paper)
    }

    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            model: self.model.clone(),
            initial: self.initial,
            dt: self.spec.dt,
            substeps: self.spec.substeps,
        }
    }
}

/// What is wrong with a scene.
#[derive(Debug)]
pub enum SceneError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    Syntax {
        source: String,
        line: usize,
        col: usize,
        message: String,
    },
    Invalid {
        source: String,
        field: String,
        rule: String,
        line: Option<usize>,
    },
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneError::Io { path, source } => {
                write!(f, "cannot read {}: {source}", path.display())
            }
            SceneError::Syntax {
                source,
                line,
                col,
                message,
            } => write!(f, "{source}:{line}:{col}: {message}"),
            SceneError::Invalid {
                source,
                field,
                rule,
                line,
            } => match line {
                Some(line) => write!(f, "{source}:{line}: field `{field}`: {rule}"),
                None => write!(f, "{source}: field `{field}` (default value): {rule}"),
            },
        }
    }
}

impl std::error::Error for SceneError {}

/// Reads and validates a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    parse(&read_text(path)?, &path.display().to_string())
}

/// The text of a scene or rule file.
fn read_text(path: &Path) -> Result<String, SceneError> {
    std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the scene in `path`, or the embedded default scene when `path` is `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<Scene, SceneError> {
    match path {
        Some(p) => load(p),
        None => parse(DEFAULT_SCENE, DEFAULT_SCENE_NAME),
    }
}

fn ron_options() -> ron::Options {
    ron::Options::default()
        .with_default_extension(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES)
}

/// Writes a value as scene text (implicit `Some`, newtype variants unwrapped), the way
/// scenes are read, so that it can be pasted into a scene.
pub fn to_ron<T: Serialize>(value: &T) -> String {
    let pretty = ron::ser::PrettyConfig::default()
        .extensions(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES);
    let text = ron::ser::to_string_pretty(value, pretty).expect("plain data serialises");
    text.lines()
        .filter(|l| !l.starts_with("#!["))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Deserialises RON text read as scenes are; syntax errors carry `source`, line and column.
fn read_ron<T: serde::de::DeserializeOwned>(text: &str, source: &str) -> Result<T, SceneError> {
    ron_options()
        .from_str(text)
        .map_err(|e| SceneError::Syntax {
            source: source.to_string(),
            line: e.position.line,
            col: e.position.col,
            message: e.code.to_string(),
        })
}

/// Parses and validates scene text; `source` names it in messages.
pub fn parse(text: &str, source: &str) -> Result<Scene, SceneError> {
    let spec: SceneSpec = read_ron(text, source)?;
    let invalid = |field: &str, rule: String| SceneError::Invalid {
        source: source.to_string(),
        field: field.to_string(),
        line: locate_field(text, field),
        rule,
    };
    validate(&spec).map_err(|(field, rule)| invalid(&field, rule))?;
    let model = Model::new(spec.params);
    let init = &spec.initial;
    let angles = Vector3::from(init.attitude_deg).map(frames::to_rad);
    let initial = CubeState {
        t: 0.0,
        q: frames::quat_from_angles(&angles),
        omega: Vector3::from(init.body_rates),
        wheel_speed: Vector3::from(init.wheel_speeds),
        wheel_angle: Vector3::zeros(),
    };
    let mut engines = Vec::new();
    for c in std::iter::once(&spec.controller).chain(&spec.alternatives) {
        if let ControllerSpec::FuzzyPid(f) = c
            && !engines.iter().any(|(p, _)| p == &f.rules)
        {
            let engine = match &f.rules {
                None => FuzzyEngine::paper(),
                Some(path) => load_rules(&resolve_relative(source, path))?,
            };
            engines.push((f.rules.clone(), engine));
        }
    }
    Ok(Scene {
        source: source.to_string(),
        spec,
        model,
        initial,
        engines,
    })
}

/// `path` relative to the folder of the scene `source` (absolute paths stay as they are).
fn resolve_relative(source: &str, path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        return p.to_path_buf();
    }
    Path::new(source)
        .parent()
        .map(|dir| dir.join(p))
        .unwrap_or_else(|| p.to_path_buf())
}

/// Reads, parses and compiles a fuzzy rule file; errors name the file, line and field.
pub fn load_rules(path: &Path) -> Result<FuzzyEngine, SceneError> {
    parse_rules(&read_text(path)?, &path.display().to_string())
}

/// Parses and compiles rule-file text; `source` names it in messages.
pub fn parse_rules(text: &str, source: &str) -> Result<FuzzyEngine, SceneError> {
    let spec: RuleBase = read_ron(text, source)?;
    FuzzyEngine::new(&spec).map_err(|e: fuzzy::RuleError| SceneError::Invalid {
        source: source.to_string(),
        line: locate_field(text, e.field.split('[').next().unwrap_or(&e.field)),
        field: e.field,
        rule: e.message,
    })
}

type Violation = (String, String);

fn finite(field: &str, v: f64) -> Result<(), Violation> {
    if v.is_finite() {
        Ok(())
    } else {
        Err((field.into(), format!("must be a finite number, got {v}")))
    }
}

fn positive(field: &str, v: f64) -> Result<(), Violation> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("must be positive, got {v}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), Violation> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("must not be negative, got {v}")))
    }
}

fn finite3(field: &str, v: &[f64; 3]) -> Result<(), Violation> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// Checks the physical and numerical rules; returns the offending field and the rule.
pub fn validate(spec: &SceneSpec) -> Result<(), Violation> {
    positive("dt", spec.dt)?;
    positive("duration", spec.duration)?;
    if spec.duration < spec.dt {
        return Err((
            "duration".into(),
            format!("must be at least one step (dt = {} s)", spec.dt),
        ));
    }
    if spec.duration / spec.dt > 1e9 {
        return Err((
            "duration".into(),
            "more than 1e9 steps of dt; shorten the run or enlarge dt".into(),
        ));
    }
    if !(1..=1000).contains(&spec.substeps) {
        return Err((
            "substeps".into(),
            format!("must be between 1 and 1000, got {}", spec.substeps),
        ));
    }
    validate_params(&spec.params)?;
    let init = &spec.initial;
    finite3("initial.attitude_deg", &init.attitude_deg)?;
    finite3("initial.body_rates", &init.body_rates)?;
    finite3("initial.wheel_speeds", &init.wheel_speeds)?;
    validate_controller("controller", &spec.controller)?;
    for (k, c) in spec.alternatives.iter().enumerate() {
        validate_controller(&format!("alternatives[{k}]"), c)?;
        if spec.alternatives[..k].iter().any(|o| o.kind() == c.kind()) {
            return Err((
                format!("alternatives[{k}]"),
                format!("a second {} entry; give each kind once", c.kind().name()),
            ));
        }
    }
    for (name, signal) in spec.reference.signals() {
        for (field, v) in signal.numbers() {
            finite(&format!("reference.{name}.{field}"), v)?;
        }
        if let Some(period) = signal.period() {
            positive(&format!("reference.{name}.period"), period)?;
        }
    }
    Ok(())
}

fn non_negative3(field: &str, v: &[f64; 3]) -> Result<(), Violation> {
    for (i, x) in v.iter().enumerate() {
        non_negative(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

fn validate_pid(field: &str, s: &crate::control::PidSettings) -> Result<(), Violation> {
    non_negative3(&format!("{field}.kp"), &s.kp)?;
    non_negative3(&format!("{field}.ki"), &s.ki)?;
    non_negative3(&format!("{field}.kd"), &s.kd)?;
    non_negative(&format!("{field}.tf"), s.tf)?;
    non_negative(&format!("{field}.i_limit"), s.i_limit)
}

fn validate_controller(field: &str, spec: &ControllerSpec) -> Result<(), Violation> {
    match spec {
        ControllerSpec::OpenLoop(s) => {
            finite3(&format!("{field}.volts"), &s.volts)?;
            let mut last = 0.0;
            for (k, seg) in s.schedule.iter().enumerate() {
                non_negative(&format!("{field}.schedule[{k}].from"), seg.from)?;
                if seg.from < last {
                    return Err((
                        format!("{field}.schedule[{k}].from"),
                        "segments must be in increasing time order".into(),
                    ));
                }
                last = seg.from;
                finite3(&format!("{field}.schedule[{k}].volts"), &seg.volts)?;
            }
        }
        ControllerSpec::Pid(s) => validate_pid(field, s)?,
        ControllerSpec::FuzzyPid(s) => {
            validate_pid(&format!("{field}.base"), &s.base)?;
            non_negative3(&format!("{field}.ke"), &s.ke)?;
            non_negative3(&format!("{field}.kec"), &s.kec)?;
            non_negative3(&format!("{field}.ku_p"), &s.ku_p)?;
            non_negative3(&format!("{field}.ku_i"), &s.ku_i)?;
            non_negative3(&format!("{field}.ku_d"), &s.ku_d)?;
            if let Defuzz::Sampled(n) = s.defuzz
                && n < 2
            {
                return Err((
                    format!("{field}.defuzz"),
                    format!("Sampled needs at least 2 points, got {n}"),
                ));
            }
        }
        ControllerSpec::Lqr(s) => {
            non_negative3(&format!("{field}.q_angle"), &s.q_angle)?;
            non_negative3(&format!("{field}.q_rate"), &s.q_rate)?;
            non_negative(&format!("{field}.q_wheel"), s.q_wheel)?;
            positive(&format!("{field}.r"), s.r)?;
        }
    }
    Ok(())
}

fn validate_params(p: &Params) -> Result<(), Violation> {
    positive("params.m", p.m)?;
    positive("params.l", p.l)?;
    positive("params.ix", p.ix)?;
    positive("params.iy", p.iy)?;
    positive("params.iz", p.iz)?;
    positive("params.iw", p.iw)?;
    positive("params.kt", p.kt)?;
    non_negative("params.kb", p.kb)?;
    positive("params.rm", p.rm)?;
    non_negative("params.g", p.g)?;
    positive("params.v_max", p.v_max)?;
    if let Some(i) = p.i_max {
        positive("params.i_max", i)?;
    }
    let smallest = p.ix.min(p.iy).min(p.iz);
    if p.iw >= smallest {
        return Err((
            "params.iw".into(),
            format!(
                "the rotor inertia {} must be below the smallest of ix, iy, iz ({smallest}): \
                 these are the locked totals that include the rotors",
                p.iw
            ),
        ));
    }
    let ii = [("ix", p.ix), ("iy", p.iy), ("iz", p.iz)];
    for k in 0..3 {
        let (name, v) = ii[k];
        let (a, b) = (ii[(k + 1) % 3].1, ii[(k + 2) % 3].1);
        if v > a + b {
            return Err((
                format!("params.{name}"),
                format!("violates the triangle inequality of an inertia tensor: {v} > {a} + {b}"),
            ));
        }
    }
    // The centre of mass must sit inside what the locked inertia allows: J - m l^2 (x, y)
    // would otherwise not be a valid inertia about the centre of mass.
    let ml2 = p.m * p.l * p.l;
    for (name, v) in [("ix", p.ix), ("iy", p.iy)] {
        if v <= ml2 {
            return Err((
                format!("params.{name}"),
                format!(
                    "must exceed m l^2 = {ml2:.6} kg m^2 (its value about the centre of mass \
                     would be negative), got {v}"
                ),
            ));
        }
    }
    Ok(())
}

/// Line (1-based) on which the last segment of a dotted field path is written, searching for
/// each segment in turn after the previous one. `None` when the field is not in the text
/// (it kept its default).
pub fn locate_field(text: &str, field: &str) -> Option<usize> {
    let mut from = 0;
    for segment in field.split('.') {
        let name = segment.split('[').next().unwrap_or(segment);
        let pos = find_key(&text[from..], name)?;
        from += pos;
    }
    Some(text[..from].matches('\n').count() + 1)
}

/// Byte offset of `name` used as a key (`name:` with optional spaces) outside comments.
fn find_key(text: &str, name: &str) -> Option<usize> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split("//").next().unwrap_or("");
        let mut search = 0;
        while let Some(i) = code[search..].find(name) {
            let start = search + i;
            let end = start + name.len();
            let before_ok = start == 0
                || !code[..start]
                    .chars()
                    .next_back()
                    .is_some_and(|c| c.is_alphanumeric() || c == '_');
            let after = code[end..].trim_start();
            if before_ok && after.starts_with(':') {
                return Some(offset + start);
            }
            search = end;
        }
        offset += line.len();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_field_line() {
        let text =
            "(\n  dt: 0.001,\n  params: (\n    m: 1.0, // m: not this\n    iw: 2.0,\n  ),\n)";
        assert_eq!(locate_field(text, "params.iw"), Some(5));
        assert_eq!(locate_field(text, "dt"), Some(2));
        assert_eq!(locate_field(text, "params.kt"), None);
    }
}
