//! Named quantities read off a value: one table per data layout (the state a controller outside
//! the simulator is given, an environment's observation), so that a layout's names, units and
//! values are written once and cannot fall out of step.

/// One named quantity of an `S`.
pub struct Field<S> {
    /// The name users see (an array's field name, a column).
    pub name: &'static str,
    /// Its unit ("1" for a pure number).
    pub unit: &'static str,
    /// The quantity, in `unit`.
    pub value: fn(&S) -> f64,
}

impl<S> Field<S> {
    /// The field `name` in `unit`, read by `value`.
    pub const fn new(name: &'static str, unit: &'static str, value: fn(&S) -> f64) -> Self {
        Self { name, unit, value }
    }
}

/// The names of a layout, in order.
pub fn names<S>(fields: &[Field<S>]) -> Vec<&'static str> {
    fields.iter().map(|f| f.name).collect()
}

/// The values of `s` in a layout's order.
pub fn values<S, const N: usize>(fields: &[Field<S>; N], s: &S) -> [f64; N] {
    std::array::from_fn(|k| (fields[k].value)(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::CubeState;

    #[test]
    fn state_fields_read_the_state_they_name() {
        let mut s = CubeState::upright();
        s.t = 0.25;
        s.omega.y = 2.0;
        s.wheel_speed.z = -3.0;
        let v = values(&CubeState::FIELDS, &s);
        let at = |name: &str| {
            v[names(&CubeState::FIELDS)
                .iter()
                .position(|n| *n == name)
                .unwrap()]
        };
        assert_eq!(
            (at("t"), at("qw"), at("wy"), at("OmC")),
            (0.25, 1.0, 2.0, -3.0)
        );
        let names = names(&CubeState::FIELDS);
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
    }
}
