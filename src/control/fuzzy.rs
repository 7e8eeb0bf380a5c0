//! A Mamdani fuzzy inference engine for two inputs (e, ec) and several outputs, as the paper
//! uses it: AND = min, implication = min (clip), aggregation = max, then defuzzification.
//!
//! Membership shapes, universes and rule tables are data (assets/fuzzy-pid.ron by default).
//! Inference allocates nothing: the per-call scratch lives on the stack.

use serde::{Deserialize, Serialize};

/// Most terms a variable may have (the paper uses seven).
pub const MAX_TERMS: usize = 9;
/// Candidate breakpoints of an aggregated set: universe ends, term corners, clip crossings and
/// crossings between the pieces of every pair of terms.
const MAX_BREAKPOINTS: usize = 2 + MAX_TERMS * 6 + MAX_TERMS * (MAX_TERMS - 1) / 2 * 9;

/// A membership function as written in a rule file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Zero outside [a, c], one at b.
    Triangle(f64, f64, f64),
    /// Zero outside [a, d], one on [b, c].
    Trapezoid(f64, f64, f64, f64),
    /// One up to b, zero from c.
    LeftShoulder(f64, f64),
    /// Zero up to a, one from b.
    RightShoulder(f64, f64),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermSpec {
    pub name: String,
    pub shape: Shape,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// (min, max) of the universe of discourse.
    pub universe: (f64, f64),
    pub terms: Vec<TermSpec>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub variable: VariableSpec,
    /// `rules[i][j]`: the output term for e term i and ec term j.
    pub rules: Vec<Vec<String>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputsSpec {
    pub e: VariableSpec,
    pub ec: VariableSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsSpec {
    pub kp: OutputSpec,
    pub ki: OutputSpec,
    pub kd: OutputSpec,
}

/// A rule file: the two inputs and the three gain corrections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleBase {
    /// The error and error-change inputs.
    pub inputs: InputsSpec,
    /// The three gain corrections.
    pub outputs: OutputsSpec,
}

/// The paper's rules, embedded.
pub const PAPER_RULES: &str = include_str!("../../assets/fuzzy-pid.ron");

/// Names the three outputs in the order the engine returns them.
pub const OUTPUT_NAMES: [&str; 3] = ["kp", "ki", "kd"];

/// How the aggregated output set becomes a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Defuzz {
    /// The exact centroid of the piecewise-linear aggregated set.
    #[default]
    Centroid,
    /// MATLAB's centroid: a plain sum over this many evenly spaced samples of the universe.
    Sampled(usize),
    /// The paper's eq. (12): the average of the set centres weighted by their clip levels.
    WeightedAverage,
    /// The exact centroid tabulated with this many cells per interval between input corners
    /// and interpolated bilinearly (`fuzzy_table`); a fuzzy PID reads the table, while
    /// `FuzzyEngine::infer` computes the exact centroid it was made from.
    Table(usize),
}

/// A term compiled to trapezoid corners a <= b <= c <= d; shoulders use infinite corners.
#[derive(Debug, Clone, Copy)]
struct Term {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    /// The representative point of the set for the weighted average: the peak, or the
    /// universe end for a shoulder.
    centre: f64,
}

impl Term {
    fn membership(&self, x: f64) -> f64 {
        if x < self.a || x > self.d {
            0.0
        } else if x < self.b {
            (x - self.a) / (self.b - self.a)
        } else if x <= self.c {
            1.0
        } else if x < self.d {
            (self.d - x) / (self.d - self.c)
        } else {
            0.0
        }
    }

    /// The membership clipped at `level`, and its slope, at `x` inside a linear piece.
    fn clipped_with_slope(&self, level: f64, x: f64) -> (f64, f64) {
        let (m, slope) = if x < self.a || x > self.d {
            (0.0, 0.0)
        } else if x < self.b {
            let s = 1.0 / (self.b - self.a);
            ((x - self.a) * s, s)
        } else if x <= self.c {
            (1.0, 0.0)
        } else if x < self.d {
            let s = 1.0 / (self.d - self.c);
            ((self.d - x) * s, -s)
        } else {
            (0.0, 0.0)
        };
        if m > level { (level, 0.0) } else { (m, slope) }
    }

    /// The term's lines, clipped at `level`: (slope, intercept) of the rising edge, the flat
    /// top and the falling edge (edges that do not exist are left out).
    fn lines(&self, level: f64) -> impl Iterator<Item = (f64, f64)> {
        let rise = (self.b > self.a && self.a.is_finite()).then(|| {
            let s = 1.0 / (self.b - self.a);
            (s, -s * self.a)
        });
        let fall = (self.d > self.c && self.d.is_finite()).then(|| {
            let s = -1.0 / (self.d - self.c);
            (s, -s * self.d)
        });
        rise.into_iter().chain(Some((0.0, level))).chain(fall)
    }
}

#[derive(Debug, Clone)]
struct Variable {
    min: f64,
    max: f64,
    terms: Vec<Term>,
    names: Vec<String>,
}

impl Variable {
    fn knots(&self) -> Vec<f64> {
        let mut k = vec![self.min, self.max];
        for t in &self.terms {
            k.extend(
                [t.a, t.b, t.c, t.d]
                    .into_iter()
                    .filter(|&x| x > self.min && x < self.max),
            );
        }
        k.sort_by(f64::total_cmp);
        k.dedup();
        k
    }

    fn memberships(&self, x: f64, out: &mut [f64; MAX_TERMS]) {
        let x = x.clamp(self.min, self.max);
        for (o, t) in out.iter_mut().zip(&self.terms) {
            *o = t.membership(x);
        }
    }
}

#[derive(Debug, Clone)]
struct Output {
    variable: Variable,
    /// Output term index of the rule for (e term i, ec term j), at i * n_ec + j.
    rules: Vec<usize>,
}

/// What is wrong with a rule base.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleError {
    /// Where, as a dotted path (e.g. `outputs.kp.rules[3][2]`).
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for RuleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

fn compile_variable(spec: &VariableSpec, field: &str) -> Result<Variable, RuleError> {
    let err = |sub: &str, message: String| RuleError {
        field: format!("{field}{sub}"),
        message,
    };
    let (min, max) = spec.universe;
    if !(min.is_finite() && max.is_finite() && min < max) {
        return Err(err(
            ".universe",
            format!("must be a finite range with min < max, got ({min}, {max})"),
        ));
    }
    if spec.terms.is_empty() || spec.terms.len() > MAX_TERMS {
        return Err(err(
            ".terms",
            format!("must have 1 to {MAX_TERMS} terms, got {}", spec.terms.len()),
        ));
    }
    let mut terms = Vec::with_capacity(spec.terms.len());
    let mut names: Vec<String> = Vec::with_capacity(spec.terms.len());
    for (k, t) in spec.terms.iter().enumerate() {
        if names.contains(&t.name) {
            return Err(err(
                &format!(".terms[{k}].name"),
                format!("duplicate term {:?}", t.name),
            ));
        }
        let inf = f64::INFINITY;
        let (a, b, c, d, centre) = match t.shape {
            Shape::Triangle(a, b, c) => (a, b, b, c, b),
            Shape::Trapezoid(a, b, c, d) => (a, b, c, d, (b + c) / 2.0),
            Shape::LeftShoulder(c, d) => (-inf, -inf, c, d, min),
            Shape::RightShoulder(a, b) => (a, b, inf, inf, max),
        };
        let corners = [a, b, c, d];
        if corners.iter().any(|x| x.is_nan()) || !(a <= b && b <= c && c <= d) {
            return Err(err(
                &format!(".terms[{k}].shape"),
                format!(
                    "corners must be numbers in increasing order, got {:?}",
                    t.shape
                ),
            ));
        }
        terms.push(Term { a, b, c, d, centre });
        names.push(t.name.clone());
    }
    Ok(Variable {
        min,
        max,
        terms,
        names,
    })
}

/// A compiled rule base: two inputs, three outputs.
#[derive(Debug, Clone)]
pub struct FuzzyEngine {
    e: Variable,
    ec: Variable,
    outputs: [Output; 3],
}

impl FuzzyEngine {
    /// Compiles and checks a rule base: universes, shapes, table sizes and labels.
    pub fn new(spec: &RuleBase) -> Result<Self, RuleError> {
        let e = compile_variable(&spec.inputs.e, "inputs.e")?;
        let ec = compile_variable(&spec.inputs.ec, "inputs.ec")?;
        let specs = [&spec.outputs.kp, &spec.outputs.ki, &spec.outputs.kd];
        let mut outputs = Vec::with_capacity(3);
        for (name, out) in OUTPUT_NAMES.iter().zip(specs) {
            let field = format!("outputs.{name}");
            let variable = compile_variable(&out.variable, &format!("{field}.variable"))?;
            if out.rules.len() != e.terms.len() {
                return Err(RuleError {
                    field: format!("{field}.rules"),
                    message: format!(
                        "needs one row per e term ({}), got {} rows",
                        e.terms.len(),
                        out.rules.len()
                    ),
                });
            }
            let mut rules = Vec::with_capacity(e.terms.len() * ec.terms.len());
            for (i, row) in out.rules.iter().enumerate() {
                if row.len() != ec.terms.len() {
                    return Err(RuleError {
                        field: format!("{field}.rules[{i}]"),
                        message: format!(
                            "needs one entry per ec term ({}), got {}",
                            ec.terms.len(),
                            row.len()
                        ),
                    });
                }
                for (j, label) in row.iter().enumerate() {
                    let k = variable
                        .names
                        .iter()
                        .position(|n| n == label)
                        .ok_or_else(|| RuleError {
                            field: format!("{field}.rules[{i}][{j}]"),
                            message: format!(
                                "unknown label {label:?}; the terms are {}",
                                variable.names.join(", ")
                            ),
                        })?;
                    rules.push(k);
                }
            }
            outputs.push(Output { variable, rules });
        }
        let outputs: [Output; 3] = outputs.try_into().expect("three outputs");
        Ok(Self { e, ec, outputs })
    }

    /// The paper's rule base (assets/fuzzy-pid.ron, embedded).
    pub fn paper() -> Self {
        let spec: RuleBase = ron::from_str(PAPER_RULES).expect("the embedded rule file parses");
        Self::new(&spec).expect("the embedded rule file is valid")
    }

    /// The universe (min, max) of output `k` (0 kp, 1 ki, 2 kd).
    pub fn output_universe(&self, k: usize) -> (f64, f64) {
        let v = &self.outputs[k].variable;
        (v.min, v.max)
    }

    /// The grid lines a table needs along e and ec: the universe ends and every term corner
    /// inside, increasing and distinct.
    pub fn input_knots(&self) -> (Vec<f64>, Vec<f64>) {
        (self.e.knots(), self.ec.knots())
    }

    /// The universe (min, max) of the e input.
    pub fn input_universe(&self) -> (f64, f64) {
        (self.e.min, self.e.max)
    }

    /// Infers (dkp, dki, dkd) for inputs already scaled onto their universes (clamped there).
    pub fn infer(&self, e: f64, ec: f64, defuzz: Defuzz) -> [f64; 3] {
        let mut mu_e = [0.0; MAX_TERMS];
        let mut mu_ec = [0.0; MAX_TERMS];
        self.e.memberships(e, &mut mu_e);
        self.ec.memberships(ec, &mut mu_ec);
        let ne = self.e.terms.len();
        let nec = self.ec.terms.len();
        let mut result = [0.0; 3];
        for (r, out) in result.iter_mut().zip(&self.outputs) {
            let mut levels = [0.0; MAX_TERMS];
            for (i, &me) in mu_e[..ne].iter().enumerate() {
                if me == 0.0 {
                    continue;
                }
                for (j, &mec) in mu_ec[..nec].iter().enumerate() {
                    if mec == 0.0 {
                        continue;
                    }
                    let w = me.min(mec);
                    let k = out.rules[i * nec + j];
                    if w > levels[k] {
                        levels[k] = w;
                    }
                }
            }
            *r = defuzzify(&out.variable, &levels, defuzz);
        }
        result
    }
}

/// The aggregated set and its slope at `y` inside a linear piece, over the active terms
/// `active` only (the others add nothing). Inside a piece no two sets cross, so the largest
/// set's slope is the aggregate's.
fn aggregated_with_slope(
    var: &Variable,
    levels: &[f64; MAX_TERMS],
    active: &[usize],
    y: f64,
) -> (f64, f64) {
    let mut best = (0.0f64, 0.0f64);
    for &k in active {
        let v = var.terms[k].clipped_with_slope(levels[k], y);
        if v.0 > best.0 {
            best = v;
        }
    }
    best
}

/// The aggregated set at `y`: the max over terms of min(level, membership).
fn aggregated(var: &Variable, levels: &[f64; MAX_TERMS], y: f64) -> f64 {
    let mut m = 0.0f64;
    for (t, &l) in var.terms.iter().zip(levels) {
        if l > 0.0 {
            m = m.max(l.min(t.membership(y)));
        }
    }
    m
}

fn defuzzify(var: &Variable, levels: &[f64; MAX_TERMS], defuzz: Defuzz) -> f64 {
    let n = var.terms.len();
    let fired = levels[..n].iter().any(|&l| l > 0.0);
    if !fired {
        // No rule fires (inputs are clamped, so only with gaps between sets): no correction.
        return 0.0;
    }
    match defuzz {
        Defuzz::WeightedAverage => {
            let (mut num, mut den) = (0.0, 0.0);
            for (t, &l) in var.terms.iter().zip(levels) {
                num += l * t.centre;
                den += l;
            }
            num / den
        }
        Defuzz::Sampled(samples) => {
            let samples = samples.max(2);
            let (mut num, mut den) = (0.0, 0.0);
            for s in 0..samples {
                let y = var.min + (var.max - var.min) * s as f64 / (samples - 1) as f64;
                let m = aggregated(var, levels, y);
                num += m * y;
                den += m;
            }
            if den > 0.0 { num / den } else { 0.0 }
        }
        Defuzz::Centroid | Defuzz::Table(_) => exact_centroid(var, levels),
    }
}

/// A fixed-capacity list of breakpoints inside a universe, its ends included.
struct Breakpoints<const N: usize> {
    points: [f64; N],
    n: usize,
    min: f64,
    max: f64,
}

/// Breakpoints of at most four active sets (the usual case: each input activates two
/// neighbouring terms), small enough that clearing them costs little.
const FEW_BREAKPOINTS: usize = 2 + 4 * 6 + 6 * 9;

impl<const N: usize> Breakpoints<N> {
    fn new(min: f64, max: f64) -> Self {
        let mut points = [0.0; N];
        points[0] = min;
        points[1] = max;
        Self {
            points,
            n: 2,
            min,
            max,
        }
    }

    /// Keeps `x` if it is strictly inside the universe (infinite corners fall out here).
    fn push(&mut self, x: f64) {
        if x > self.min && x < self.max && self.n < N {
            self.points[self.n] = x;
            self.n += 1;
        }
    }
}

/// The centroid of the aggregated set, exact: between consecutive breakpoints the set is
/// linear, so each interval's area and moment follow from its value and slope at the
/// interval's middle (an interior point, which also makes vertical edges harmless).
fn exact_centroid(var: &Variable, levels: &[f64; MAX_TERMS]) -> f64 {
    let active = levels[..var.terms.len()]
        .iter()
        .filter(|l| **l > 0.0)
        .count();
    if active <= 4 {
        centroid_with::<FEW_BREAKPOINTS>(var, levels)
    } else {
        centroid_with::<MAX_BREAKPOINTS>(var, levels)
    }
}

/// [`exact_centroid`] with room for `N` breakpoints.
fn centroid_with<const N: usize>(var: &Variable, levels: &[f64; MAX_TERMS]) -> f64 {
    let mut bp = Breakpoints::<N>::new(var.min, var.max);
    let mut on = [0usize; MAX_TERMS];
    let mut n_on = 0;
    // Where any active set is nonzero: outside, the aggregated set is zero and adds nothing.
    let (mut support_lo, mut support_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, t) in var.terms.iter().enumerate() {
        if levels[k] > 0.0 {
            on[n_on] = k;
            n_on += 1;
            support_lo = support_lo.min(t.a);
            support_hi = support_hi.max(t.d);
        }
    }
    let on = &on[..n_on];
    let active = |k: usize| levels[k] > 0.0;
    for (k, t) in var.terms.iter().enumerate() {
        if !active(k) {
            continue;
        }
        let l = levels[k];
        for x in [
            t.a,
            t.b,
            t.c,
            t.d,
            t.a + l * (t.b - t.a),
            t.d - l * (t.d - t.c),
        ] {
            bp.push(x);
        }
        for (m, u) in var.terms.iter().enumerate().skip(k + 1) {
            if !active(m) {
                continue;
            }
            // Two sets can cross only where both are nonzero: inside both supports.
            let (lo, hi) = (t.a.max(u.a), t.d.min(u.d));
            if lo >= hi {
                continue;
            }
            for (s1, i1) in t.lines(l) {
                for (s2, i2) in u.lines(levels[m]) {
                    if s1 != s2 {
                        let x = (i2 - i1) / (s1 - s2);
                        if x > lo && x < hi {
                            bp.push(x);
                        }
                    }
                }
            }
        }
    }
    let (points, n) = (&mut bp.points, bp.n);
    let points = &mut points[..n];
    points.sort_unstable_by(f64::total_cmp);
    let (mut area, mut moment) = (0.0, 0.0);
    for w in points.windows(2) {
        let (x0, x1) = (w[0], w[1]);
        let h = x1 - x0;
        if h <= 0.0 || x1 <= support_lo || x0 >= support_hi {
            continue;
        }
        let mid = 0.5 * (x0 + x1);
        let (mean, slope) = aggregated_with_slope(var, levels, on, mid);
        area += h * mean;
        moment += h * (mid * mean + slope * h * h / 12.0);
    }
    if area > 0.0 { moment / area } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The centroid the plain way: every set, every crossing, two interior samples per piece.
    fn reference_centroid(var: &Variable, levels: &[f64; MAX_TERMS]) -> f64 {
        let mut points = vec![var.min, var.max];
        let n = var.terms.len();
        for k in 0..n {
            let t = &var.terms[k];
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
            for (m, u) in var.terms.iter().enumerate().skip(k + 1) {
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

    #[test]
    fn fast_centroid_equals_the_plain_one() {
        let eng = FuzzyEngine::paper();
        let mut worst = 0.0f64;
        for i in 0..=120 {
            for j in 0..=120 {
                let (e, ec) = (-6.0 + 0.1 * i as f64, -6.0 + 0.1 * j as f64);
                let mut mu_e = [0.0f64; MAX_TERMS];
                let mut mu_ec = [0.0f64; MAX_TERMS];
                eng.e.memberships(e, &mut mu_e);
                eng.ec.memberships(ec, &mut mu_ec);
                let fast = eng.infer(e, ec, Defuzz::Centroid);
                for (k, out) in eng.outputs.iter().enumerate() {
                    let mut levels = [0.0f64; MAX_TERMS];
                    for (a, &me) in mu_e[..eng.e.terms.len()].iter().enumerate() {
                        for (b, &mec) in mu_ec[..eng.ec.terms.len()].iter().enumerate() {
                            let r = out.rules[a * eng.ec.terms.len() + b];
                            levels[r] = levels[r].max(me.min(mec));
                        }
                    }
                    if levels.iter().all(|l| *l == 0.0) {
                        continue;
                    }
                    worst = worst.max((fast[k] - reference_centroid(&out.variable, &levels)).abs());
                }
            }
        }
        assert!(worst < 1e-12, "largest difference {worst}");
    }

    #[test]
    fn single_full_shoulder_centroid_is_two_thirds_into_the_last_spacing() {
        let eng = FuzzyEngine::paper();
        // e = -6, ec = -6 fires only NB x NB, whose kp rule is PB at full strength.
        let out = eng.infer(-6.0, -6.0, Defuzz::Centroid);
        assert!((out[0] - (2.0 + 2.0 / 3.0)).abs() < 1e-12, "{}", out[0]);
        let wa = eng.infer(-6.0, -6.0, Defuzz::WeightedAverage);
        assert!((wa[0] - 3.0).abs() < 1e-12);
    }
}
