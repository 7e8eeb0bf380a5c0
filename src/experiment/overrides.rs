//! `--set PATH=VALUE`: any scene field from the command line. The path is a sweep's
//! (`params.rm`, `initial.attitude_deg`, `controller.q_wheel`, `disturbances[0].start`), the
//! value is RON (`1.7`, `(1.0, 0.0, 0.0)`, `Some(10.0)`, `Exact`), and the scene so set is
//! checked as a scene file is. The scene keeps what was set ([`Scene::set`]), so that every
//! output can say it.

use crate::scene::{Scene, SceneError};

use super::sweep::path;

/// One `--set`: the path and the value as typed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    /// The field's path.
    pub path: String,
    /// Its value, RON.
    pub value: String,
}

impl std::fmt::Display for Override {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.path, self.value)
    }
}

impl std::str::FromStr for Override {
    type Err = String;

    /// `PATH=VALUE`, the first `=` splitting them.
    fn from_str(arg: &str) -> Result<Self, String> {
        let Some((p, v)) = arg.split_once('=') else {
            return Err(format!(
                "{arg:?} is not PATH=VALUE (for example params.rm=1.7)"
            ));
        };
        let (p, v) = (p.trim(), v.trim());
        if p.is_empty() || v.is_empty() {
            return Err(format!("{arg:?}: both a path and a value are needed"));
        }
        path::normalise(p).map_err(|e| format!("{arg:?}: {e}"))?;
        Ok(Self {
            path: p.to_string(),
            value: v.to_string(),
        })
    }
}

/// `scene` with every override set in order, validated again; none: the scene itself.
pub fn apply(scene: Scene, set: &[Override]) -> Result<Scene, SceneError> {
    if set.is_empty() {
        return Ok(scene);
    }
    let refused = |o: &Override, rule: String| SceneError::Option {
        option: format!("--set {o}:"),
        rule,
    };
    let mut json = path::scene_json(scene.spec()).map_err(|e| scene.error_at("", e.to_string()))?;
    for o in set {
        let norm = path::normalise(&o.path).map_err(|e| refused(o, e))?;
        let value = path::ron_value(&o.value).map_err(|e| refused(o, e))?;
        path::set_value(&mut json, &norm, value).map_err(|e| refused(o, e))?;
    }
    let last = &set[set.len() - 1];
    let spec = serde_json::from_value(json).map_err(|e| {
        let culprit = set
            .iter()
            .find(|o| e.to_string().contains(&o.value))
            .unwrap_or(last);
        refused(culprit, e.to_string())
    })?;
    let built = crate::scene::from_spec(spec, scene.text(), scene.source()).map_err(|e| {
        let text = e.to_string();
        let culprit = set
            .iter()
            .find(|o| path::normalise(&o.path).is_ok_and(|p| text.contains(&format!("`{p}"))))
            .unwrap_or(last);
        refused(culprit, text)
    })?;
    Ok(built.with_set(
        set.iter()
            .map(|o| (o.path.clone(), o.value.clone()))
            .collect(),
    ))
}
