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

use crate::control::edge::EdgeBalance;
use crate::control::fuzzy::{self, FuzzyEngine, RuleBase};
use crate::control::fuzzy_table;
use crate::control::jump::{JumpSettings, JumpUp};
use crate::control::{Controller, ControllerKind, ControllerSpec, Defuzz, Reference};
use crate::model::{Balance, CubeState, Model, Params, Pose, Stop, Support, frames};
use crate::plant::{PlantConfig, PlantKind};
use crate::sensing::SensingSpec;
use crate::sensing::encoder::SpeedFrom;
use crate::sensing::estimator::{self, EstimatorSpec};
use crate::sim::disturbance::Wheel;
use crate::sim::{ActuatorSpec, DisturbanceSpec, SensorSpec};

/// The scene shipped inside the binary, used when no scene file is given.
pub const DEFAULT_SCENE: &str = include_str!("../scenes/paper-balance.ron");
/// The name reported for the embedded default scene.
pub const DEFAULT_SCENE_NAME: &str = "scenes/paper-balance.ron (embedded)";

/// Initial conditions as written in a scene.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSpec {
    /// The pose the attitude starts from (the corner balance by default).
    pub pose: Pose,
    /// (alpha, beta, gamma), degrees: R = Rz(gamma) Ry(beta) Rx(alpha), turned on top of
    /// the pose (in the body frame).
    pub attitude_deg: [f64; 3],
    /// Position of the corner O in W, m (on the floor only; O starts on the floor plane).
    pub position: [f64; 3],
    /// Velocity of O in W, m/s (on the floor only).
    pub velocity: [f64; 3],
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
    /// What holds the cube up: `Pivot` (a ball joint at O), `Edge(A)` (a hinge along an
    /// edge from O), `Floor(friction: .., restitution: ..)` (contact, Rapier only).
    pub support: Support,
    /// When the run stops before its duration: `[Fallen]` on a pivot or an edge, none on the
    /// floor, unless given.
    pub stop_when: Option<Vec<Stop>>,
    pub initial: InitialSpec,
    /// Overrides of the paper's Table 1.
    pub params: Params,
    /// The controller the scene runs by default.
    pub controller: ControllerSpec,
    /// Settings of other controllers, used by `--controller` and `compare`.
    pub alternatives: Vec<ControllerSpec>,
    /// Attitude references (upright by default).
    pub reference: Reference,
    /// The one seed every random stream (sensor noise, random pushes) derives from.
    pub seed: u64,
    /// The sensors the controller reads (perfect by default): noise on the state itself.
    pub sensor: SensorSpec,
    /// Real sensing instead: IMUs, encoders and an attitude estimator (`sensing`).
    pub sensors: Option<SensingSpec>,
    /// The motor drivers (no delay, continuous volts by default).
    pub actuator: ActuatorSpec,
    /// The controller runs every this many physics steps, its command held in between.
    pub control_every: u64,
    /// What happens to the cube during the run.
    pub disturbances: Vec<DisturbanceSpec>,
    /// The true parameters the plant runs, where they differ from `params` (which the
    /// controller, the allocation and the LQR design keep using).
    pub true_params: PartialParams,
    /// The wheel the controller is told has failed: it allocates over the other two.
    pub failed_wheel: Option<Wheel>,
    /// What counts as success (see `record::goal`): no fall, balanced at the end within
    /// `final_error_deg`, the supervisor's `stages` reached.
    pub goal: crate::record::goal::GoalSpec,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            plant: PlantKind::Rapier,
            dt: 1e-3,
            duration: 2.0,
            substeps: 4,
            support: Support::Pivot,
            stop_when: None,
            initial: InitialSpec::default(),
            params: Params::default(),
            controller: ControllerSpec::default(),
            alternatives: Vec::new(),
            reference: Reference::default(),
            seed: 0,
            sensor: SensorSpec::default(),
            sensors: None,
            actuator: ActuatorSpec::default(),
            control_every: 1,
            disturbances: Vec::new(),
            true_params: PartialParams::default(),
            failed_wheel: None,
            goal: Default::default(),
        }
    }
}

/// Parameters given one by one over others (for `true_params`); an absent one keeps its
/// nominal value.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PartialParams {
    pub m: Option<f64>,
    pub l: Option<f64>,
    pub ix: Option<f64>,
    pub iy: Option<f64>,
    pub iz: Option<f64>,
    pub iw: Option<f64>,
    pub kt: Option<f64>,
    pub kb: Option<f64>,
    pub rm: Option<f64>,
    pub g: Option<f64>,
    pub v_max: Option<f64>,
    pub i_max: Option<f64>,
}

impl PartialParams {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `nominal` with these values over it.
    pub fn over(&self, nominal: &Params) -> Params {
        Params {
            m: self.m.unwrap_or(nominal.m),
            l: self.l.unwrap_or(nominal.l),
            ix: self.ix.unwrap_or(nominal.ix),
            iy: self.iy.unwrap_or(nominal.iy),
            iz: self.iz.unwrap_or(nominal.iz),
            iw: self.iw.unwrap_or(nominal.iw),
            kt: self.kt.unwrap_or(nominal.kt),
            kb: self.kb.unwrap_or(nominal.kb),
            rm: self.rm.unwrap_or(nominal.rm),
            g: self.g.unwrap_or(nominal.g),
            v_max: self.v_max.unwrap_or(nominal.v_max),
            i_max: self.i_max.or(nominal.i_max),
        }
    }
}

/// A validated scene with its units resolved.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where the scene came from, for messages and file names.
    pub source: String,
    pub spec: SceneSpec,
    /// The nominal model: what the controller, the allocation and the LQR design assume.
    pub model: Model,
    /// The true model the plant runs (`params` with `true_params` over it).
    pub truth: Model,
    pub initial: CubeState,
    /// Compiled rule bases of the scene's fuzzy PIDs, by their `rules` path.
    engines: Vec<(Option<String>, FuzzyEngine)>,
    /// The files the scene was read from: the scene itself and its rule files.
    pub files: Vec<PathBuf>,
    /// Settings that are valid but outside the range where the results mean much, each
    /// naming the file, line, field and rule.
    pub warnings: Vec<String>,
    /// The scene text, for locating fields in later messages.
    text: String,
}

impl Scene {
    /// The scene's goal for a run under `controller`.
    pub fn goal(&self, controller: ControllerKind) -> crate::record::goal::Goal {
        self.spec.goal.resolve(controller)
    }

    /// The short name of the scene: its file stem.
    pub fn name(&self) -> String {
        Path::new(self.source.split(' ').next().unwrap_or("scene"))
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    }

    /// The same scene with another duration (s), checked by the scene's own rules; the error
    /// names the command-line option, or the field the new duration breaks.
    pub fn with_duration(&self, duration: f64) -> Result<Scene, String> {
        let mut scene = self.clone();
        scene.spec.duration = duration;
        match validate(&scene.spec) {
            Err((field, rule)) if field == "duration" => Err(format!("--duration {rule}")),
            Err((field, rule)) => Err(format!(
                "{}: field `{field}`: {rule} (with --duration {duration})",
                self.source
            )),
            Ok(()) => Ok(scene),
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

    /// Builds a controller for this scene's model, step and reference. A design that fails
    /// (an LQR whose Riccati iteration does not converge) names the scene and the field.
    pub fn build_controller(
        &self,
        spec: &ControllerSpec,
    ) -> Result<Box<dyn Controller>, SceneError> {
        let engine = || match spec {
            ControllerSpec::FuzzyPid(s) => self.engine(&s.rules),
            _ => FuzzyEngine::paper(),
        };
        let dt = self.spec.dt * self.spec.control_every as f64;
        if let ControllerSpec::JumpUp(j) = spec {
            return self.build_jump(j, dt);
        }
        let built = match self.balance() {
            Balance::Edge(w) => EdgeBalance::new(spec, &self.model, w, dt, engine).and_then(|c| {
                Ok(match c {
                    Some(c) => Box::new(c) as Box<dyn Controller>,
                    None => spec.build(&self.model, self.spec.reference, dt, FuzzyEngine::paper)?,
                })
            }),
            Balance::Corner => spec.build(&self.model, self.spec.reference, dt, engine),
        };
        built.map_err(|e| {
            let field = self.field_of(spec);
            SceneError::Invalid {
                source: self.source.clone(),
                line: field.as_deref().and_then(|f| locate_field(&self.text, f)),
                field: field
                    .unwrap_or_else(|| format!("({} built-in settings)", spec.kind().name())),
                rule: format!("the controller design failed: {e}"),
            }
        })
    }

    /// The jump-up supervisor with the scene's brake and its catching controllers: the
    /// scene's settings of `j.catch`, on the edge and on the corner.
    fn build_jump(&self, j: &JumpSettings, dt: f64) -> Result<Box<dyn Controller>, SceneError> {
        let catch = self.controller_spec(Some(j.catch));
        let engine = || match &catch {
            ControllerSpec::FuzzyPid(s) => self.engine(&s.rules),
            _ => FuzzyEngine::paper(),
        };
        let design = |e: crate::control::lqr::LqrError| {
            self.error_at(
                "controller",
                format!("the jump-up's catching controller: {e}"),
            )
        };
        let edge = EdgeBalance::new(&catch, &self.model, j.edge, dt, engine)
            .map_err(design)?
            .ok_or_else(|| design(crate::control::lqr::LqrError::NeedsScene))?;
        let corner = catch
            .build(&self.model, self.spec.reference, dt, engine)
            .map_err(design)?;
        let brake = self
            .spec
            .actuator
            .brake
            .ok_or_else(|| self.error_at("actuator.brake", "a jump-up needs brakes".into()))?;
        Ok(Box::new(JumpUp::new(
            *j,
            &self.model,
            brake,
            Box::new(edge),
            corner,
        )))
    }

    /// Where the scene holds `spec`: `controller` or `alternatives[k]`; `None` for settings
    /// that are not in the scene (built-in defaults).
    fn field_of(&self, spec: &ControllerSpec) -> Option<String> {
        if &self.spec.controller == spec {
            return Some("controller".into());
        }
        self.spec
            .alternatives
            .iter()
            .position(|a| a == spec)
            .map(|k| format!("alternatives[{k}]"))
    }

    /// The compiled rule base for a `rules` path of this scene (the paper's when absent).
    pub fn engine(&self, rules: &Option<String>) -> FuzzyEngine {
        self.engines
            .iter()
            .find(|(p, _)| p == rules)
            .map(|(_, e)| e.clone())
            .unwrap_or_else(FuzzyEngine::paper)
    }

    /// What the controllers balance: the edge of an edge support or an edge pose, else the
    /// corner.
    pub fn balance(&self) -> Balance {
        match (self.spec.support, self.spec.initial.pose) {
            (Support::Edge(w), _) | (_, Pose::Edge(w, _)) => Balance::Edge(w),
            _ => Balance::Corner,
        }
    }

    /// The stops of the run: the scene's, or its support's default.
    pub fn stops(&self) -> Vec<Stop> {
        self.spec
            .stop_when
            .clone()
            .unwrap_or_else(|| self.spec.support.default_stops())
    }

    /// A message about `field` of this scene, with its line.
    pub fn error_at(&self, field: &str, rule: String) -> SceneError {
        SceneError::Invalid {
            source: self.source.clone(),
            line: locate_field(&self.text, field),
            field: field.to_string(),
            rule,
        }
    }

    /// How to build the plant: the true model, the initial state, the step.
    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            model: self.truth.clone(),
            initial: self.initial,
            support: self.spec.support,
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
    /// A command-line value that overrides a scene field breaks the field's rule.
    Option { option: String, rule: String },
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
            SceneError::Option { option, rule } => write!(f, "{option} {rule}"),
        }
    }
}

impl std::error::Error for SceneError {}

/// Reads and validates a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    load_with_duration(Some(path), None)
}

/// Reads and validates the scene in `path` (the embedded default when `None`), with its
/// duration replaced by `duration` (s, from the command line) before it is checked, so that
/// every rule that depends on the length of the run sees the length that will run.
pub fn load_with_duration(path: Option<&Path>, duration: Option<f64>) -> Result<Scene, SceneError> {
    match path {
        Some(p) => {
            let mut scene = parse_with(&read_text(p)?, &p.display().to_string(), duration)?;
            scene.files.insert(0, p.to_path_buf());
            Ok(scene)
        }
        None => parse_with(DEFAULT_SCENE, DEFAULT_SCENE_NAME, duration),
    }
}

/// The text of a scene or rule file; a UTF-8 byte-order mark at its start is skipped.
pub(crate) fn read_text(path: &Path) -> Result<String, SceneError> {
    let text = crate::input::read_text(path, crate::input::TEXT_LIMIT).map_err(|source| {
        SceneError::Io {
            path: path.to_path_buf(),
            source,
        }
    })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// Reads the scene in `path`, or the embedded default scene when `path` is `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<Scene, SceneError> {
    load_with_duration(path, None)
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
pub(crate) fn read_ron<T: serde::de::DeserializeOwned>(
    text: &str,
    source: &str,
) -> Result<T, SceneError> {
    ron_options().from_str(text).map_err(|e| {
        let field = field_before(text, e.position.line, e.position.col);
        SceneError::Syntax {
            source: source.to_string(),
            line: e.position.line,
            col: e.position.col,
            message: match field {
                Some(f) => format!("field `{f}`: {}", e.code),
                None => e.code.to_string(),
            },
        }
    })
}

/// The name of the field whose value is at `line`:`col` (1-based) of `text`: the last
/// `name:` before that point on its line, for messages about a value that does not parse.
fn field_before(text: &str, line: usize, col: usize) -> Option<String> {
    let row = text.lines().nth(line.checked_sub(1)?)?;
    let upto: String = row.chars().take(col.saturating_sub(1)).collect();
    let colon = upto.rfind(':')?;
    let name: String = upto[..colon]
        .trim_end()
        .chars()
        .rev()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    (!name.is_empty() && !name.starts_with(|c: char| c.is_ascii_digit())).then_some(name)
}

/// Parses and validates scene text; `source` names it in messages.
pub fn parse(text: &str, source: &str) -> Result<Scene, SceneError> {
    parse_with(text, source, None)
}

/// [`parse`] with the duration replaced by `duration` (s) from the command line.
pub fn parse_with(text: &str, source: &str, duration: Option<f64>) -> Result<Scene, SceneError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut spec: SceneSpec = read_ron(text, source)?;
    if let Some(d) = duration {
        spec.duration = d;
    }
    build(spec, text, source, duration)
}

/// A scene from a spec that was changed after reading `text` from `source` (a sweep's trial):
/// validated like a file, with lines found in `text`.
pub fn from_spec(spec: SceneSpec, text: &str, source: &str) -> Result<Scene, SceneError> {
    build(spec, text, source, None)
}

/// Validates `spec` and derives the scene; `duration` is the command line's override, if any.
fn build(
    spec: SceneSpec,
    text: &str,
    source: &str,
    duration: Option<f64>,
) -> Result<Scene, SceneError> {
    let invalid = |field: &str, rule: String| SceneError::Invalid {
        source: source.to_string(),
        field: field.to_string(),
        line: locate_field(text, field),
        rule,
    };
    validate(&spec).map_err(|(field, rule)| match duration {
        Some(_) if field == "duration" => SceneError::Option {
            option: "--duration".into(),
            rule,
        },
        Some(d) => invalid(&field, format!("{rule} (with --duration {d})")),
        None => invalid(&field, rule),
    })?;
    let model =
        Model::new(spec.params).map_err(|e| invalid(&format!("params.{}", e.field), e.rule))?;
    let truth = if spec.true_params.is_empty() {
        model.clone()
    } else {
        let params = spec.true_params.over(&spec.params);
        validate_params(&params).map_err(|(field, rule)| {
            let field = field.replacen("params.", "true_params.", 1);
            invalid(&field, rule)
        })?;
        Model::new(params).map_err(|e| invalid(&format!("true_params.{}", e.field), e.rule))?
    };
    let init = &spec.initial;
    let angles = Vector3::from(init.attitude_deg).map(frames::to_rad);
    let initial = CubeState {
        t: 0.0,
        q: init.pose.attitude(&model) * frames::quat_from_angles(&angles),
        position: Vector3::from(init.position),
        velocity: Vector3::from(init.velocity),
        omega: Vector3::from(init.body_rates),
        wheel_speed: Vector3::from(init.wheel_speeds),
        wheel_angle: Vector3::zeros(),
    };
    if let Some((field, rule)) = floor_start(&spec, &truth, &initial) {
        return Err(invalid(&field, rule));
    }
    let mut engines = Vec::new();
    let mut files = Vec::new();
    let fields = std::iter::once("controller".to_string())
        .chain((0..spec.alternatives.len()).map(|k| format!("alternatives[{k}]")));
    for (c, field) in std::iter::once(&spec.controller)
        .chain(&spec.alternatives)
        .zip(fields)
    {
        if let ControllerSpec::FuzzyPid(f) = c
            && !engines.iter().any(|(p, _)| p == &f.rules)
        {
            let engine = match &f.rules {
                None => FuzzyEngine::paper(),
                Some(path) => {
                    let file = resolve_relative(source, path);
                    let engine = match load_rules(&file) {
                        Err(SceneError::Io { path, source: e }) => {
                            return Err(invalid(
                                &format!("{field}.rules"),
                                format!("cannot read the rule file {}: {e}", path.display()),
                            ));
                        }
                        other => other?,
                    };
                    files.push(file);
                    engine
                }
            };
            engines.push((f.rules.clone(), engine));
        }
    }
    let warnings = warnings(&spec, &truth)
        .into_iter()
        .map(|(field, rule)| match locate_field(text, &field) {
            Some(line) => format!("{source}:{line}: field `{field}`: {rule}"),
            None => format!("{source}: field `{field}` (default value): {rule}"),
        })
        .collect();
    Ok(Scene {
        source: source.to_string(),
        spec,
        model,
        truth,
        initial,
        engines,
        files,
        warnings,
        text: text.to_string(),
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
        line: locate_field(text, &e.field),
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
    validate_support(spec)?;
    finite3("initial.attitude_deg", &init.attitude_deg)?;
    finite3("initial.body_rates", &init.body_rates)?;
    finite3("initial.wheel_speeds", &init.wheel_speeds)?;
    validate_controller("controller", &spec.controller)?;
    validate_jump(spec)?;
    for (k, c) in spec.alternatives.iter().enumerate() {
        validate_controller(&format!("alternatives[{k}]"), c)?;
        if spec.alternatives[..k].iter().any(|o| o.kind() == c.kind()) {
            return Err((
                format!("alternatives[{k}]"),
                format!("a second {} entry; give each kind once", c.kind().name()),
            ));
        }
    }
    if spec.control_every == 0 {
        return Err(("control_every".into(), "must be at least 1 step".into()));
    }
    validate_sensor(&spec.sensor)?;
    if let Some(sensing) = &spec.sensors {
        if !spec.sensor.is_ideal() {
            return Err((
                "sensors".into(),
                "give either `sensor` (noise on the state) or `sensors` (IMUs and an estimator), not both".into(),
            ));
        }
        validate_sensing(sensing, &spec.params, spec.dt)?;
    }
    if let Some(n) = spec.actuator.pwm_levels
        && n < 2
    {
        return Err((
            "actuator.pwm_levels".into(),
            format!("needs at least 2 levels, got {n}"),
        ));
    }
    for (k, d) in spec.disturbances.iter().enumerate() {
        validate_disturbance(&format!("disturbances[{k}]"), d, spec.duration)?;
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

/// The support, the initial pose and position, and the plant that must model them.
fn validate_support(spec: &SceneSpec) -> Result<(), Violation> {
    let init = &spec.initial;
    finite3("initial.position", &init.position)?;
    finite3("initial.velocity", &init.velocity)?;
    if let Pose::Edge(_, deg) = init.pose {
        finite("initial.pose", deg)?;
    }
    match spec.support {
        Support::Floor(f) => {
            finite("support.friction", f.friction)?;
            if f.friction < 0.0 {
                return Err((
                    "support.friction".into(),
                    format!("must not be negative, got {}", f.friction),
                ));
            }
            finite("support.restitution", f.restitution)?;
            if !(0.0..=1.0).contains(&f.restitution) {
                return Err((
                    "support.restitution".into(),
                    format!("must be between 0 and 1, got {}", f.restitution),
                ));
            }
        }
        other => {
            if init.position != [0.0; 3] || init.velocity != [0.0; 3] {
                let field = if init.position != [0.0; 3] {
                    "initial.position"
                } else {
                    "initial.velocity"
                };
                return Err((
                    field.into(),
                    format!(
                        "the corner O is held on the {} support; only the floor moves it",
                        other.name()
                    ),
                ));
            }
            if let Support::Edge(w) = other
                && !matches!(init.pose, Pose::Edge(p, _) if p == w)
            {
                return Err((
                    "initial.pose".into(),
                    format!(
                        "the edge support along {} needs the pose Edge({}, deg)",
                        w.name(),
                        w.name()
                    ),
                ));
            }
        }
    }
    if let Some(why) = unsupported(spec.plant, &spec.support) {
        return Err(("support".into(), why));
    }
    if let Some(e) = spec.goal.final_error_deg {
        positive("goal.final_error_deg", e)?;
    }
    Ok(())
}

/// Why `plant` cannot model `support`, if it cannot.
pub fn unsupported(plant: PlantKind, support: &Support) -> Option<String> {
    let ok = match plant {
        PlantKind::Rapier => true,
        PlantKind::Exact => !support.is_floating(),
        PlantKind::Paper => *support == Support::Pivot,
    };
    (!ok).then(|| {
        format!(
            "the {} plant cannot model the {} support (the exact plant models Pivot and Edge, \
             the paper plant Pivot only; use the rapier plant)",
            plant.name(),
            support.name()
        )
    })
}

fn validate_sensor(sensor: &SensorSpec) -> Result<(), Violation> {
    for (name, c) in sensor.channels() {
        let field = |f: &str| format!("sensor.{name}.{f}");
        non_negative(&field("noise"), c.noise)?;
        finite3(&field("bias"), &c.bias)?;
        non_negative(&field("bias_walk"), c.bias_walk)?;
        non_negative(&field("quantum"), c.quantum)?;
        finite(&field("dropout"), c.dropout)?;
        if !(0.0..=1.0).contains(&c.dropout) {
            return Err((
                field("dropout"),
                format!(
                    "is a probability and must be within [0, 1], got {}",
                    c.dropout
                ),
            ));
        }
        if let Some(n) = c.counts_per_rev {
            if name != "wheel_speeds" {
                return Err((
                    field("counts_per_rev"),
                    "only the wheel encoders count (sensor.wheel_speeds)".into(),
                ));
            }
            if n == 0 {
                return Err((field("counts_per_rev"), "must be at least 1".into()));
            }
        }
    }
    Ok(())
}

/// A start time within the run.
fn start_time(field: &str, start: f64, duration: f64) -> Result<(), Violation> {
    non_negative(field, start)?;
    if start >= duration {
        return Err((
            field.into(),
            format!("starts at {start} s, at or after the end of the run ({duration} s)"),
        ));
    }
    Ok(())
}

fn range(field: &str, r: (f64, f64)) -> Result<(), Violation> {
    finite(field, r.0)?;
    finite(field, r.1)?;
    if r.0 > r.1 {
        return Err((
            field.into(),
            format!("needs min <= max, got ({}, {})", r.0, r.1),
        ));
    }
    Ok(())
}

fn validate_point(field: &str, p: &crate::sim::disturbance::Point) -> Result<(), Violation> {
    use crate::sim::disturbance::Point;
    match *p {
        Point::Vertex(k) if k > 7 => {
            Err((field.into(), format!("a cube has vertices 0 to 7, got {k}")))
        }
        Point::FaceCentre(k) if k > 5 => {
            Err((field.into(), format!("a cube has faces 0 to 5, got {k}")))
        }
        Point::Body(b) => finite3(field, &b),
        _ => Ok(()),
    }
}

fn validate_disturbance(field: &str, d: &DisturbanceSpec, duration: f64) -> Result<(), Violation> {
    use crate::sim::disturbance::MotorFault;
    let f = |name: &str| format!("{field}.{name}");
    start_time(&f("start"), d.start(), duration)?;
    match d {
        DisturbanceSpec::Push {
            duration,
            force,
            at,
            ..
        } => {
            positive(&f("duration"), *duration)?;
            finite3(&f("force"), force)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Impulse { impulse, at, .. } => {
            finite3(&f("impulse"), impulse)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Torque {
            duration, torque, ..
        } => {
            positive(&f("duration"), *duration)?;
            finite3(&f("torque"), torque)?;
        }
        DisturbanceSpec::RandomPushes {
            start,
            end,
            rate,
            force,
            azimuth_deg,
            duration: span,
            at,
        } => {
            positive(&f("rate"), *rate)?;
            if let Some(e) = end {
                finite(&f("end"), *e)?;
                if e <= start {
                    return Err((
                        f("end"),
                        format!("must be after the start ({start} s), got {e}"),
                    ));
                }
            }
            range(&f("force"), *force)?;
            non_negative(&f("force"), force.0)?;
            range(&f("azimuth_deg"), *azimuth_deg)?;
            range(&f("duration"), *span)?;
            positive(&f("duration"), span.0)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Tilt {
            angles_deg, ramp, ..
        } => {
            finite(&f("angles_deg"), angles_deg.0)?;
            finite(&f("angles_deg"), angles_deg.1)?;
            non_negative(&f("ramp"), *ramp)?;
        }
        DisturbanceSpec::Motor {
            duration, fault, ..
        } => {
            if let Some(d) = duration {
                positive(&f("duration"), *d)?;
            }
            match fault {
                MotorFault::Derate(x) => non_negative(&f("fault"), *x)?,
                MotorFault::Friction { viscous, coulomb } => {
                    non_negative(&f("fault.viscous"), *viscous)?;
                    non_negative(&f("fault.coulomb"), *coulomb)?;
                }
                MotorFault::Open | MotorFault::Short | MotorFault::Seized => {}
            }
        }
        DisturbanceSpec::Supply {
            duration, v_max, ..
        } => {
            if let Some(d) = duration {
                positive(&f("duration"), *d)?;
            }
            positive(&f("v_max"), *v_max)?;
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
            if let Defuzz::Table(n) = s.defuzz
                && !(1..=fuzzy_table::MAX_CELLS).contains(&n)
            {
                return Err((
                    format!("{field}.defuzz"),
                    format!(
                        "Table needs 1 to {} cells per interval, got {n}",
                        fuzzy_table::MAX_CELLS
                    ),
                ));
            }
        }
        ControllerSpec::Lqr(s) => {
            non_negative3(&format!("{field}.q_angle"), &s.q_angle)?;
            non_negative3(&format!("{field}.q_rate"), &s.q_rate)?;
            non_negative(&format!("{field}.q_wheel"), s.q_wheel)?;
            positive(&format!("{field}.r"), s.r)?;
        }
        ControllerSpec::JumpUp(s) => {
            positive(&format!("{field}.edge_speed"), s.edge_speed)?;
            positive(&format!("{field}.corner_speed"), s.corner_speed)?;
            positive(&format!("{field}.spin_torque"), s.spin_torque)?;
            positive(&format!("{field}.catch_edge_deg"), s.catch_edge_deg)?;
            positive(&format!("{field}.catch_corner_deg"), s.catch_corner_deg)?;
            non_negative(&format!("{field}.hold_s"), s.hold_s)?;
            if !ControllerKind::FEEDBACK.contains(&s.catch) {
                return Err((
                    format!("{field}.catch"),
                    "must be a feedback controller: FuzzyPid, Pid or Lqr".into(),
                ));
            }
        }
    }
    Ok(())
}

/// Longest IMU latency a scene may give, s (the readings are queued step by step).
const MAX_LATENCY_S: f64 = 1.0;

/// IMUs inside the cube with sane figures, encoders, and an estimator in its stable range.
fn validate_sensing(s: &SensingSpec, params: &Params, dt: f64) -> Result<(), Violation> {
    if s.imus.is_empty() {
        return Err(("sensors.imus".into(), "needs at least one IMU".into()));
    }
    let model = Model::new(*params).map_err(|e| (format!("params.{}", e.field), e.rule))?;
    let side = model.side;
    for (k, imu) in s.imus.iter().enumerate() {
        let field = format!("sensors.imus[{k}]");
        finite3(&format!("{field}.position"), &imu.position)?;
        finite3(&format!("{field}.orientation_deg"), &imu.orientation_deg)?;
        let p = nalgebra::Vector3::from(imu.position);
        let inside = (0..3).all(|j| {
            let x = p.dot(&model.a.column(j));
            (-1e-6..=side + 1e-6).contains(&x)
        });
        if !inside {
            return Err((
                format!("{field}.position"),
                format!(
                    "({}, {}, {}) m is outside the cube (side {side:.4} m from the corner O along the wheel axes)",
                    p.x, p.y, p.z
                ),
            ));
        }
        if let Some(r) = imu.rate_hz {
            positive(&format!("{field}.rate_hz"), r)?;
        }
        if let Some(l) = imu.latency_s {
            non_negative(&format!("{field}.latency_s"), l)?;
            if l > MAX_LATENCY_S {
                return Err((
                    format!("{field}.latency_s"),
                    format!(
                        "must be at most {MAX_LATENCY_S} s, got {}",
                        crate::format::num(l)
                    ),
                ));
            }
        }
        for (name, axes) in [("gyro", &imu.gyro), ("accel", &imu.accel)] {
            let Some(a) = axes else { continue };
            let f = format!("{field}.{name}");
            non_negative(&format!("{f}.noise_density"), a.noise_density)?;
            non_negative(&format!("{f}.bias_walk"), a.bias_walk)?;
            finite3(&format!("{f}.bias"), &a.bias)?;
            finite3(&format!("{f}.scale_factor"), &a.scale_factor)?;
            finite3(&format!("{f}.misalignment"), &a.misalignment)?;
            // Infinite is the default of an axis given without a part's figures: no saturation.
            if a.range.is_nan() || a.range <= 0.0 {
                return Err((
                    format!("{f}.range"),
                    format!(
                        "must be positive (or absent: no saturation), got {}",
                        a.range
                    ),
                ));
            }
            non_negative(&format!("{f}.resolution"), a.resolution)?;
        }
    }
    if let Some(e) = &s.encoders {
        if e.counts_per_rev == 0 {
            return Err((
                "sensors.encoders.counts_per_rev".into(),
                "must be at least 1".into(),
            ));
        }
        match e.speed {
            SpeedFrom::Window(0) => {
                return Err((
                    "sensors.encoders.speed".into(),
                    "the window needs at least 1 step".into(),
                ));
            }
            SpeedFrom::EdgeTiming(t) => positive("sensors.encoders.speed", t)?,
            _ => {}
        }
    }
    let (kp, ki) = s.estimator.gains();
    // The correction's discrete pole 1 - kp dt stays inside the unit circle for kp dt < 2.
    if !(kp > 0.0 && kp * dt < 2.0) {
        return Err((
            "sensors.estimator".into(),
            format!(
                "the gain {kp} 1/s is outside the stable range: above 0 and below 2 / dt = {} 1/s",
                2.0 / dt
            ),
        ));
    }
    non_negative("sensors.estimator", ki)?;
    if let EstimatorSpec::MultiAccel { .. } = s.estimator {
        let positions: Vec<_> = s
            .imus
            .iter()
            .map(|i| nalgebra::Vector3::from(i.position))
            .collect();
        if estimator::intercept_weights(&positions).is_none() {
            return Err((
                "sensors.imus".into(),
                "the multi-accelerometer estimate needs at least four IMUs not in one plane".into(),
            ));
        }
    }
    Ok(())
}

/// The brake, and what a jump-up needs: the floor, a brake, a face to start from.
fn validate_jump(spec: &SceneSpec) -> Result<(), Violation> {
    if let Some(b) = &spec.actuator.brake {
        positive("actuator.brake.torque", b.torque)?;
        non_negative("actuator.brake.engage_s", b.engage_s)?;
    }
    let jumps = std::iter::once(&spec.controller)
        .chain(&spec.alternatives)
        .zip(
            std::iter::once("controller".to_string())
                .chain((0..spec.alternatives.len()).map(|k| format!("alternatives[{k}]"))),
        );
    for (c, field) in jumps {
        let ControllerSpec::JumpUp(j) = c else {
            continue;
        };
        if spec.actuator.brake.is_none() {
            return Err((
                field,
                "a jump-up needs wheel brakes: give actuator.brake (torque, engage_s)".into(),
            ));
        }
        if !spec.support.is_floating() {
            return Err((
                "support".into(),
                "a jump-up needs the floor: Floor(friction: .., restitution: ..)".into(),
            ));
        }
        match spec.initial.pose {
            Pose::Face(w) if w != j.edge => {}
            _ => {
                return Err((
                    "initial.pose".into(),
                    format!(
                        "a jump-up onto edge {} starts lying on a face beside it: Face(B) or Face(C) for edge A, and so on",
                        j.edge.name()
                    ),
                ));
            }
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

/// Why a start on the floor cannot be simulated: a vertex inside the floor (the contact
/// would eject the cube with energy from nowhere), or a speed past the engine's cap.
fn floor_start(spec: &SceneSpec, model: &Model, initial: &CubeState) -> Option<Violation> {
    if !matches!(spec.support, Support::Floor(_)) {
        return None;
    }
    let lowest = initial.vertex_heights(model)[0];
    if lowest < -1e-9 {
        let init = &spec.initial;
        let field = if init.position[2] < 0.0 {
            "initial.position"
        } else if init.attitude_deg != [0.0; 3] {
            "initial.attitude_deg"
        } else {
            "initial.pose"
        };
        return Some((
            field.into(),
            format!(
                "starts the cube {} m inside the floor (its lowest vertex at z = {} m); raise \
                 initial.position's z by that much or turn the cube out of the floor",
                crate::format::num(-lowest),
                crate::format::num(lowest)
            ),
        ));
    }
    let cap = crate::plant::rapier::max_linear_speed();
    let speed = model
        .vertices_body()
        .iter()
        .map(|v| (initial.velocity + initial.q * initial.omega.cross(v)).norm())
        .fold(0.0, f64::max);
    (spec.plant == PlantKind::Rapier && (speed.is_nan() || speed > cap)).then(|| {
        let field = if initial.velocity.norm() * 2.0 > speed {
            "initial.velocity"
        } else {
            "initial.body_rates"
        };
        (
            field.into(),
            format!(
                "moves a point of the cube at {} m/s, past the {} m/s the Rapier engine lets \
                 any body reach; the run would not reproduce it",
                crate::format::num(speed),
                crate::format::num(cap)
            ),
        )
    })
}

/// Valid settings outside the range where a step means much, as (field, rule).
fn warnings(spec: &SceneSpec, model: &Model) -> Vec<Violation> {
    let p = &spec.params;
    let mut out = Vec::new();
    if spec.plant == PlantKind::Rapier {
        let cap = crate::plant::rapier::max_linear_speed();
        for (k, d) in spec.disturbances.iter().enumerate() {
            let kick = match d {
                DisturbanceSpec::Push {
                    force, duration, ..
                } => crate::format::norm3(force) * duration,
                DisturbanceSpec::Impulse { impulse, .. } => crate::format::norm3(impulse),
                _ => continue,
            };
            let dv = kick / p.m;
            if dv.is_nan() || dv > cap {
                out.push((
                    format!("disturbances[{k}]"),
                    format!(
                        "changes the cube's speed by {} m/s, past the {} m/s the Rapier \
                         engine lets any body reach; the run will not reproduce it",
                        crate::format::num(dv),
                        crate::format::num(cap)
                    ),
                ));
            }
        }
    }
    if p.kb > 0.0 {
        let tau = p.iw * p.rm / (p.kt * p.kb);
        if spec.dt > tau {
            out.push((
                "dt".into(),
                format!(
                    "{} s is longer than the motor's electrical-mechanical time constant \
                     Iw Rm / (Kt Kb) = {} s, so the step does not resolve the back-EMF \
                     braking and the results mean little; use dt below {}",
                    spec.dt,
                    crate::format::num(tau),
                    crate::format::num(tau / 10.0)
                ),
            ));
        }
    }
    // With the step too long for the motor, the one-step probe of the plant would disagree for
    // that reason alone.
    if spec.plant == PlantKind::Rapier && out.is_empty() {
        out.extend(crate::plant::rapier_fidelity(model, spec.dt, spec.substeps));
    }
    out
}

/// A token of RON text, by what locating a field needs: comments, strings and spaces are
/// skipped, so a key inside them is never matched.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Token<'a> {
    Open,
    Close,
    Comma,
    Colon,
    Word(&'a str),
    Text,
}

/// The tokens of `text` with their byte offsets.
fn tokens(text: &str) -> Vec<(usize, Token<'_>)> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let delimiter = |b: u8| b"()[]{},:\"'".contains(&b) || b.is_ascii_whitespace();
    while i < bytes.len() {
        let b = bytes[i];
        let next = bytes.get(i + 1).copied();
        if b.is_ascii_whitespace() {
            i += 1;
        } else if b == b'/' && next == Some(b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if b == b'/' && next == Some(b'*') {
            // Block comments nest in RON.
            let mut depth = 0;
            while i < bytes.len() {
                if bytes[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if bytes[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b == b'"' || b == b'\'' {
            let start = i;
            i += 1;
            while i < bytes.len() && bytes[i] != b {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push((start, Token::Text));
        } else if b == b'r' && matches!(next, Some(b'"') | Some(b'#')) {
            let start = i;
            let hashes = bytes[i + 1..].iter().take_while(|c| **c == b'#').count();
            i += 1 + hashes;
            if bytes.get(i) == Some(&b'"') {
                let mut close = vec![b'"'];
                close.extend(std::iter::repeat_n(b'#', hashes));
                i += 1;
                while i < bytes.len() && !bytes[i..].starts_with(&close) {
                    i += 1;
                }
                i += close.len();
                out.push((start, Token::Text));
            } else {
                out.push((start, Token::Word(&text[start..i])));
            }
        } else if b"([{".contains(&b) {
            out.push((i, Token::Open));
            i += 1;
        } else if b")]}".contains(&b) {
            out.push((i, Token::Close));
            i += 1;
        } else if b == b',' {
            out.push((i, Token::Comma));
            i += 1;
        } else if b == b':' {
            out.push((i, Token::Colon));
            i += 1;
        } else {
            let start = i;
            while i < bytes.len()
                && !delimiter(bytes[i])
                && !bytes[i..].starts_with(b"//")
                && !bytes[i..].starts_with(b"/*")
            {
                i += 1;
            }
            out.push((start, Token::Word(&text[start..i])));
        }
    }
    out
}

/// Index of the opening bracket of the value that starts at token `i` (`(..)`, `[..]`,
/// `Name(..)`), if it is a compound value.
fn body_of(tokens: &[(usize, Token)], i: usize) -> Option<usize> {
    match tokens.get(i)?.1 {
        Token::Open => Some(i),
        Token::Word(_) if tokens.get(i + 1)?.1 == Token::Open => Some(i + 1),
        _ => None,
    }
}

/// The entries at the top level of the compound whose opening bracket is token `open`:
/// the token index where each comma-separated entry starts.
fn entries(tokens: &[(usize, Token)], open: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut depth = 0;
    let mut start = Some(open + 1);
    for (k, (_, t)) in tokens.iter().enumerate().skip(open + 1) {
        if depth == 0
            && let Some(s) = start.take()
            && *t != Token::Close
        {
            out.push(s);
        }
        match t {
            Token::Open => depth += 1,
            Token::Close if depth == 0 => break,
            Token::Close => depth -= 1,
            Token::Comma if depth == 0 => start = Some(k + 1),
            _ => {}
        }
    }
    out
}

/// Line (1-based) on which a field path such as `alternatives[1].kp[0]` is written: the
/// line of its key, or of the list or tuple element it indexes. `None` when the field is not
/// in the text (it kept its default).
pub fn locate_field(text: &str, field: &str) -> Option<usize> {
    let tokens = tokens(text);
    // Skip inner attributes such as `#![enable(implicit_some)]`.
    let mut value = 0;
    while let Some((_, Token::Word(w))) = tokens.get(value)
        && w.starts_with('#')
    {
        value = close_of(&tokens, body_of(&tokens, value)?)? + 1;
    }
    let mut written = value;
    for segment in field.split('.') {
        let (name, indices) = match segment.find('[') {
            Some(b) => (&segment[..b], &segment[b..]),
            None => (segment, ""),
        };
        if !name.is_empty() {
            let open = body_of(&tokens, value)?;
            written = entries(&tokens, open).into_iter().find(|&e| {
                tokens.get(e).map(|t| t.1) == Some(Token::Word(name))
                    && tokens.get(e + 1).map(|t| t.1) == Some(Token::Colon)
            })?;
            value = written + 2;
        }
        for index in indices.split(['[', ']']).filter(|x| !x.is_empty()) {
            let k: usize = index.parse().ok()?;
            let open = body_of(&tokens, value)?;
            written = *entries(&tokens, open).get(k)?;
            value = written;
        }
    }
    let offset = tokens.get(written)?.0;
    Some(text[..offset].matches('\n').count() + 1)
}

/// Index of the bracket that closes the one at token `open`.
fn close_of(tokens: &[(usize, Token)], open: usize) -> Option<usize> {
    let mut depth = 0;
    for (k, (_, t)) in tokens.iter().enumerate().skip(open) {
        match t {
            Token::Open => depth += 1,
            Token::Close => {
                depth -= 1;
                if depth == 0 {
                    return Some(k);
                }
            }
            _ => {}
        }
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

    #[test]
    fn locate_follows_list_and_tuple_indices() {
        let text = "#![enable(implicit_some)]\n(\n  alternatives: [\n    Pid(kp: (1.0, 1.0, 1.0)),\n    Lqr(\n      r: 0.0,\n    ),\n  ],\n  initial: (attitude_deg: (\n    1.0,\n    NaN,\n    0.0)),\n)";
        assert_eq!(locate_field(text, "alternatives[1].r"), Some(6));
        assert_eq!(locate_field(text, "alternatives[1]"), Some(5));
        assert_eq!(locate_field(text, "alternatives[0].kp[0]"), Some(4));
        assert_eq!(locate_field(text, "initial.attitude_deg[1]"), Some(11));
        assert_eq!(locate_field(text, "alternatives[2]"), None);
    }

    #[test]
    fn locate_ignores_keys_in_comments_and_strings() {
        let text = "(\n  /* dt: 1.0,\n  /* nested */ dt: 2.0 */\n  name: \"dt: 3\",\n  // dt: 4\n  dt: 0.001,\n)";
        assert_eq!(locate_field(text, "dt"), Some(6));
    }
}
