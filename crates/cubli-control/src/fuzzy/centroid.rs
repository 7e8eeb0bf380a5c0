//! Defuzzification: the exact centroid of the aggregated set, MATLAB's sampled centroid and the
//! paper's weighted average.

use super::{Defuzz, MAX_TERMS, Piece, Variable};
use crate::Real;

/// Candidate breakpoints of an aggregated set: universe ends, term corners, clip crossings and
/// crossings between the pieces of every pair of terms.
const MAX_BREAKPOINTS: usize = 2 + MAX_TERMS * 6 + MAX_TERMS * (MAX_TERMS - 1) / 2 * 9;

/// Breakpoints of at most four active sets (the usual case: each input activates two
/// neighbouring terms), small enough that clearing them costs little.
const FEW_BREAKPOINTS: usize = 2 + 4 * 6 + 6 * 9;

/// The aggregated set and its slope at `y` inside a linear piece, over the active terms
/// `active` only (the others add nothing). Inside a piece no two sets cross, so the largest
/// set's slope is the aggregate's.
#[inline]
fn aggregated_with_slope<T: Real>(
    var: &Variable<T>,
    levels: &[T; MAX_TERMS],
    active: &[usize],
    y: T,
) -> (T, T) {
    let mut best = (T::zero(), T::zero());
    for &k in active {
        let v = var.terms[k].clipped_with_slope(levels[k], y);
        if v.0 > best.0 {
            best = v;
        }
    }
    best
}

/// The aggregated set at `y`: the max over terms of min(level, membership).
#[inline]
pub(super) fn aggregated<T: Real>(var: &Variable<T>, levels: &[T; MAX_TERMS], y: T) -> T {
    let mut m = T::zero();
    for (t, &l) in var.terms().iter().zip(levels) {
        if l > T::zero() {
            m = m.max(l.min(t.membership(y)));
        }
    }
    m
}

/// The number the clip `levels` of `var`'s terms give under `defuzz`; zero when no rule fires.
#[inline]
pub(super) fn defuzzify<T: Real>(var: &Variable<T>, levels: &[T; MAX_TERMS], defuzz: Defuzz) -> T {
    let zero = T::zero();
    let fired = levels[..var.n].iter().any(|&l| l > zero);
    if !fired {
        // No rule fires (inputs are clamped, so only with gaps between sets): no correction.
        return zero;
    }
    match defuzz {
        Defuzz::WeightedAverage => {
            let (mut num, mut den) = (zero, zero);
            for (t, &l) in var.terms().iter().zip(levels) {
                num += l * t.centre;
                den += l;
            }
            num / den
        }
        Defuzz::Sampled(samples) => {
            let samples = samples.max(2);
            let (mut num, mut den) = (zero, zero);
            for s in 0..samples {
                let y =
                    var.min + (var.max - var.min) * T::of(s as f64) / T::of((samples - 1) as f64);
                let m = aggregated(var, levels, y);
                num += m * y;
                den += m;
            }
            if den > zero { num / den } else { zero }
        }
        Defuzz::Centroid => exact_centroid(var, levels),
    }
}

/// A fixed-capacity list of breakpoints inside a universe, its ends included.
struct Breakpoints<T, const N: usize> {
    points: [T; N],
    n: usize,
    min: T,
    max: T,
}

impl<T: Real, const N: usize> Breakpoints<T, N> {
    fn new(min: T, max: T) -> Self {
        let mut points = [T::zero(); N];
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
    fn push(&mut self, x: T) {
        if x > self.min && x < self.max && self.n < N {
            self.points[self.n] = x;
            self.n += 1;
        }
    }
}

/// The centroid of the aggregated set, exact: in closed form when the terms form a chain
/// ([`chained_centroid`]), else between consecutive breakpoints, where the set is linear, each
/// interval's area and moment following from its value and slope at the interval's middle (an
/// interior point, which also makes vertical edges harmless).
pub(super) fn exact_centroid<T: Real>(var: &Variable<T>, levels: &[T; MAX_TERMS]) -> T {
    if var.chained {
        return chained_centroid(var, levels);
    }
    let active = levels[..var.n].iter().filter(|l| **l > T::zero()).count();
    if active <= 4 {
        centroid_with::<T, FEW_BREAKPOINTS>(var, levels)
    } else {
        centroid_with::<T, MAX_BREAKPOINTS>(var, levels)
    }
}

/// [`exact_centroid`] with room for `N` breakpoints.
pub(super) fn centroid_with<T: Real, const N: usize>(
    var: &Variable<T>,
    levels: &[T; MAX_TERMS],
) -> T {
    let zero = T::zero();
    let mut bp = Breakpoints::<T, N>::new(var.min, var.max);
    let mut on = [0usize; MAX_TERMS];
    let mut n_on = 0;
    // Where any active set is nonzero: outside, the aggregated set is zero and adds nothing.
    let (mut support_lo, mut support_hi) = (T::INFINITY, -T::INFINITY);
    for (k, t) in var.terms().iter().enumerate() {
        if levels[k] > zero {
            on[n_on] = k;
            n_on += 1;
            support_lo = support_lo.min(t.a);
            support_hi = support_hi.max(t.d);
        }
    }
    let on = &on[..n_on];
    let active = |k: usize| levels[k] > zero;
    for (k, t) in var.terms().iter().enumerate() {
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
        for (m, u) in var.terms().iter().enumerate().skip(k + 1) {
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
    let n = bp.n;
    let points = &mut bp.points[..n];
    points.sort_unstable_by(T::total_cmp);
    let (half, twelve) = (T::of(0.5), T::of(12.0));
    let (mut area, mut moment) = (zero, zero);
    for w in points.windows(2) {
        let (x0, x1) = (w[0], w[1]);
        let h = x1 - x0;
        if h <= zero || x1 <= support_lo || x0 >= support_hi {
            continue;
        }
        let mid = half * (x0 + x1);
        let (mean, slope) = aggregated_with_slope(var, levels, on, mid);
        area += h * mean;
        moment += h * (mid * mean + slope * h * h / twelve);
    }
    if area > zero { moment / area } else { zero }
}

/// The integrals over t in [0, 1] of f = max(min(l, 1 - t), min(r, t)) and of t f: the
/// aggregate between two neighbouring plateaus of a chain, whose terms are 1 - t (clipped at
/// l) and t (clipped at r) there. The two clipped terms cross at the height min(l, r, 1/2),
/// at t = c: l when l is the least, 1 - r when r is, else 1/2. Before c the left term (flat
/// at l up to p = min(1 - l, c), then 1 - t), after it the right one (t up to q = max(r, c),
/// then flat at r).
#[inline(always)]
pub(super) fn span<T: Real>(l: T, r: T) -> (T, T) {
    let (one, half, third) = (T::one(), T::of(0.5), T::of(1.0 / 3.0));
    // Four pieces, each integral with its length as a factor (no cancellation when short):
    // flat l on [0, p], 1 - t on [p, c], t on [c, q], flat r on [q, 1]. Where a piece has no
    // length its terms are left out (they would add zeros: the same bits).
    if l <= r && l <= half {
        // c = p = l (the left term is flat up to the crossing), q = r.
        let (rise, tail) = (r - l, one - r);
        let area = l * l + rise * (l + r) * half + r * tail;
        let moment =
            l * l * l * half + rise * (l * l + l * r + r * r) * third + r * tail * (one + r) * half;
        (area, moment)
    } else if r < l && r <= half {
        // c = q = 1 - r (the right term is flat from the crossing), p = 1 - l.
        let (c, p) = (one - r, one - l);
        let (fall, tail) = (c - p, one - c);
        let area = l * p + fall * (one - (p + c) * half) + r * tail;
        let moment = l * p * p * half
            + fall * ((p + c) * half - (p * p + p * c + c * c) * third)
            + r * tail * (one + c) * half;
        (area, moment)
    } else {
        // Both above 1/2: c = 1/2, p = 1 - l, q = r.
        let (c, p, q) = (half, one - l, r);
        let (fall, rise, tail) = (c - p, q - c, one - q);
        let area = l * p + fall * (one - (p + c) * half) + rise * (c + q) * half + r * tail;
        let moment = l * p * p * half
            + fall * ((p + c) * half - (p * p + p * c + c * c) * third)
            + rise * (c * c + c * q + q * q) * third
            + r * tail * (one + q) * half;
        (area, moment)
    }
}

/// [`span`] with nothing on the left (l = 0, r > 0): c = p = 0 and q = r, so the terms that
/// vanish are left out; every remaining operation is [`span`]'s, so the bits are the same.
#[inline(always)]
pub(super) fn span_rising<T: Real>(r: T) -> (T, T) {
    let (one, half, third) = (T::one(), T::of(0.5), T::of(1.0 / 3.0));
    let tail = one - r;
    let area = r * r * half + r * tail;
    let moment = r * (r * r) * third + r * tail * (one + r) * half;
    (area, moment)
}

/// [`span`] with nothing on the right (l > 0, r = 0): c = q = 1 and p = 1 - l, so the terms
/// that vanish are left out; every remaining operation is [`span`]'s, so the bits are the same.
#[inline(always)]
pub(super) fn span_falling<T: Real>(l: T) -> (T, T) {
    let (one, half, third) = (T::one(), T::of(0.5), T::of(1.0 / 3.0));
    let p = one - l;
    let fall = one - p;
    let area = l * p + fall * (one - (p + one) * half);
    let moment = l * p * p * half + fall * ((p + one) * half - (p * p + p + one) * third);
    (area, moment)
}

/// The exact centroid of a chain's aggregate in closed form: the plateaus of the fired terms
/// (flat at their levels) and the spans beside them (see [`span`]); nothing else is nonzero.
/// One divide, no sorting.
pub(super) fn chained_centroid<T: Real>(var: &Variable<T>, levels: &[T; MAX_TERMS]) -> T {
    let mut own = [T::zero(); MAX_TERMS + 1];
    own[..MAX_TERMS].copy_from_slice(levels);
    take_chained_centroid(var, &mut own, 0, var.n - 1)
}

/// [`chained_centroid`] when the fired terms are known to lie within `lo..=hi`, leaving
/// `levels` all zero (for the next output, without clearing it again): only those terms are
/// visited, in the same order, so the sums are the same bits (the terms outside add nothing).
/// The level after the last term's is zero.
#[inline(always)]
pub(super) fn take_chained_centroid<T: Real>(
    var: &Variable<T>,
    levels: &mut [T; MAX_TERMS + 1],
    lo: usize,
    hi: usize,
) -> T {
    let zero = T::zero();
    let (mut area, mut moment) = (zero, zero);
    let mut left = zero;
    // Within the arrays whatever the caller says, so that indexing needs no checks.
    let hi = hi.min(MAX_TERMS - 1);
    let mut k = lo;
    while k <= hi {
        let level = core::mem::replace(&mut levels[k], zero);
        if level > zero {
            let next = levels[k + 1];
            chain_piece(&var.pieces[k], left, level, next, &mut area, &mut moment);
        }
        left = level;
        k += 1;
    }
    if area > zero { moment / area } else { zero }
}

/// What a fired term of a chain (its piece `p`), clipped at `level`, adds to the aggregate's
/// area and moment, with its neighbours clipped at `left` and `next`: its plateau (within the
/// universe), its rising edge (shared with the term before), and, when the next term does not
/// fire, its falling edge alone (the next term's rising edge, or the last term's own). A term
/// that does not fire adds nothing: its neighbours' edges are theirs.
#[inline(always)]
fn chain_piece<T: Real>(p: &Piece<T>, left: T, level: T, next: T, area: &mut T, moment: &mut T) {
    let zero = T::zero();
    if p.h > zero {
        *area += level * p.h;
        *moment += level * p.h * p.ends * T::of(0.5);
    }
    if p.rise > zero {
        let w = p.rise;
        let (a, b) = if left > zero {
            span(left, level)
        } else {
            span_rising(level)
        };
        *area += w * a;
        *moment += w * (p.rise_from * a + w * b);
    }
    if next <= zero && p.fall > zero {
        let w = p.fall;
        let (a, b) = span_falling(level);
        *area += w * a;
        *moment += w * (p.fall_from * a + w * b);
    }
}
