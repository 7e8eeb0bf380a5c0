//! A Mamdani fuzzy inference engine for two inputs (e, ec) and several outputs, as the paper
//! uses it: AND = min, implication = min (clip), aggregation = max, then defuzzification.
//!
//! Membership shapes, universes and rule tables are data (assets/fuzzy-pid.ron by default): this
//! file reads and checks a rule file; the engine itself is the control crate's
//! (`cubli_control::fuzzy`), the same code the robot runs.

use serde::{Deserialize, Serialize};

use cubli_control::fuzzy::{self, Engine, RuleTable, Variable};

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

/// The engine's variable for a spec: each rule checked by the control crate, in the order and
/// with the messages of a rule file (universe, term count, then each term's name and corners).
fn compile_variable(
    spec: &VariableSpec,
    field: &str,
) -> Result<(Variable<f64>, Vec<String>), RuleError> {
    let err = |sub: &str, message: String| RuleError {
        field: format!("{field}{sub}"),
        message,
    };
    let (min, max) = spec.universe;
    fuzzy::check_universe(min, max).map_err(|_| {
        err(
            ".universe",
            format!("must be a finite range with min < max, got ({min}, {max})"),
        )
    })?;
    fuzzy::check_count(spec.terms.len()).map_err(|e| err(".terms", e.to_string()))?;
    let mut terms = Vec::with_capacity(spec.terms.len());
    let mut names: Vec<String> = Vec::with_capacity(spec.terms.len());
    for (k, t) in spec.terms.iter().enumerate() {
        if names.contains(&t.name) {
            return Err(err(
                &format!(".terms[{k}].name"),
                format!("duplicate term {:?}", t.name),
            ));
        }
        let term = fuzzy::Term::new(t.shape.engine(), min, max, k).map_err(|_| {
            err(
                &format!(".terms[{k}].shape"),
                format!(
                    "corners must be numbers in increasing order, got {:?}",
                    t.shape
                ),
            )
        })?;
        terms.push(term);
        names.push(t.name.clone());
    }
    let variable = Variable::new(min, max, &terms).map_err(|e| err("", e.to_string()))?;
    Ok((variable, names))
}

impl Shape {
    /// The shape as the control crate holds it.
    fn engine(self) -> fuzzy::Shape<f64> {
        match self {
            Shape::Triangle(a, b, c) => fuzzy::Shape::Triangle(a, b, c),
            Shape::Trapezoid(a, b, c, d) => fuzzy::Shape::Trapezoid(a, b, c, d),
            Shape::LeftShoulder(b, c) => fuzzy::Shape::LeftShoulder(b, c),
            Shape::RightShoulder(a, b) => fuzzy::Shape::RightShoulder(a, b),
        }
    }
}

impl Defuzz {
    /// How the control crate's engine defuzzifies: a table is made from the exact centroid.
    pub fn engine(self) -> fuzzy::Defuzz {
        match self {
            Defuzz::Centroid | Defuzz::Table(_) => fuzzy::Defuzz::Centroid,
            Defuzz::Sampled(n) => fuzzy::Defuzz::Sampled(n),
            Defuzz::WeightedAverage => fuzzy::Defuzz::WeightedAverage,
        }
    }
}

/// What is wrong with a rule base.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleError {
    /// Where, as a dotted path (e.g. `outputs.kp.rules[3][2]`).
    pub field: String,
    /// What rule it breaks.
    pub message: String,
}

impl std::fmt::Display for RuleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

/// A compiled rule base: two inputs, three outputs, run by the control crate's engine.
#[derive(Debug, Clone)]
pub struct FuzzyEngine {
    engine: Engine<f64>,
}

impl FuzzyEngine {
    /// Compiles and checks a rule base: universes, shapes, table sizes and labels.
    pub fn new(spec: &RuleBase) -> Result<Self, RuleError> {
        let (e, _) = compile_variable(&spec.inputs.e, "inputs.e")?;
        let (ec, _) = compile_variable(&spec.inputs.ec, "inputs.ec")?;
        let (ne, nec) = (spec.inputs.e.terms.len(), spec.inputs.ec.terms.len());
        let specs = [&spec.outputs.kp, &spec.outputs.ki, &spec.outputs.kd];
        let mut outputs = Vec::with_capacity(3);
        for (name, out) in OUTPUT_NAMES.iter().zip(specs) {
            let field = format!("outputs.{name}");
            let (variable, names) = compile_variable(&out.variable, &format!("{field}.variable"))?;
            if out.rules.len() != ne {
                return Err(RuleError {
                    field: format!("{field}.rules"),
                    message: format!(
                        "needs one row per e term ({ne}), got {} rows",
                        out.rules.len()
                    ),
                });
            }
            let mut rules: RuleTable = [[0; fuzzy::MAX_TERMS]; fuzzy::MAX_TERMS];
            for (i, row) in out.rules.iter().enumerate() {
                if row.len() != nec {
                    return Err(RuleError {
                        field: format!("{field}.rules[{i}]"),
                        message: format!("needs one entry per ec term ({nec}), got {}", row.len()),
                    });
                }
                for (j, label) in row.iter().enumerate() {
                    let k = names
                        .iter()
                        .position(|n| n == label)
                        .ok_or_else(|| RuleError {
                            field: format!("{field}.rules[{i}][{j}]"),
                            message: format!(
                                "unknown label {label:?}; the terms are {}",
                                names.join(", ")
                            ),
                        })?;
                    rules[i][j] = k as u8;
                }
            }
            outputs.push((variable, rules));
        }
        let outputs: [(Variable<f64>, RuleTable); 3] = outputs.try_into().expect("three outputs");
        let engine = Engine::new(e, ec, outputs).map_err(|e| RuleError {
            field: "outputs".into(),
            message: e.to_string(),
        })?;
        Ok(Self { engine })
    }

    /// The paper's rule base (assets/fuzzy-pid.ron, embedded).
    pub fn paper() -> Self {
        let spec: RuleBase = ron::from_str(PAPER_RULES).expect("the embedded rule file parses");
        Self::new(&spec).expect("the embedded rule file is valid")
    }

    /// The control crate's engine.
    pub fn engine(&self) -> &Engine<f64> {
        &self.engine
    }

    /// The universe (min, max) of output `k` (0 kp, 1 ki, 2 kd).
    pub fn output_universe(&self, k: usize) -> (f64, f64) {
        self.engine.output(k).universe()
    }

    /// The grid lines a table needs along e and ec: the universe ends and every term corner
    /// inside, increasing and distinct.
    pub fn input_knots(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.engine.e().knots().as_slice().to_vec(),
            self.engine.ec().knots().as_slice().to_vec(),
        )
    }

    /// The universe (min, max) of the e input.
    pub fn input_universe(&self) -> (f64, f64) {
        self.engine.e().universe()
    }

    /// Infers (dkp, dki, dkd) for inputs already scaled onto their universes (clamped there).
    pub fn infer(&self, e: f64, ec: f64, defuzz: Defuzz) -> [f64; 3] {
        self.engine.infer(e, ec, defuzz.engine())
    }
}
