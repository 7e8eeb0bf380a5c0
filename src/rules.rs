//! Rules on the fields of a spec (a scene, a sweep, a disturbance): each check names the field
//! it looks at, so a message can point at the file, the line and the field.

/// A rule a spec breaks: the field (as a path into the scene) and the rule in words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// The field, as a path.
    pub field: String,
    /// The rule it breaks.
    pub rule: String,
}

/// The violation of `rule` by `field`.
pub(crate) fn violation(field: String, rule: String) -> Violation {
    Violation { field, rule }
}

impl From<(String, String)> for Violation {
    fn from((field, rule): (String, String)) -> Self {
        Violation { field, rule }
    }
}

/// A finite number.
pub(crate) fn finite(field: &str, v: f64) -> Result<(), Violation> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(violation(
            field.into(),
            format!("must be a finite number, got {}", crate::format::written(v)),
        ))
    }
}

/// A finite number above zero.
pub(crate) fn positive(field: &str, v: f64) -> Result<(), Violation> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(violation(
            field.into(),
            format!("must be positive, got {}", crate::format::written(v)),
        ))
    }
}

/// A finite number, zero or above.
pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), Violation> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(violation(
            field.into(),
            format!("must not be negative, got {}", crate::format::written(v)),
        ))
    }
}

/// Three finite numbers (each named by its index).
pub(crate) fn finite3(field: &str, v: &[f64; 3]) -> Result<(), Violation> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// A (min, max) pair of finite numbers in order.
pub(crate) fn range(field: &str, r: (f64, f64)) -> Result<(), Violation> {
    finite(field, r.0)?;
    finite(field, r.1)?;
    if r.0 > r.1 {
        return Err(violation(
            field.into(),
            format!("needs min <= max, got ({}, {})", r.0, r.1),
        ));
    }
    Ok(())
}

/// Three numbers, zero or above.
pub(crate) fn non_negative3(field: &str, v: &[f64; 3]) -> Result<(), Violation> {
    for (i, x) in v.iter().enumerate() {
        non_negative(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// A start time within the run.
pub(crate) fn start_time(field: &str, start: f64, duration: f64) -> Result<(), Violation> {
    non_negative(field, start)?;
    if start >= duration {
        return Err(violation(
            field.into(),
            format!("starts at {start} s, at or after the end of the run ({duration} s)"),
        ));
    }
    Ok(())
}
