//! Setting a scene field by its path, on the scene's serialised form: the typed scene is
//! written to a JSON value, the field is set there, and the value is read back (and validated)
//! as a scene, so every field a scene has can be swept without a list of them here.

use serde_json::Value;

use super::spec::AxisValue;

/// A scene's spec as the paths address it: every field there, the ones its written form leaves
/// out at their defaults (`precision`, `saturation`) too, so that they can be read and set.
pub fn scene_json(spec: &crate::scene::SceneSpec) -> Result<Value, serde_json::Error> {
    let mut json = serde_json::to_value(spec)?;
    if let Value::Object(map) = &mut json {
        for (field, value) in [
            ("precision", serde_json::to_value(spec.precision)?),
            ("saturation", serde_json::to_value(spec.saturation)?),
        ] {
            map.entry(field).or_insert(value);
        }
    }
    Ok(json)
}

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

/// The path in one spelling: fields after dots, elements and tuple parts in brackets
/// (`initial.attitude_deg.0` and `initial.attitude_deg[0]` are both `initial.attitude_deg[0]`),
/// so that two spellings of one field are seen to be one.
pub fn normalise(path: &str) -> Result<String, String> {
    let steps = parse(path)?;
    if steps.is_empty() {
        return Err("an empty path".into());
    }
    let mut out = String::new();
    for step in steps {
        match step {
            Step::Field(f) if out.is_empty() => out.push_str(&f),
            Step::Field(f) => {
                out.push('.');
                out.push_str(&f);
            }
            Step::Index(k) => out.push_str(&format!("[{k}]")),
        }
    }
    Ok(out)
}

/// Whether setting normalised paths `a` and `b` would write the same field: one is the
/// other or lies inside it. A vector's `.magnitude` and `.azimuth_deg` are two parts of it
/// that commute (a length and a turn), so they may be swept together.
pub fn overlap(a: &str, b: &str) -> bool {
    let parts = |p: &str| -> (String, Option<String>) {
        match p.rsplit_once('.') {
            Some((head, last)) if last == "magnitude" || last == "azimuth_deg" => {
                (head.to_string(), Some(last.to_string()))
            }
            _ => (p.to_string(), None),
        }
    };
    let ((ha, la), (hb, lb)) = (parts(a), parts(b));
    if ha == hb {
        return la == lb || la.is_none() || lb.is_none();
    }
    let inside = |outer: &str, inner: &str| {
        inner.starts_with(outer) && matches!(inner.as_bytes().get(outer.len()), Some(b'.' | b'['))
    };
    inside(a, b) || inside(b, a)
}

/// What a field holds, as its value in the base scene shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A whole number (a count, a number of steps): fractions are refused when read back.
    Integer,
    /// A real number.
    Real,
    /// A vector (a list of numbers) of this length.
    Vector(usize),
    /// An absent optional value: numbers and vectors are both tried.
    Unset,
}

/// The kind of the field at `path` in `root`.
pub fn kind(root: &Value, path: &str) -> Result<FieldKind, String> {
    Ok(match get(root, path)? {
        Value::Number(n) if n.is_f64() => FieldKind::Real,
        Value::Number(_) => FieldKind::Integer,
        Value::Null => FieldKind::Unset,
        Value::Array(a) if a.iter().all(Value::is_number) => FieldKind::Vector(a.len()),
        _ => return Err(format!("`{path}` is not a number or a vector of numbers")),
    })
}

/// The value of the field at `path` in `root` (a vector's `.magnitude` and `.azimuth_deg`
/// computed from it).
pub fn get(root: &Value, path: &str) -> Result<Value, String> {
    let steps = parse(path)?;
    let mut node = root;
    for (k, step) in steps.iter().enumerate() {
        if is_variant(node, step)
            && let Value::Object(map) = node
            && let Some(inner) = map.values().next()
        {
            node = inner;
        }
        let last = k + 1 == steps.len();
        node = match (step, node) {
            (Step::Field(f), n) if last && (f == "magnitude" || f == "azimuth_deg") => {
                let v =
                    as_vector(n).ok_or_else(|| format!("`{path}`: `.{f}` needs a three-vector"))?;
                let x = if f == "magnitude" {
                    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
                } else {
                    crate::model::frames::to_deg(v[1].atan2(v[0]))
                };
                // Always a real, even when whole: the kind of the field is real.
                return Ok(serde_json::Number::from_f64(x)
                    .map(Value::Number)
                    .unwrap_or(Value::Null));
            }
            (Step::Field(f), Value::Object(map)) => map
                .get(f)
                .ok_or_else(|| format!("`{path}`: no field `{f}` there"))?,
            (Step::Index(i), Value::Array(a)) => a
                .get(*i)
                .ok_or_else(|| format!("`{path}`: index {i} of a list of {}", a.len()))?,
            _ => return Err(format!("`{path}`: no such field")),
        };
    }
    Ok(node.clone())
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

/// A choice's name as the scene writes it (`RapierRigid`), also when given as the command line
/// writes it (`rapier-rigid`: lower case, words joined by hyphens).
fn choice_name(name: &str) -> String {
    if name.chars().any(|c| c.is_ascii_uppercase()) {
        return name.to_string();
    }
    name.split('-')
        .map(|word| {
            let mut c = word.chars();
            c.next()
                .map(|first| first.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// Sets the field at `path` in `root` to any JSON `value` (what `--set` writes); a field that
/// is absent where the structure could hold it (an optional one the scene left out) is added
/// for the scene's validation to judge, unless its name is near one that is there.
pub fn set_value(root: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let steps = parse(path)?;
    if steps.is_empty() {
        return Err("an empty path".into());
    }
    let mut node = root;
    let mut at = String::new();
    for (k, step) in steps.iter().enumerate() {
        let variant = match &*node {
            Value::Object(map) if is_variant(node, step) => map.keys().next().cloned(),
            _ => None,
        };
        if let Some(v) = variant {
            node = node
                .get_mut(v.as_str())
                .ok_or_else(|| format!("`{path}`: no variant `{v}`"))?;
        }
        let last = k + 1 == steps.len();
        node = match (step, node) {
            (Step::Field(f), Value::Object(map)) => {
                if !map.contains_key(f) {
                    let near = nearest(f, map.keys().map(String::as_str));
                    match near {
                        Some(n) => {
                            return Err(format!(
                                "no field `{f}` in {}; did you mean `{n}`?",
                                if at.is_empty() { "the scene" } else { &at }
                            ));
                        }
                        None if last => {
                            map.insert(f.clone(), Value::Null);
                        }
                        None => {
                            let known: Vec<&str> = map.keys().map(String::as_str).collect();
                            return Err(format!(
                                "no field `{f}` in {}: it has {}",
                                if at.is_empty() { "the scene" } else { &at },
                                known.join(", ")
                            ));
                        }
                    }
                }
                map.get_mut(f)
                    .ok_or_else(|| format!("`{path}`: no field `{f}` there"))?
            }
            (Step::Index(i), Value::Array(a)) => {
                let n = a.len();
                a.get_mut(*i)
                    .ok_or_else(|| format!("`{path}`: index {i} of a list of {n}"))?
            }
            (Step::Field(f), _) => {
                return Err(format!("`{path}`: `{f}` is not inside a structure"));
            }
            (Step::Index(i), _) => {
                return Err(format!("`{path}`: [{i}] is not inside a list or tuple"));
            }
        };
        match step {
            Step::Field(f) if at.is_empty() => at.push_str(f),
            Step::Field(f) => {
                at.push('.');
                at.push_str(f);
            }
            Step::Index(i) => at.push_str(&format!("[{i}]")),
        }
    }
    *node = value;
    Ok(())
}

/// The name among `names` within two edits of `name` (a typing slip), nearest first.
fn nearest<'a>(name: &str, names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    names
        .map(|n| (edits(name, n), n))
        .filter(|(d, _)| *d > 0 && *d <= 2)
        .min()
        .map(|(_, n)| n)
}

/// Levenshtein distance between two names.
fn edits(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let here = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(here + 1);
            prev = here;
        }
    }
    row[b.len()]
}

/// A value as `--set` writes it, RON, as JSON: numbers, vectors and tuples, structures,
/// `Some(x)` (as x), `None`, strings, and a bare name for a choice (`Exact`, `rapier-rigid`).
pub fn ron_value(text: &str) -> Result<Value, String> {
    let t = text.trim();
    let name = t.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && t.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if name && !matches!(t, "true" | "false" | "None" | "inf" | "NaN") {
        return Ok(Value::String(choice_name(t)));
    }
    let v: ron::Value = ron::from_str(t).map_err(|e| format!("{t:?} is not a value: {e}"))?;
    if !finite(&v) {
        return Err(format!("{t:?}: every number must be finite"));
    }
    serde_json::to_value(&v).map_err(|e| format!("{t:?} cannot be a field's value: {e}"))
}

/// Whether every number in `v` is finite (JSON, where the scene is set, has no NaN).
fn finite(v: &ron::Value) -> bool {
    match v {
        ron::Value::Number(n) => n.into_f64().is_finite(),
        ron::Value::Seq(items) => items.iter().all(finite),
        ron::Value::Map(map) => map.iter().all(|(k, v)| finite(k) && finite(v)),
        ron::Value::Option(Some(inner)) => finite(inner),
        _ => true,
    }
}

/// Sets the field at `path` in `root` to `value`.
pub fn set(root: &mut Value, path: &str, value: &AxisValue) -> Result<(), String> {
    let steps = parse(path)?;
    if steps.is_empty() {
        return Err("an empty path".into());
    }
    set_at(root, &steps, path, value)
}

fn set_at(node: &mut Value, steps: &[Step], path: &str, value: &AxisValue) -> Result<(), String> {
    let Some((step, rest)) = steps.split_first() else {
        return match (value, &*node) {
            (AxisValue::Number(v), Value::Number(_) | Value::Null) => {
                *node = number(*v);
                Ok(())
            }
            (AxisValue::Number(_), _) => Err(format!("`{path}` is not a number")),
            (AxisValue::Vector(v), Value::Array(a)) if a.len() != v.len() => Err(format!(
                "`{path}` is a vector of {}, not of {}",
                a.len(),
                v.len()
            )),
            (AxisValue::Vector(v), Value::Array(_) | Value::Null) => {
                *node = Value::Array(v.iter().map(|x| number(*x)).collect());
                Ok(())
            }
            (AxisValue::Vector(_), _) => Err(format!("`{path}` is not a vector")),
            (AxisValue::Name(n), _)
                if !n
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') =>
            {
                Err(format!("`{path}`: {n:?} is not the name of a choice"))
            }
            (AxisValue::Name(n), Value::String(_) | Value::Null) => {
                *node = Value::String(choice_name(n));
                Ok(())
            }
            (AxisValue::Name(n), Value::Object(m)) if m.len() == 1 => Err(format!(
                "`{path}` is a choice with settings ({}); set its fields by path, not the name {n}",
                m.keys().next().map(String::as_str).unwrap_or_default()
            )),
            (AxisValue::Name(n), _) => Err(format!(
                "`{path}` takes a number or a vector, not the name {n}"
            )),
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
            let AxisValue::Number(value) = *value else {
                return Err(format!("`{path}`: `.{f}` takes a number"));
            };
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
    fn fields_written_out_at_their_defaults_are_read_and_set() {
        let spec = crate::scene::SceneSpec::default();
        let mut v = scene_json(&spec).unwrap();
        assert_eq!(get(&v, "saturation").unwrap(), json!("Scale"));
        assert_eq!(get(&v, "precision").unwrap(), json!("F64"));
        set(&mut v, "saturation", &AxisValue::Name("TiltFirst".into())).unwrap();
        let back: crate::scene::SceneSpec = serde_json::from_value(v).unwrap();
        assert_eq!(back.saturation, crate::control::Saturation::TiltFirst);
    }

    #[test]
    fn a_choice_is_named_as_the_scene_or_as_the_command_line_writes_it() {
        for (given, written) in [
            ("RapierRigid", "RapierRigid"),
            ("rapier-rigid", "RapierRigid"),
            ("exact", "Exact"),
            ("TiltFirst", "TiltFirst"),
            ("tilt-first", "TiltFirst"),
        ] {
            let mut v = json!({"plant": "Rapier"});
            set(&mut v, "plant", &AxisValue::Name(given.into())).unwrap();
            assert_eq!(v["plant"], json!(written), "{given}");
        }
        let mut v = json!({"plant": "Rapier"});
        assert!(set(&mut v, "plant", &AxisValue::Name("rapier rigid".into())).is_err());
    }

    #[test]
    fn sets_fields_elements_variants_and_vector_parts() {
        let mut v = json!({
            "initial": {"attitude_deg": [1.0, 2.0, 3.0]},
            "disturbances": [{"Push": {"start": 1.0, "force": [3.0, 4.0, 0.0]}}],
            "sensor": {"attitude": {"delay_steps": 0}},
            "true_params": {"m": null},
        });
        set(&mut v, "initial.attitude_deg.1", &AxisValue::Number(7.5)).unwrap();
        set(&mut v, "disturbances[0].start", &AxisValue::Number(2.0)).unwrap();
        set(
            &mut v,
            "disturbances[0].force.magnitude",
            &AxisValue::Number(10.0),
        )
        .unwrap();
        set(
            &mut v,
            "sensor.attitude.delay_steps",
            &AxisValue::Number(3.0),
        )
        .unwrap();
        set(&mut v, "true_params.m", &AxisValue::Number(1.5)).unwrap();
        assert_eq!(v["initial"]["attitude_deg"][1], json!(7.5));
        assert_eq!(v["disturbances"][0]["Push"]["start"], json!(2));
        assert_eq!(v["disturbances"][0]["Push"]["force"], json!([6, 8, 0]));
        assert_eq!(v["sensor"]["attitude"]["delay_steps"], json!(3));
        assert_eq!(v["true_params"]["m"], json!(1.5));
        set(
            &mut v,
            "disturbances[0].force.azimuth_deg",
            &AxisValue::Number(90.0),
        )
        .unwrap();
        let f = &v["disturbances"][0]["Push"]["force"];
        assert!(
            f[0].as_f64().unwrap().abs() < 1e-12 && (f[1].as_f64().unwrap() - 10.0).abs() < 1e-12
        );
        assert!(
            set(&mut v, "initial.nope", &AxisValue::Number(1.0))
                .unwrap_err()
                .contains("no field `nope`")
        );
        assert!(
            set(&mut v, "disturbances[3].start", &AxisValue::Number(1.0))
                .unwrap_err()
                .contains("list of 1")
        );
        assert!(set(&mut v, "initial", &AxisValue::Number(1.0)).is_err());
    }
}
