//! Reading scenes and rule files: RON with the scene's extensions, validated and compiled.

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use ron::extensions::Extensions;
use serde::Serialize;

use crate::control::ControllerSpec;
use crate::control::fuzzy::{self, FuzzyEngine, RuleBase};
use crate::model::{CubeState, Model, frames};

use super::validate::{floor_start, validate_params, warnings};
use super::*;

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

pub(crate) fn ron_options() -> ron::Options {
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
pub(crate) fn field_before(text: &str, line: usize, col: usize) -> Option<String> {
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
pub(crate) fn build(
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
    validate(&spec).map_err(|Violation { field, rule }| match duration {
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
        validate_params(&params).map_err(|Violation { field, rule }| {
            let field = field.replacen("params.", "true_params.", 1);
            invalid(&field, rule)
        })?;
        Model::new(params).map_err(|e| invalid(&format!("true_params.{}", e.field), e.rule))?
    };
    let initial = initial_state(&spec.initial, &model);
    if let Some(Violation { field, rule }) = floor_start(&spec, &truth, &initial)
        .or_else(|| super::validate::controller::walk_start(&spec, &model, &initial))
    {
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
        .map(
            |Violation { field, rule }| match locate_field(text, &field) {
                Some(line) => format!("{source}:{line}: field `{field}`: {rule}"),
                None => format!("{source}: field `{field}` (default value): {rule}"),
            },
        )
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
        set: Vec::new(),
    })
}

/// The state `init` starts from, its pose's attitude that of `model`.
pub(crate) fn initial_state(init: &InitialSpec, model: &Model) -> CubeState {
    let angles = Vector3::from(init.attitude_deg).map(frames::to_rad);
    let posed = init.pose.attitude(model) * frames::quat_from_angles(&angles);
    // No product at all without a yaw: the attitude is bit for bit the pose's.
    let q = match init.yaw_deg {
        0.0 => posed,
        yaw => UnitQuaternion::from_axis_angle(&Vector3::z_axis(), frames::to_rad(yaw)) * posed,
    };
    CubeState {
        t: 0.0,
        q,
        position: Vector3::from(init.position),
        velocity: Vector3::from(init.velocity),
        omega: Vector3::from(init.body_rates),
        wheel_speed: Vector3::from(init.wheel_speeds),
        wheel_angle: Vector3::zeros(),
    }
}

/// The angles (alpha, beta, gamma), rad, that under `init`'s pose and yaw give the attitude `q`:
/// the inverse of [`initial_state`]'s composition (yaw about the vertical, then the pose, then
/// the angles), so that a start set from them is `q` again, to rounding.
pub fn start_angles(init: &InitialSpec, model: &Model, q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let posed = match init.yaw_deg {
        0.0 => *q,
        yaw => {
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), frames::to_rad(yaw)).inverse() * q
        }
    };
    frames::angles_from_quat(&(init.pose.attitude(model).inverse() * posed))
}

/// `path` relative to the folder of the scene `source` (absolute paths stay as they are).
pub(crate) fn resolve_relative(source: &str, path: &str) -> PathBuf {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Pose, Wheel};

    #[test]
    fn start_angles_invert_the_start_under_every_pose_and_yaw() {
        let model = parse(DEFAULT_SCENE, "test").unwrap().truth.clone();
        let poses = [
            Pose::Corner,
            Pose::Edge(Wheel::B, 7.5),
            Pose::Face(Wheel::C),
        ];
        for pose in poses {
            for yaw_deg in [0.0, 33.0, -120.0] {
                let init = InitialSpec {
                    pose,
                    attitude_deg: [4.0, -11.0, 25.0],
                    yaw_deg,
                    ..InitialSpec::default()
                };
                let q = initial_state(&init, &model).q;
                let back = start_angles(&init, &model, &q).map(frames::to_deg);
                let err = (back - Vector3::from(init.attitude_deg)).amax();
                assert!(
                    err < 1e-9,
                    "{pose:?}, yaw {yaw_deg}: {back:?} ({err:e} deg off)"
                );
            }
        }
    }
}
