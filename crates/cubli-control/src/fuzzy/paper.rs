//! The paper's rule base as constant data: the membership functions of its Figs. 4 and 5 and
//! the rules of its Tables 2 to 4 (the misprinted "ZZ" of Table 2 read as Z), the same numbers
//! as the simulator's assets/fuzzy-pid.ron (a test compares them cell by cell).

use super::{Engine, MAX_TERMS, RuleTable, Shape, Variable};
use crate::Real;

/// Term names in table order.
pub const LABELS: [&str; 7] = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"];

/// A variable as constant data: its universe (min, max) and its seven terms.
pub type PaperVariable = ((f64, f64), [Shape<f64>; 7]);

/// The inputs e and ec (the same sets on both): universe and terms.
pub const PAPER_E: PaperVariable = (
    (-6.0, 6.0),
    [
        Shape::LeftShoulder(-6.0, -4.0),
        Shape::Triangle(-6.0, -4.0, -2.0),
        Shape::Triangle(-4.0, -2.0, 0.0),
        Shape::Triangle(-2.0, 0.0, 2.0),
        Shape::Triangle(0.0, 2.0, 4.0),
        Shape::Triangle(2.0, 4.0, 6.0),
        Shape::RightShoulder(4.0, 6.0),
    ],
);

/// The outputs dkp, dki, dkd: universe and terms.
pub const PAPER_OUTPUTS: [PaperVariable; 3] = [
    // dkp
    (
        (-3.0, 3.0),
        [
            Shape::LeftShoulder(-3.0, -2.0),
            Shape::Triangle(-3.0, -2.0, -1.0),
            Shape::Triangle(-2.0, -1.0, 0.0),
            Shape::Triangle(-1.0, 0.0, 1.0),
            Shape::Triangle(0.0, 1.0, 2.0),
            Shape::Triangle(1.0, 2.0, 3.0),
            Shape::RightShoulder(2.0, 3.0),
        ],
    ),
    // dki
    (
        (-0.08, 0.08),
        [
            Shape::LeftShoulder(-0.08, -0.05333333333333334),
            Shape::Triangle(-0.08, -0.05333333333333334, -0.02666666666666667),
            Shape::Triangle(-0.05333333333333334, -0.02666666666666667, 0.0),
            Shape::Triangle(-0.02666666666666667, 0.0, 0.02666666666666667),
            Shape::Triangle(0.0, 0.02666666666666667, 0.05333333333333334),
            Shape::Triangle(0.02666666666666667, 0.05333333333333334, 0.08),
            Shape::RightShoulder(0.05333333333333334, 0.08),
        ],
    ),
    // dkd
    (
        (-1.0, 1.0),
        [
            Shape::LeftShoulder(-1.0, -0.666667),
            Shape::Triangle(-1.0, -0.666667, -0.333333),
            Shape::Triangle(-0.666667, -0.333333, 0.0),
            Shape::Triangle(-0.333333, 0.0, 0.333333),
            Shape::Triangle(0.0, 0.333333, 0.666667),
            Shape::Triangle(0.333333, 0.666667, 1.0),
            Shape::RightShoulder(0.666667, 1.0),
        ],
    ),
];

/// The rules, as term indices into [`LABELS`]: `PAPER_RULES[k][i][j]` for output k, e term
/// i, ec term j.
pub const PAPER_RULES: [[[u8; 7]; 7]; 3] = [
    // Table 2: dkp, rows e = NB .. PB, columns ec = NB .. PB
    [
        [6, 6, 5, 5, 4, 3, 3],
        [6, 6, 5, 4, 4, 3, 2],
        [5, 5, 5, 4, 3, 2, 2],
        [5, 5, 4, 3, 2, 1, 1],
        [4, 4, 3, 2, 2, 1, 1],
        [4, 3, 2, 1, 1, 1, 0],
        [3, 3, 1, 1, 1, 0, 0],
    ],
    // Table 3: dki, rows e = NB .. PB, columns ec = NB .. PB
    [
        [0, 0, 1, 1, 2, 3, 3],
        [0, 0, 1, 2, 2, 3, 3],
        [0, 1, 2, 2, 3, 4, 4],
        [1, 1, 2, 3, 4, 5, 5],
        [1, 2, 3, 4, 4, 5, 6],
        [3, 3, 4, 4, 5, 6, 6],
        [3, 3, 4, 5, 5, 6, 6],
    ],
    // Table 4: dkd, rows e = NB .. PB, columns ec = NB .. PB
    [
        [4, 2, 0, 0, 0, 1, 4],
        [4, 2, 0, 1, 1, 2, 3],
        [3, 2, 1, 1, 2, 2, 3],
        [3, 2, 2, 2, 2, 2, 3],
        [3, 3, 3, 3, 3, 3, 3],
        [6, 2, 4, 4, 4, 4, 6],
        [6, 5, 5, 5, 4, 4, 6],
    ],
];

fn variable<T: Real>(((min, max), shapes): &PaperVariable) -> Variable<T> {
    let mut converted = [Shape::Triangle(T::zero(), T::zero(), T::zero()); 7];
    for (c, s) in converted.iter_mut().zip(shapes) {
        *c = match *s {
            Shape::Triangle(a, b, c) => Shape::Triangle(T::of(a), T::of(b), T::of(c)),
            Shape::Trapezoid(a, b, c, d) => {
                Shape::Trapezoid(T::of(a), T::of(b), T::of(c), T::of(d))
            }
            Shape::LeftShoulder(a, b) => Shape::LeftShoulder(T::of(a), T::of(b)),
            Shape::RightShoulder(a, b) => Shape::RightShoulder(T::of(a), T::of(b)),
        };
    }
    match Variable::from_shapes(T::of(*min), T::of(*max), &converted) {
        Ok(v) => v,
        // The constants above are well formed (a test builds them); no path reaches here.
        Err(_) => unreachable!("the paper's variables are valid"),
    }
}

fn table(rules: &[[u8; 7]; 7]) -> RuleTable {
    let mut t = [[0u8; MAX_TERMS]; MAX_TERMS];
    for (row, r) in t.iter_mut().zip(rules) {
        row[..7].copy_from_slice(r);
    }
    t
}

/// The paper's rule base in `T`.
pub fn paper<T: Real>() -> Engine<T> {
    let [kp, ki, kd] = &PAPER_OUTPUTS;
    let outputs = [
        (variable(kp), table(&PAPER_RULES[0])),
        (variable(ki), table(&PAPER_RULES[1])),
        (variable(kd), table(&PAPER_RULES[2])),
    ];
    match Engine::new(variable(&PAPER_E), variable(&PAPER_E), outputs) {
        Ok(e) => e,
        Err(_) => unreachable!("the paper's rules name existing terms"),
    }
}
