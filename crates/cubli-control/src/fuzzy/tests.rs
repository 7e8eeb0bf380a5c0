use std::vec;
use std::vec::Vec;

use super::centroid::{
    aggregated, centroid_with, chained_centroid, exact_centroid, span, span_falling, span_rising,
};
use super::*;

/// The centroid the plain way: every set, every crossing, two interior samples per piece.
fn reference_centroid(var: &Variable<f64>, levels: &[f64; MAX_TERMS]) -> f64 {
    let mut points = vec![var.min, var.max];
    for (k, t) in var.terms().iter().enumerate() {
        let l = levels[k];
        if l <= 0.0 {
            continue;
        }
        points.extend([
            t.a,
            t.b,
            t.c,
            t.d,
            t.a + l * (t.b - t.a),
            t.d - l * (t.d - t.c),
        ]);
        for (m, u) in var.terms().iter().enumerate().skip(k + 1) {
            if levels[m] <= 0.0 {
                continue;
            }
            for (s1, i1) in t.lines(l) {
                for (s2, i2) in u.lines(levels[m]) {
                    if s1 != s2 {
                        points.push((i2 - i1) / (s1 - s2));
                    }
                }
            }
        }
    }
    points.retain(|x| *x >= var.min && *x <= var.max);
    points.sort_by(f64::total_cmp);
    let (mut area, mut moment) = (0.0, 0.0);
    for w in points.windows(2) {
        let (x0, h) = (w[0], w[1] - w[0]);
        if h <= 0.0 {
            continue;
        }
        let f1 = aggregated(var, levels, x0 + h / 3.0);
        let f2 = aggregated(var, levels, x0 + 2.0 * h / 3.0);
        let mean = 0.5 * (f1 + f2);
        area += h * mean;
        moment += h * ((x0 + h / 2.0) * mean + (f2 - f1) * 3.0 / h * h * h / 12.0);
    }
    if area > 0.0 { moment / area } else { 0.0 }
}

/// The clip levels of every output at (e, ec).
fn levels_at<T: Real>(eng: &Engine<T>, e: T, ec: T) -> [[T; MAX_TERMS]; 3] {
    let z = T::zero();
    let (mut mu_e, mut mu_ec) = ([z; MAX_TERMS], [z; MAX_TERMS]);
    eng.e.memberships(e, &mut mu_e);
    eng.ec.memberships(ec, &mut mu_ec);
    let mut out = [[z; MAX_TERMS]; 3];
    for (o, output) in out.iter_mut().zip(&eng.outputs) {
        *o = eng.levels(output, &mu_e, &mu_ec);
    }
    out
}

#[test]
fn fast_centroid_equals_the_plain_one() {
    let eng = paper::<f64>();
    let mut worst = 0.0f64;
    for i in 0..=120 {
        for j in 0..=120 {
            let (e, ec) = (-6.0 + 0.1 * i as f64, -6.0 + 0.1 * j as f64);
            let fast = eng.infer(e, ec, Defuzz::Centroid);
            for (k, levels) in levels_at(&eng, e, ec).iter().enumerate() {
                if levels.iter().all(|l| *l == 0.0) {
                    continue;
                }
                let plain = reference_centroid(&eng.outputs[k].variable, levels);
                worst = worst.max((fast[k] - plain).abs());
                assert_eq!(fast[k], exact_centroid(&eng.outputs[k].variable, levels));
            }
        }
    }
    assert!(worst < 1e-12, "largest difference {worst}");
}

/// Random clip levels, `fired` of the seven terms above zero (the rest zero), from `seed`.
fn random_levels(seed: &mut u64, fired: usize) -> [f64; MAX_TERMS] {
    let mut next = || {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut levels = [0.0; MAX_TERMS];
    for _ in 0..fired {
        let k = (next() * 7.0) as usize % 7;
        // Levels at the special heights (0.5, 1) as often as anywhere else.
        levels[k] = match (next() * 4.0) as u32 {
            0 => 0.5,
            1 => 1.0,
            _ => next(),
        };
    }
    levels
}

#[test]
fn the_closed_form_centroid_of_a_chain_equals_the_breakpoint_one() {
    let eng = paper::<f64>();
    let mut seed = 7;
    for k in 0..3 {
        let var = &eng.outputs[k].variable;
        assert!(var.chained, "the paper's output {k} is a chain");
        let width = var.max - var.min;
        let var32 = var.cast::<f32>();
        let mut worst = (0.0f64, 0.0f64);
        for trial in 0..20_000 {
            let levels = random_levels(&mut seed, 1 + trial % 7);
            let closed = chained_centroid(var, &levels);
            let sorted = centroid_with::<f64, 400>(var, &levels);
            worst.0 = worst.0.max((closed - sorted).abs() / width);
            let l32 = levels.map(|l| l as f32);
            let c32 = chained_centroid(&var32, &l32) as f64;
            worst.1 = worst.1.max((c32 - sorted).abs() / width);
        }
        std::println!(
            "output {k}: closed form against breakpoints {:.1e} (f64), {:.1e} (f32) of the width",
            worst.0,
            worst.1
        );
        assert!(worst.0 < 1e-13, "f64 {:e}", worst.0);
        assert!(worst.1 < 1e-6, "f32 {:e}", worst.1);
    }
    // Overlapping sets are no chain: they keep the breakpoint algorithm.
    let overlapping = Variable::from_shapes(
        -1.0,
        1.0,
        &[
            Shape::Triangle(-1.0, -0.5, 0.5),
            Shape::Triangle(-0.5, 0.0, 1.0),
        ],
    )
    .unwrap();
    assert!(!overlapping.chained && eng.e.chained);
}

#[test]
fn a_chain_names_the_terms_an_input_belongs_to_with_the_memberships_of_all() {
    let eng = paper::<f64>();
    let mut seed = 11u64;
    let mut inputs = std::vec![f64::NAN, f64::INFINITY, -f64::INFINITY, -6.0, 6.0, 0.0];
    inputs.extend((-70..=70).map(|k| k as f64 * 0.1));
    for _ in 0..5000 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        inputs.push(-8.0 + 16.0 * (seed >> 11) as f64 / (1u64 << 53) as f64);
    }
    for x in inputs {
        let mut all = [0.0; MAX_TERMS];
        eng.e.memberships(x, &mut all);
        let (pairs, n) = eng.e.fired(x);
        let mut sparse = [0.0; MAX_TERMS];
        for &(k, m) in &pairs[..n] {
            sparse[k] = m;
        }
        assert_eq!(sparse, all, "x = {x}");
    }
}

#[test]
fn single_full_shoulder_centroid_is_two_thirds_into_the_last_spacing() {
    let eng = paper::<f64>();
    // e = -6, ec = -6 fires only NB x NB, whose kp rule is PB at full strength.
    let out = eng.infer(-6.0, -6.0, Defuzz::Centroid);
    assert!((out[0] - (2.0 + 2.0 / 3.0)).abs() < 1e-12, "{}", out[0]);
    let wa = eng.infer(-6.0, -6.0, Defuzz::WeightedAverage);
    assert!((wa[0] - 3.0).abs() < 1e-12);
}

/// Numbers out of a RON expression such as `Triangle(-6, -4, -2)` or `(-0.08, 0.08)`.
fn numbers(text: &str) -> Vec<f64> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|s| !s.is_empty() && *s != "-" && *s != "e")
        .map(|s| s.parse().unwrap())
        .collect()
}

fn shape_numbers(s: &Shape<f64>) -> (&'static str, Vec<f64>) {
    match *s {
        Shape::Triangle(a, b, c) => ("Triangle", vec![a, b, c]),
        Shape::Trapezoid(a, b, c, d) => ("Trapezoid", vec![a, b, c, d]),
        Shape::LeftShoulder(a, b) => ("LeftShoulder", vec![a, b]),
        Shape::RightShoulder(a, b) => ("RightShoulder", vec![a, b]),
    }
}

/// Checks a variable of the asset (its `universe:` and `terms:` text) against a constant.
fn check_variable(text: &str, (universe, shapes): &paper::PaperVariable, what: &str) {
    let u = &text[text.find("universe:").unwrap()..];
    let u = numbers(&u[..u.find(')').unwrap()]);
    assert_eq!(u, vec![universe.0, universe.1], "{what} universe");
    let mut rest = &text[text.find("terms:").unwrap()..];
    for (k, s) in shapes.iter().enumerate() {
        let at = rest.find("shape: ").unwrap();
        rest = &rest[at + 7..];
        let end = rest.find(')').unwrap();
        let (name, values) = shape_numbers(s);
        assert!(rest.starts_with(name), "{what} term {k}: {}", &rest[..end]);
        assert_eq!(numbers(&rest[name.len()..end]), values, "{what} term {k}");
    }
}

/// The rule rows of an output section of the asset, as term indices.
fn rule_rows(text: &str) -> Vec<Vec<u8>> {
    let r = &text[text.find("rules: [").unwrap() + 8..];
    r.lines()
        .map(str::trim)
        .filter(|l| l.starts_with('['))
        .take(7)
        .map(|l| {
            l[1..l.find(']').unwrap()]
                .split(',')
                .map(|c| c.trim().trim_matches('"'))
                .map(|c| paper::LABELS.iter().position(|n| *n == c).unwrap() as u8)
                .collect()
        })
        .collect()
}

#[test]
fn the_constant_rule_base_equals_the_asset_cell_by_cell() {
    let text = include_str!("../../../../assets/fuzzy-pid.ron");
    // The asset parses as RON (so the text read below is the file's meaning, not a comment).
    let _: ron::Value = ron::from_str(text).unwrap();
    let section = |from: &str, to: &str| {
        let a = text.find(from).unwrap();
        &text[a..a + text[a..].find(to).unwrap()]
    };
    check_variable(section("e: (", "ec: ("), &PAPER_E, "e");
    check_variable(section("ec: (", "outputs:"), &PAPER_E, "ec");
    let outputs = [("kp: (", "ki: ("), ("ki: (", "kd: ("), ("kd: (", "\n)")];
    for (k, (from, to)) in outputs.iter().enumerate() {
        let s = section(from, to);
        check_variable(s, &PAPER_OUTPUTS[k], from);
        let rows = rule_rows(s);
        assert_eq!(rows.len(), 7);
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row.as_slice(), PAPER_RULES[k][i], "{from} row {i}");
        }
    }
}

#[test]
fn refusals_name_what_does_not_fit() {
    let t = Shape::Triangle(0.0, 1.0, 2.0);
    assert_eq!(
        Variable::<f64>::from_shapes(0.0, 0.0, &[t]),
        Err(FuzzyError::Universe)
    );
    assert_eq!(
        Variable::<f64>::from_shapes(0.0, 2.0, &[t; MAX_TERMS + 1]),
        Err(FuzzyError::TermCount(MAX_TERMS + 1))
    );
    assert_eq!(
        Variable::<f64>::from_shapes(0.0, 2.0, &[t, Shape::Triangle(1.0, 0.5, 2.0)]),
        Err(FuzzyError::Corners(1))
    );
    let v = Variable::from_shapes(0.0, 2.0, &[t]).unwrap();
    let mut rules = [[0u8; MAX_TERMS]; MAX_TERMS];
    rules[0][0] = 1;
    assert_eq!(
        Engine::new(v, v, [(v, rules), (v, rules), (v, rules)]),
        Err(FuzzyError::Rule(0, 0, 0))
    );
}

/// The f32 engine against the f64 one over the whole input square: every output within a
/// bound of its universe's width. The centroid is a ratio of sums of about a hundred products
/// of numbers of order one; each carries f32's relative rounding (6e-8), so the result
/// should stay within a few 1e-6 of the width (a crossing moved by rounding moves its piece
/// by as little).
#[test]
fn f32_and_f64_inference_agree() {
    let (e64, e32) = (paper::<f64>(), paper::<f32>());
    let mut worst = [0.0f64; 3];
    for i in 0..=240 {
        for j in 0..=240 {
            let (e, ec) = (-6.0 + 0.05 * i as f64, -6.0 + 0.05 * j as f64);
            for d in [
                Defuzz::Centroid,
                Defuzz::WeightedAverage,
                Defuzz::Sampled(101),
            ] {
                let a = e64.infer(e, ec, d);
                let b = e32.infer(e as f32, ec as f32, d);
                for k in 0..3 {
                    let (lo, hi) = e64.output(k).universe();
                    worst[k] = worst[k].max((a[k] - b[k] as f64).abs() / (hi - lo));
                }
            }
        }
    }
    std::println!("f32 against f64, largest difference over the universe width: {worst:?}");
    for w in worst {
        assert!(w < 1e-5, "relative differences {worst:?}");
    }
}

#[test]
fn every_term_of_the_paper_rebuilds_from_its_shape() {
    let eng = paper::<f64>();
    for v in [
        eng.e(),
        eng.ec(),
        eng.output(0),
        eng.output(1),
        eng.output(2),
    ] {
        let (min, max) = v.universe();
        for (k, t) in v.terms().iter().enumerate() {
            assert_eq!(Term::new(t.shape(), min, max, k), Ok(*t));
        }
    }
    let flat_top = Term::new(Shape::Trapezoid(-1.0, 0.5, 0.5, 2.0), -3.0, 3.0, 0).unwrap();
    assert_eq!(flat_top.shape(), Shape::Triangle(-1.0, 0.5, 2.0));
    assert_eq!(Term::new(flat_top.shape(), -3.0, 3.0, 0), Ok(flat_top));
}

/// The span between two neighbouring plateaus in one formula for every case, as first
/// written: the forms the centroid uses leave out the pieces without length, which must not
/// change a bit.
fn span_four_pieces<T: Real>(l: T, r: T) -> (T, T) {
    let (one, half, third) = (T::one(), T::of(0.5), T::of(1.0 / 3.0));
    let c = if l <= r && l <= half {
        l
    } else if r < l && r <= half {
        one - r
    } else {
        half
    };
    let p = (one - l).lesser(c);
    let q = r.greater(c);
    let (fall, rise, tail) = (c - p, q - c, one - q);
    let area = l * p + fall * (one - (p + c) * half) + rise * (c + q) * half + r * tail;
    let moment = l * p * p * half
        + fall * ((p + c) * half - (p * p + p * c + c * c) * third)
        + rise * (c * c + c * q + q * q) * third
        + r * tail * (one + q) * half;
    (area, moment)
}

fn spans_agree_bit_for_bit<T: Real>(levels: &[T]) {
    let bits = |(a, m): (T, T)| (a.cast::<f64>().to_bits(), m.cast::<f64>().to_bits());
    for &l in levels {
        assert_eq!(
            bits(span_rising(l)),
            bits(span_four_pieces(T::zero(), l)),
            "rising {l}"
        );
        assert_eq!(
            bits(span_falling(l)),
            bits(span_four_pieces(l, T::zero())),
            "falling {l}"
        );
        for &r in levels {
            assert_eq!(bits(span(l, r)), bits(span_four_pieces(l, r)), "{l} {r}");
        }
    }
}

#[test]
fn the_spans_shortened_forms_give_the_four_piece_formulas_bits() {
    let mut seed = 11;
    let mut levels = vec![
        1.0,
        0.5,
        0.25,
        0.75,
        1e-3,
        1e-9,
        1e-30,
        0.5 - 1e-12,
        0.5 + 1e-12,
    ];
    levels.extend((0..400).map(|_| random_levels(&mut seed, 1).into_iter().fold(0.0, f64::max)));
    levels.retain(|&l| l > 0.0);
    spans_agree_bit_for_bit::<f64>(&levels);
    let l32: Vec<f32> = levels
        .iter()
        .map(|&l| l as f32)
        .filter(|&l| l > 0.0)
        .collect();
    spans_agree_bit_for_bit::<f32>(&l32);
}
