//! A Mamdani fuzzy inference engine for two inputs (e, ec) and three outputs (the corrections
//! dkp, dki, dkd), as the paper uses it: AND = min, implication = min (clip), aggregation =
//! max, then defuzzification.
//!
//! Everything is in fixed memory: at most [`MAX_TERMS`] terms per variable, the rule tables
//! as `[[u8; MAX_TERMS]; MAX_TERMS]`, the centroid's scratch on the stack. A rule base that
//! does not fit, or is not well formed, is refused by the constructors with a [`FuzzyError`];
//! inference itself cannot fail (inputs are clamped onto their universes).

mod centroid;
mod paper;

use core::fmt;

use crate::Real;
pub use paper::{LABELS, PAPER_E, PAPER_OUTPUTS, PAPER_RULES, PaperVariable, paper};

/// Most terms a variable may have (the paper uses seven).
pub const MAX_TERMS: usize = 9;
/// Most grid lines of a variable: its two ends and the four corners of every term.
pub const MAX_KNOTS: usize = 2 + 4 * MAX_TERMS;

/// A membership function: its corners on the variable's universe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape<T> {
    /// Zero outside [a, c], one at b.
    Triangle(T, T, T),
    /// Zero outside [a, d], one on [b, c].
    Trapezoid(T, T, T, T),
    /// One up to b, zero from c.
    LeftShoulder(T, T),
    /// Zero up to a, one from b.
    RightShoulder(T, T),
}

/// Which variable of a rule base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// The scaled error input.
    E,
    /// The scaled error-rate input.
    Ec,
    /// Output k (0 dkp, 1 dki, 2 dkd).
    Output(usize),
}

/// Why a rule base was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FuzzyError {
    /// The universe is not a finite range with min < max.
    Universe,
    /// A variable has no terms or more than [`MAX_TERMS`].
    TermCount(usize),
    /// Term k's corners are not numbers in increasing order.
    Corners(usize),
    /// A rule names an output term that does not exist: (output, e term, ec term).
    Rule(usize, usize, usize),
}

impl fmt::Display for FuzzyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FuzzyError::Universe => write!(f, "must be a finite range with min < max"),
            FuzzyError::TermCount(n) => write!(f, "must have 1 to {MAX_TERMS} terms, got {n}"),
            FuzzyError::Corners(k) => {
                write!(f, "term {k}: corners must be numbers in increasing order")
            }
            FuzzyError::Rule(o, i, j) => {
                write!(f, "output {o}, rule [{i}][{j}]: no such output term")
            }
        }
    }
}

/// Checks a universe (min, max): finite, min < max.
pub fn check_universe<T: Real>(min: T, max: T) -> Result<(), FuzzyError> {
    if min.is_finite() && max.is_finite() && min < max {
        Ok(())
    } else {
        Err(FuzzyError::Universe)
    }
}

/// Checks a number of terms: 1 to [`MAX_TERMS`].
pub fn check_count(n: usize) -> Result<(), FuzzyError> {
    if n == 0 || n > MAX_TERMS {
        Err(FuzzyError::TermCount(n))
    } else {
        Ok(())
    }
}

/// A term as trapezoid corners a <= b <= c <= d; shoulders use infinite corners.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term<T> {
    a: T,
    b: T,
    c: T,
    d: T,
    /// The representative point of the set for the weighted average: the peak (the middle of
    /// the top), or the universe end for a shoulder.
    centre: T,
}

impl<T: Real> Term<T> {
    /// A placeholder for the unused slots of a variable (never read: a variable reads only
    /// its first n terms).
    fn unused() -> Self {
        let zero = T::zero();
        Term {
            a: zero,
            b: zero,
            c: zero,
            d: zero,
            centre: zero,
        }
    }

    /// Term `k` of a variable on [min, max] with this shape; refused unless its corners are
    /// numbers in increasing order.
    pub fn new(shape: Shape<T>, min: T, max: T, k: usize) -> Result<Self, FuzzyError> {
        let inf = T::INFINITY;
        let (a, b, c, d, centre) = match shape {
            Shape::Triangle(a, b, c) => (a, b, b, c, b),
            Shape::Trapezoid(a, b, c, d) => (a, b, c, d, (b + c) / T::of(2.0)),
            Shape::LeftShoulder(c, d) => (-inf, -inf, c, d, min),
            Shape::RightShoulder(a, b) => (a, b, inf, inf, max),
        };
        let corners = [a, b, c, d];
        if corners.iter().any(|x| x.is_nan()) || !(a <= b && b <= c && c <= d) {
            return Err(FuzzyError::Corners(k));
        }
        Ok(Term { a, b, c, d, centre })
    }

    /// The shape this term was made from (a trapezoid with a one-point top reads back as
    /// the triangle it equals): `Term::new(t.shape(), min, max, k)` rebuilds `t`.
    pub fn shape(&self) -> Shape<T> {
        let inf = T::INFINITY;
        if self.a == -inf {
            Shape::LeftShoulder(self.c, self.d)
        } else if self.d == inf {
            Shape::RightShoulder(self.a, self.b)
        } else if self.b == self.c {
            Shape::Triangle(self.a, self.b, self.d)
        } else {
            Shape::Trapezoid(self.a, self.b, self.c, self.d)
        }
    }

    /// The term in another scalar type, each corner rounded to it.
    pub fn cast<U: Real>(&self) -> Term<U> {
        let c = T::cast::<U>;
        Term {
            a: c(self.a),
            b: c(self.b),
            c: c(self.c),
            d: c(self.d),
            centre: c(self.centre),
        }
    }

    /// The membership of `x`, 0 to 1.
    #[inline]
    pub fn membership(&self, x: T) -> T {
        let (zero, one) = (T::zero(), T::one());
        if x < self.a || x > self.d {
            zero
        } else if x < self.b {
            (x - self.a) / (self.b - self.a)
        } else if x <= self.c {
            one
        } else if x < self.d {
            (self.d - x) / (self.d - self.c)
        } else {
            zero
        }
    }

    /// The membership clipped at `level`, and its slope, at `x` inside a linear piece.
    #[inline]
    fn clipped_with_slope(&self, level: T, x: T) -> (T, T) {
        let (zero, one) = (T::zero(), T::one());
        let (m, slope) = if x < self.a || x > self.d {
            (zero, zero)
        } else if x < self.b {
            let s = one / (self.b - self.a);
            ((x - self.a) * s, s)
        } else if x <= self.c {
            (one, zero)
        } else if x < self.d {
            let s = one / (self.d - self.c);
            ((self.d - x) * s, -s)
        } else {
            (zero, zero)
        };
        if m > level { (level, zero) } else { (m, slope) }
    }

    /// The term's lines, clipped at `level`: (slope, intercept) of the rising edge, the flat
    /// top and the falling edge (edges that do not exist are left out).
    fn lines(&self, level: T) -> impl Iterator<Item = (T, T)> {
        let one = T::one();
        let rise = (self.b > self.a && self.a.is_finite()).then(|| {
            let s = one / (self.b - self.a);
            (s, -s * self.a)
        });
        let fall = (self.d > self.c && self.d.is_finite()).then(|| {
            let s = -one / (self.d - self.c);
            (s, -s * self.d)
        });
        rise.into_iter().chain(Some((T::zero(), level))).chain(fall)
    }
}

/// A variable: its universe and its terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable<T> {
    min: T,
    max: T,
    terms: [Term<T>; MAX_TERMS],
    n: usize,
    /// Whether the terms form a chain, as the paper's seven sets do: each term's falling edge
    /// is the next term's rising edge (c_k = a_k+1, d_k = b_k+1), every finite corner inside
    /// the universe. Then between two neighbouring plateaus only those two terms are nonzero,
    /// with memberships 1 - t and t, and the centroid has a closed form
    /// (`centroid::chained_centroid`).
    chained: bool,
    /// What the closed-form centroid reads of each term, worked out once.
    pieces: [Piece<T>; MAX_TERMS],
}

/// A term's plateau within the universe and its two edges, as the closed-form centroid uses
/// them (the same values it would compute each time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Piece<T> {
    /// The plateau's length within the universe (zero or less: none).
    pub(super) h: T,
    /// The plateau's two ends summed.
    pub(super) ends: T,
    /// The rising edge's width (zero: none, as a left shoulder's).
    pub(super) rise: T,
    /// Where the rising edge starts (a).
    pub(super) rise_from: T,
    /// The falling edge's width (zero: none, as a right shoulder's); in a chain it is the next
    /// term's rising edge.
    pub(super) fall: T,
    /// Where the falling edge starts (c).
    pub(super) fall_from: T,
}

/// The pieces of `terms` on [min, max].
fn pieces<T: Real>(min: T, max: T, terms: &[Term<T>]) -> [Piece<T>; MAX_TERMS] {
    let zero = T::zero();
    let mut out = [Piece {
        h: zero,
        ends: zero,
        rise: zero,
        rise_from: zero,
        fall: zero,
        fall_from: zero,
    }; MAX_TERMS];
    for (p, t) in out.iter_mut().zip(terms) {
        let x0 = t.b.greater(min);
        let x1 = t.c.lesser(max);
        let edge = |from: T, to: T| {
            if from.is_finite() && to > from {
                to - from
            } else {
                zero
            }
        };
        *p = Piece {
            h: x1 - x0,
            ends: x0 + x1,
            rise: edge(t.a, t.b),
            rise_from: t.a,
            fall: if t.d.is_finite() {
                edge(t.c, t.d)
            } else {
                zero
            },
            fall_from: t.c,
        };
    }
    out
}

/// Whether `terms` on [min, max] form a chain (see `Variable::chained`).
fn is_chain<T: Real>(min: T, max: T, terms: &[Term<T>]) -> bool {
    let inside = |x: T| !x.is_finite() || (x >= min && x <= max);
    terms
        .iter()
        .all(|t| inside(t.a) && inside(t.b) && inside(t.c) && inside(t.d))
        && terms
            .windows(2)
            .all(|w| w[0].c == w[1].a && w[0].d == w[1].b)
}

impl<T: Real> Variable<T> {
    /// A variable on [min, max] with these terms (refused unless the universe is a finite
    /// range and there are 1 to [`MAX_TERMS`] terms).
    pub fn new(min: T, max: T, terms: &[Term<T>]) -> Result<Self, FuzzyError> {
        check_universe(min, max)?;
        check_count(terms.len())?;
        let mut all = [Term::unused(); MAX_TERMS];
        all[..terms.len()].copy_from_slice(terms);
        Ok(Self {
            min,
            max,
            terms: all,
            n: terms.len(),
            chained: is_chain(min, max, terms),
            pieces: pieces(min, max, terms),
        })
    }

    /// A variable from shapes, each checked as [`Term::new`] does.
    pub fn from_shapes(min: T, max: T, shapes: &[Shape<T>]) -> Result<Self, FuzzyError> {
        check_universe(min, max)?;
        check_count(shapes.len())?;
        let mut terms = [Term::unused(); MAX_TERMS];
        for (k, s) in shapes.iter().enumerate() {
            terms[k] = Term::new(*s, min, max, k)?;
        }
        Self::new(min, max, &terms[..shapes.len()])
    }

    /// The variable in another scalar type, every number rounded to it.
    pub fn cast<U: Real>(&self) -> Variable<U> {
        let mut terms = [Term::unused(); MAX_TERMS];
        for (t, s) in terms.iter_mut().zip(self.terms()) {
            *t = s.cast();
        }
        let (min, max) = (self.min.cast(), self.max.cast());
        Variable {
            min,
            max,
            terms,
            n: self.n,
            chained: is_chain(min, max, &terms[..self.n]),
            pieces: pieces(min, max, &terms[..self.n]),
        }
    }

    /// The universe (min, max).
    pub fn universe(&self) -> (T, T) {
        (self.min, self.max)
    }

    /// The terms.
    pub fn terms(&self) -> &[Term<T>] {
        &self.terms[..self.n]
    }

    /// The grid lines a table needs: the universe ends and every term corner inside,
    /// increasing and distinct.
    pub fn knots(&self) -> Knots<T> {
        let mut k = Knots {
            points: [self.min; MAX_KNOTS],
            n: 0,
        };
        k.points[0] = self.min;
        k.points[1] = self.max;
        k.n = 2;
        for t in self.terms() {
            for x in [t.a, t.b, t.c, t.d] {
                if x > self.min && x < self.max {
                    k.points[k.n] = x;
                    k.n += 1;
                }
            }
        }
        let points = &mut k.points[..k.n];
        points.sort_unstable_by(T::total_cmp);
        let mut kept = 0;
        for i in 0..k.n {
            if kept == 0 || k.points[i] != k.points[kept - 1] {
                k.points[kept] = k.points[i];
                kept += 1;
            }
        }
        k.n = kept;
        k
    }

    /// The memberships of `x` (clamped onto the universe) in each term.
    #[inline]
    fn memberships(&self, x: T, out: &mut [T; MAX_TERMS]) {
        let x = x.clamp(self.min, self.max);
        for (o, t) in out.iter_mut().zip(self.terms()) {
            *o = t.membership(x);
        }
    }

    /// The terms of a chain that `x` (clamped onto the universe) belongs to, at most two
    /// (term, membership) pairs, each membership the same number [`Term::membership`] gives,
    /// and how many; the pairs after them are (0, 0). A NaN belongs to none.
    #[inline]
    fn fired(&self, x: T) -> ([(usize, T); 2], usize) {
        let zero = T::zero();
        let x = x.clamp(self.min, self.max);
        let none = [(0, zero); 2];
        let terms = self.terms();
        for (k, t) in terms.iter().enumerate() {
            if x <= t.c {
                if x >= t.b {
                    return ([(k, T::one()), (0, zero)], 1);
                }
                // On term k's rising edge, term k - 1's falling one: the same corners.
                let rise = (x - t.a) / (t.b - t.a);
                if k == 0 {
                    return ([(k, rise), (0, zero)], 1);
                }
                return ([(k - 1, (t.b - x) / (t.b - t.a)), (k, rise)], 2);
            }
        }
        let last = &terms[self.n - 1];
        if x < last.d {
            (
                [(self.n - 1, (last.d - x) / (last.d - last.c)), (0, zero)],
                1,
            )
        } else {
            (none, 0)
        }
    }
}

/// A variable's grid lines, at most [`MAX_KNOTS`].
#[derive(Debug, Clone, Copy)]
pub struct Knots<T> {
    points: [T; MAX_KNOTS],
    n: usize,
}

impl<T> Knots<T> {
    /// The lines, increasing.
    pub fn as_slice(&self) -> &[T] {
        &self.points[..self.n]
    }
}

/// A rule table: `rules[i][j]` is the output term for e term i and ec term j.
pub type RuleTable = [[u8; MAX_TERMS]; MAX_TERMS];

/// How the aggregated output set becomes a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Defuzz {
    /// The exact centroid of the piecewise-linear aggregated set.
    #[default]
    Centroid,
    /// MATLAB's centroid: a plain sum over this many evenly spaced samples of the universe
    /// (at least two).
    Sampled(usize),
    /// The paper's eq. (12): the average of the set centres weighted by their clip levels.
    WeightedAverage,
}

/// One output: its variable and its rule table.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Output<T> {
    variable: Variable<T>,
    rules: RuleTable,
}

/// A rule base: two inputs, three outputs, room for nine terms each, with what the closed-form
/// centroid reads of each term worked out (4384 bytes in f64, 2344 in f32).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Engine<T> {
    e: Variable<T>,
    ec: Variable<T>,
    outputs: [Output<T>; 3],
}

impl<T: Real> Engine<T> {
    /// The rule base with these inputs and outputs (variable and rule table each); refused if
    /// a rule names an output term that does not exist. Entries beyond the inputs' terms are
    /// not read.
    pub fn new(
        e: Variable<T>,
        ec: Variable<T>,
        outputs: [(Variable<T>, RuleTable); 3],
    ) -> Result<Self, FuzzyError> {
        for (o, (v, rules)) in outputs.iter().enumerate() {
            for (i, row) in rules.iter().enumerate().take(e.n) {
                for (j, &r) in row.iter().enumerate().take(ec.n) {
                    if usize::from(r) >= v.n {
                        return Err(FuzzyError::Rule(o, i, j));
                    }
                }
            }
        }
        let [a, b, c] = outputs;
        let out = |(variable, rules)| Output { variable, rules };
        Ok(Self {
            e,
            ec,
            outputs: [out(a), out(b), out(c)],
        })
    }

    /// The rule base in another scalar type (an f64 rule file run in f32), every number
    /// rounded to it; the rules are the same.
    pub fn cast<U: Real>(&self) -> Engine<U> {
        let out = |o: &Output<T>| Output {
            variable: o.variable.cast(),
            rules: o.rules,
        };
        Engine {
            e: self.e.cast(),
            ec: self.ec.cast(),
            outputs: [
                out(&self.outputs[0]),
                out(&self.outputs[1]),
                out(&self.outputs[2]),
            ],
        }
    }

    /// The e input.
    pub fn e(&self) -> &Variable<T> {
        &self.e
    }

    /// The ec input.
    pub fn ec(&self) -> &Variable<T> {
        &self.ec
    }

    /// Output `k`'s variable (0 dkp, 1 dki, 2 dkd; clamped to 2).
    pub fn output(&self, k: usize) -> &Variable<T> {
        &self.outputs[k.min(2)].variable
    }

    /// Output `k`'s rule table (0 dkp, 1 dki, 2 dkd; clamped to 2).
    pub fn rules(&self, k: usize) -> &RuleTable {
        &self.outputs[k.min(2)].rules
    }

    /// Infers (dkp, dki, dkd) for inputs already scaled onto their universes (clamped there).
    #[inline]
    pub fn infer(&self, e: T, ec: T, defuzz: Defuzz) -> [T; 3] {
        if self.e.chained && self.ec.chained {
            return self.infer_chained(e, ec, defuzz);
        }
        let zero = T::zero();
        let mut mu_e = [zero; MAX_TERMS];
        let mut mu_ec = [zero; MAX_TERMS];
        self.e.memberships(e, &mut mu_e);
        self.ec.memberships(ec, &mut mu_ec);
        let mut result = [zero; 3];
        for (r, out) in result.iter_mut().zip(&self.outputs) {
            let levels = self.levels(out, &mu_e, &mu_ec);
            *r = centroid::defuzzify(&out.variable, &levels, defuzz);
        }
        result
    }

    /// [`Engine::infer`] when both inputs are chains: only the (at most 2 x 2) rules of the
    /// terms the inputs belong to are visited, with the same clip levels as every rule gives,
    /// and a chained output's centroid visits only the terms they fire.
    #[inline]
    fn infer_chained(&self, e: T, ec: T, defuzz: Defuzz) -> [T; 3] {
        let zero = T::zero();
        // Always two by two: a pair not there has membership zero and fires nothing, and the
        // fixed count unrolls.
        let (fe, _) = self.e.fired(e);
        let (fec, _) = self.ec.fired(ec);
        let mut result = [zero; 3];
        // Zero at the start of every output: the chain's centroid clears what it reads. One
        // more than the terms, always zero: the term after the last reads it as its neighbour.
        let mut levels = [zero; MAX_TERMS + 1];
        for (r, out) in result.iter_mut().zip(&self.outputs) {
            // The fired output terms' range: the chain's centroid visits only it.
            let (mut lo, mut hi) = (MAX_TERMS, 0);
            for &(i, me) in &fe {
                for &(j, mec) in &fec {
                    let w = if me < mec { me } else { mec };
                    let k = usize::from(out.rules[i][j]);
                    if w > levels[k] {
                        levels[k] = w;
                        lo = lo.min(k);
                        hi = hi.max(k);
                    }
                }
            }
            *r = match defuzz {
                Defuzz::Centroid if out.variable.chained && lo <= hi => {
                    centroid::take_chained_centroid(&out.variable, &mut levels, lo, hi)
                }
                _ => {
                    let mut first = [zero; MAX_TERMS];
                    first.copy_from_slice(&levels[..MAX_TERMS]);
                    let r = centroid::defuzzify(&out.variable, &first, defuzz);
                    levels = [zero; MAX_TERMS + 1];
                    r
                }
            };
        }
        result
    }

    /// The clip level of each of `out`'s terms: the max over rules of min(mu_e, mu_ec).
    #[inline]
    fn levels(
        &self,
        out: &Output<T>,
        mu_e: &[T; MAX_TERMS],
        mu_ec: &[T; MAX_TERMS],
    ) -> [T; MAX_TERMS] {
        let zero = T::zero();
        let mut levels = [zero; MAX_TERMS];
        for (row, &me) in out.rules.iter().zip(&mu_e[..self.e.n]) {
            if me == zero {
                continue;
            }
            for (&rule, &mec) in row.iter().zip(&mu_ec[..self.ec.n]) {
                if mec == zero {
                    continue;
                }
                let w = me.min(mec);
                let k = usize::from(rule);
                if w > levels[k] {
                    levels[k] = w;
                }
            }
        }
        levels
    }
}

/// Something that gives the gain corrections (dkp, dki, dkd) for scaled inputs: the engine
/// with its defuzzification, or a table of it.
pub trait Corrections<T> {
    /// (dkp, dki, dkd) at the scaled inputs (e, ec).
    fn corrections(&self, e: T, ec: T) -> [T; 3];
}

/// An engine with the defuzzification it is read with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inference<T> {
    /// The rule base.
    pub engine: Engine<T>,
    /// How its sets become numbers.
    pub defuzz: Defuzz,
}

impl<T: Real> Corrections<T> for Inference<T> {
    #[inline]
    fn corrections(&self, e: T, ec: T) -> [T; 3] {
        self.engine.infer(e, ec, self.defuzz)
    }
}

#[cfg(test)]
mod tests;
