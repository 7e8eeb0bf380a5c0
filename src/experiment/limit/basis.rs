//! What a limit was computed for, and how a scene differs from it.

use crate::control::ControllerKind;
use crate::scene::Scene;

/// What a limit was computed for: the fields of the scene that set it, by path, as the scene
/// writes them (the true cube's parameters with its supply `v_max` and current limit `i_max`,
/// the model the tail's LQR is designed for and its settings, the step, the duration, the
/// start, the PWM, and the push but for its magnitude and direction; the search runs on the
/// exact plant with the true state, no sensing and no delay, whatever the sweep's plant).
pub type Basis = std::collections::BTreeMap<String, serde_json::Value>;

/// The basis of `scene`'s limit for push `push` (a disturbance index).
pub fn basis(scene: &Scene, push: usize) -> Basis {
    let spec = scene.spec();
    let mut out = Basis::new();
    let mut put = |prefix: &str, v: serde_json::Value| flatten(prefix, v, &mut out);
    put(
        "params",
        serde_json::to_value(scene.truth.params).unwrap_or_default(),
    );
    // The tail after the pieces: the scene's LQR, designed for the model it believes.
    put(
        "belief",
        serde_json::to_value(scene.model.params).unwrap_or_default(),
    );
    put(
        "lqr",
        serde_json::to_value(scene.controller_spec(Some(ControllerKind::Lqr))).unwrap_or_default(),
    );
    put("dt", spec.dt.into());
    put("duration", spec.duration.into());
    put(
        "initial",
        serde_json::to_value(spec.initial).unwrap_or_default(),
    );
    put(
        "actuator.pwm_levels",
        serde_json::to_value(spec.actuator.pwm_levels).unwrap_or_default(),
    );
    if let Some(crate::sim::DisturbanceSpec::Push {
        start,
        duration,
        frame,
        at,
        ..
    }) = spec.disturbances.get(push)
    {
        let d = format!("disturbances[{push}]");
        put(&format!("{d}.start"), (*start).into());
        put(&format!("{d}.duration"), (*duration).into());
        put(
            &format!("{d}.frame"),
            serde_json::to_value(frame).unwrap_or_default(),
        );
        put(
            &format!("{d}.at"),
            serde_json::to_value(at).unwrap_or_default(),
        );
    }
    out
}

/// `v`'s leaves under `prefix` (objects by field; arrays and others whole).
fn flatten(prefix: &str, v: serde_json::Value, out: &mut Basis) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                flatten(&format!("{prefix}.{k}"), v, out);
            }
        }
        v => {
            out.insert(prefix.to_string(), v);
        }
    }
}

/// The fields where `found` (what a limit was computed for) differs from `wanted` (the scene
/// it is put to), numbers to 1 part in 10^9, the true cube's first.
pub fn differs(found: &Basis, wanted: &Basis) -> Result<(), String> {
    fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        use serde_json::Value;
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
                _ => x == y,
            },
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
            }
            (a, b) => a == b,
        }
    }
    let text = |v: Option<&serde_json::Value>| {
        v.map(|v| v.to_string())
            .unwrap_or_else(|| "(not set)".into())
    };
    let mut keys: Vec<&String> = found.keys().chain(wanted.keys()).collect();
    keys.sort_by_key(|k| (!k.starts_with("params."), k.as_str()));
    keys.dedup();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| !matches!((found.get(*k), wanted.get(*k)), (Some(a), Some(b)) if same(a, b)))
        .map(|k| {
            format!(
                "`{k}` = {} (the scene: {})",
                text(found.get(k)),
                text(wanted.get(k))
            )
        })
        .collect();
    match differing.len() {
        0 => Ok(()),
        n => Err(format!(
            "it was computed for {}{}",
            differing[..n.min(4)].join(", "),
            if n > 4 {
                format!(" and {} more", n - 4)
            } else {
                String::new()
            }
        )),
    }
}
