//! Setting a scene field by its path, on the scene's serialised form: the typed scene is
//! written to a JSON value, the field is set there, and the value is read back (and validated)
//! as a scene, so every field a scene has can be swept without a list of them here.

use serde_json::Value;

/// One step of a path.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Field(String),
    Index(usize),
}

fn parse(path: &str) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    for segment in path.split('.') {
        if segment.is_empty() {
            return Err(format!("empty segment in {path:?}"));
        }
        let (name, rest) = match segment.find('[') {
            Some(b) => (&segment[..b], &segment[b..]),
            None => (segment, ""),
        };
        if let Ok(k) = name.parse::<usize>() {
            steps.push(Step::Index(k));
        } else if !name.is_empty() {
            steps.push(Step::Field(name.to_string()));
        }
        for index in rest.split(['[', ']']).filter(|x| !x.is_empty()) {
            let k = index
                .parse::<usize>()
                .map_err(|_| format!("{index:?} in {path:?} is not an index"))?;
            steps.push(Step::Index(k));
        }
    }
    Ok(steps)
}

/// Whether `node` is an enum variant's wrapper (`{"Push": {...}}`) that `next` looks inside.
fn is_variant(node: &Value, next: &Step) -> bool {
    match (node, next) {
        (Value::Object(map), Step::Field(f)) if map.len() == 1 && !map.contains_key(f) => map
            .keys()
            .next()
            .is_some_and(|k| k.starts_with(|c: char| c.is_ascii_uppercase())),
        (Value::Object(map), Step::Index(_)) => map.len() == 1,
        _ => false,
    }
}

/// A number as JSON: an integer when it is one (integer fields refuse floats).
fn number(v: f64) -> Value {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        if v >= 0.0 {
            Value::from(v as u64)
        } else {
            Value::from(v as i64)
        }
    } else {
        serde_json::Number::from_f64(v)
            .map(Value::Number)
            .unwrap_or(Value::Null)
    }
}

fn as_vector(node: &Value) -> Option<[f64; 3]> {
    match node {
        Value::Array(a) if a.len() == 3 => {
            let v: Vec<f64> = a.iter().filter_map(Value::as_f64).collect();
            (v.len() == 3).then(|| [v[0], v[1], v[2]])
        }
        _ => None,
    }
}

/// Sets the field at `path` in `root` to `value`.
pub fn set(root: &mut Value, path: &str, value: f64) -> Result<(), String> {
    let steps = parse(path)?;
    if steps.is_empty() {
        return Err("an empty path".into());
    }
    set_at(root, &steps, path, value)
}

fn set_at(node: &mut Value, steps: &[Step], path: &str, value: f64) -> Result<(), String> {
    let Some((step, rest)) = steps.split_first() else {
        return match node {
            Value::Number(_) | Value::Null => {
                *node = number(value);
                Ok(())
            }
            _ => Err(format!("`{path}` is not a number")),
        };
    };
    if is_variant(node, step)
        && let Value::Object(map) = node
        && let Some(inner) = map.values_mut().next()
    {
        return set_at(inner, steps, path, value);
    }
    match (step, node) {
        (Step::Field(f), node) if rest.is_empty() && (f == "magnitude" || f == "azimuth_deg") => {
            let v =
                as_vector(node).ok_or_else(|| format!("`{path}`: `.{f}` needs a three-vector"))?;
            let out = if f == "magnitude" {
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if n == 0.0 {
                    return Err(format!("`{path}`: the vector is zero, it has no direction"));
                }
                v.map(|x| x * value / n)
            } else {
                let h = v[0].hypot(v[1]);
                let (s, c) = crate::model::frames::to_rad(value).sin_cos();
                [h * c, h * s, v[2]]
            };
            *node = Value::Array(out.iter().map(|x| number(*x)).collect());
            Ok(())
        }
        (Step::Field(f), Value::Object(map)) => match map.get_mut(f) {
            Some(child) => set_at(child, rest, path, value),
            None => Err(format!("`{path}`: no field `{f}` there")),
        },
        (Step::Index(i), Value::Array(a)) => {
            let n = a.len();
            match a.get_mut(*i) {
                Some(child) => set_at(child, rest, path, value),
                None => Err(format!("`{path}`: index {i} of a list of {n}")),
            }
        }
        (Step::Field(f), _) => Err(format!("`{path}`: `{f}` is not inside a structure")),
        (Step::Index(i), _) => Err(format!("`{path}`: [{i}] is not inside a list or tuple")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn sets_fields_elements_variants_and_vector_parts() {
        let mut v = json!({
            "initial": {"attitude_deg": [1.0, 2.0, 3.0]},
            "disturbances": [{"Push": {"start": 1.0, "force": [3.0, 4.0, 0.0]}}],
            "sensor": {"attitude": {"delay_steps": 0}},
            "true_params": {"m": null},
        });
        set(&mut v, "initial.attitude_deg.1", 7.5).unwrap();
        set(&mut v, "disturbances[0].start", 2.0).unwrap();
        set(&mut v, "disturbances[0].force.magnitude", 10.0).unwrap();
        set(&mut v, "sensor.attitude.delay_steps", 3.0).unwrap();
        set(&mut v, "true_params.m", 1.5).unwrap();
        assert_eq!(v["initial"]["attitude_deg"][1], json!(7.5));
        assert_eq!(v["disturbances"][0]["Push"]["start"], json!(2));
        assert_eq!(v["disturbances"][0]["Push"]["force"], json!([6, 8, 0]));
        assert_eq!(v["sensor"]["attitude"]["delay_steps"], json!(3));
        assert_eq!(v["true_params"]["m"], json!(1.5));
        set(&mut v, "disturbances[0].force.azimuth_deg", 90.0).unwrap();
        let f = &v["disturbances"][0]["Push"]["force"];
        assert!(
            f[0].as_f64().unwrap().abs() < 1e-12 && (f[1].as_f64().unwrap() - 10.0).abs() < 1e-12
        );
        assert!(
            set(&mut v, "initial.nope", 1.0)
                .unwrap_err()
                .contains("no field `nope`")
        );
        assert!(
            set(&mut v, "disturbances[3].start", 1.0)
                .unwrap_err()
                .contains("list of 1")
        );
        assert!(set(&mut v, "initial", 1.0).is_err());
    }
}
