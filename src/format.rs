//! Numbers in messages and summaries: to a sensible precision whatever their magnitude.

/// A derived number to six significant digits, in plain or scientific notation.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < 1e-3 || v.abs() >= 1e6 {
        return format!("{v:.5e}");
    }
    let digits = (5 - v.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{v:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// A number the user wrote, as a scene would write it: the shortest text that reads back to
/// it (`1e308`, `0.1`, `3.0`), never three hundred digits.
pub fn written(v: f64) -> String {
    format!("{v:?}")
}

/// `v` with `digits` decimals, or in scientific notation when it is too large or too small
/// for that to read well (a blown-up run's 1e308 V, say).
pub fn fixed(v: f64, digits: usize) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e6 || v.abs() < 0.5 * 10f64.powi(-(digits as i32)))
    {
        format!("{v:.3e}")
    } else {
        format!("{v:.digits$}")
    }
}

/// The length of a three-vector without overflow on the way (a 1e308 N push is 1e308 N long,
/// not infinite).
pub fn norm3(v: &[f64; 3]) -> f64 {
    let m = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * v.iter().map(|x| (x / m) * (x / m)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_vectors_have_finite_lengths() {
        assert_eq!(norm3(&[3.0, 4.0, 0.0]), 5.0);
        assert_eq!(norm3(&[1e308, 0.0, 0.0]), 1e308);
        assert!(norm3(&[1e308, 1e308, 0.0]).is_finite());
    }

    #[test]
    fn derived_numbers_print_to_six_digits() {
        assert_eq!(num(0.1 + 0.2), "0.3");
        assert_eq!(num(1.1367), "1.1367");
        assert_eq!(num(123.456789), "123.457");
        assert_eq!(num(2.5e-7), "2.50000e-7");
    }

    #[test]
    fn fixed_switches_to_scientific_for_extremes() {
        assert_eq!(fixed(24.0, 2), "24.00");
        assert_eq!(fixed(1e308, 2), "1.000e308");
        assert_eq!(fixed(0.0, 2), "0.00");
    }
}
