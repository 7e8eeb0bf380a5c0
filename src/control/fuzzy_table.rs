//! The fuzzy corrections tabulated once and interpolated: `Defuzz::Table(n)`.
//!
//! The exact centroid (dkp, dki, dkd) is a function of the two scaled inputs only, so it can be
//! computed once on a grid and read back bilinearly. The grid lines include every corner of
//! every input term (where the memberships bend), and each interval between two corners is cut
//! into `n` equal cells, so the table is exact on its nodes and bilinear between them. Between
//! corners the memberships are linear, but the min of two of them and the centroid's quotient
//! are not: the error left is measured when the table is built (against the exact centroid at
//! the centre and the edge midpoints of every cell) and reported as `max_error`.
//!
//! Building the paper's table at n = 16 takes a few milliseconds; tables are shared between
//! controllers of one process (a sweep builds thousands), keyed by the rule base and n.

use std::sync::{Arc, Mutex, OnceLock};

use super::fuzzy::{Defuzz, FuzzyEngine};

/// Largest cells per interval a scene may ask for (the paper's table then has 361 000 nodes,
/// 9 MB, built in about a second).
pub const MAX_CELLS: usize = 100;

/// Tables kept per process; the oldest is dropped beyond this.
const CACHE_SIZE: usize = 8;

/// Tables built so far: (the rule base's debug text, cells, table).
type Cache = Vec<(String, usize, Arc<GainTable>)>;

/// The corrections on a grid of (e, ec), bilinearly interpolated.
#[derive(Debug)]
pub struct GainTable {
    /// Grid coordinates along e and ec, increasing, universe ends included.
    e: Vec<f64>,
    ec: Vec<f64>,
    /// (dkp, dki, dkd) at node (i, j), at i * ec.len() + j.
    values: Vec<[f64; 3]>,
    /// Largest difference from the exact centroid found when building, per output.
    max_error: [f64; 3],
}

impl GainTable {
    /// The table of `engine`'s exact centroid with `cells` cells per interval between input
    /// corners, shared with any earlier request for the same rule base and `cells`.
    pub fn shared(engine: &FuzzyEngine, cells: usize) -> Arc<GainTable> {
        static CACHE: OnceLock<Mutex<Cache>> = OnceLock::new();
        let key = format!("{engine:?}");
        let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
        let lookup = |c: &Cache| {
            c.iter()
                .find(|(k, n, _)| *n == cells && *k == key)
                .map(|(_, _, t)| t.clone())
        };
        if let Some(t) = lookup(&cache.lock().unwrap_or_else(|p| p.into_inner())) {
            return t;
        }
        // Built outside the lock: two threads may both build it once; both results are equal.
        let table = Arc::new(GainTable::build(engine, cells));
        let mut c = cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(t) = lookup(&c) {
            return t;
        }
        if c.len() >= CACHE_SIZE {
            c.remove(0);
        }
        c.push((key, cells, table.clone()));
        table
    }

    /// Tabulates `engine`'s exact centroid with `cells` (>= 1) cells per interval.
    pub fn build(engine: &FuzzyEngine, cells: usize) -> GainTable {
        let cells = cells.max(1);
        let (knots_e, knots_ec) = engine.input_knots();
        let e = subdivide(&knots_e, cells);
        let ec = subdivide(&knots_ec, cells);
        let mut values = Vec::with_capacity(e.len() * ec.len());
        for &x in &e {
            for &y in &ec {
                values.push(engine.infer(x, y, Defuzz::Centroid));
            }
        }
        let mut table = GainTable {
            e,
            ec,
            values,
            max_error: [0.0; 3],
        };
        table.max_error = table.measure(engine);
        table
    }

    /// Largest error against the exact centroid at each cell's centre and edge midpoints.
    fn measure(&self, engine: &FuzzyEngine) -> [f64; 3] {
        let mut worst = [0.0f64; 3];
        for i in 0..self.e.len() - 1 {
            let (x0, x1) = (self.e[i], self.e[i + 1]);
            for j in 0..self.ec.len() - 1 {
                let (y0, y1) = (self.ec[j], self.ec[j + 1]);
                let (xm, ym) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
                for (x, y) in [(xm, ym), (xm, y0), (x0, ym)] {
                    let exact = engine.infer(x, y, Defuzz::Centroid);
                    let table = self.eval(x, y);
                    for k in 0..3 {
                        worst[k] = worst[k].max((exact[k] - table[k]).abs());
                    }
                }
            }
        }
        worst
    }

    /// (dkp, dki, dkd) at inputs already scaled onto their universes (clamped there).
    pub fn eval(&self, e: f64, ec: f64) -> [f64; 3] {
        let (i, u) = locate(&self.e, e);
        let (j, v) = locate(&self.ec, ec);
        let n = self.ec.len();
        let (a, b) = (self.values[i * n + j], self.values[i * n + j + 1]);
        let (c, d) = (
            self.values[(i + 1) * n + j],
            self.values[(i + 1) * n + j + 1],
        );
        let mut out = [0.0; 3];
        for k in 0..3 {
            let low = a[k] + v * (b[k] - a[k]);
            let high = c[k] + v * (d[k] - c[k]);
            out[k] = low + u * (high - low);
        }
        out
    }

    /// Largest difference from the exact centroid measured when building, per output
    /// (dkp, dki, dkd), in the output universes' units.
    pub fn max_error(&self) -> [f64; 3] {
        self.max_error
    }

    /// Nodes of the grid (e by ec).
    pub fn nodes(&self) -> (usize, usize) {
        (self.e.len(), self.ec.len())
    }
}

/// The knots with each interval cut into `cells` equal parts.
fn subdivide(knots: &[f64], cells: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity((knots.len() - 1) * cells + 1);
    for w in knots.windows(2) {
        for s in 0..cells {
            out.push(w[0] + (w[1] - w[0]) * s as f64 / cells as f64);
        }
    }
    out.push(knots[knots.len() - 1]);
    out
}

/// The cell `i` holding `x` (clamped to the grid) and the fraction of the way across it.
fn locate(grid: &[f64], x: f64) -> (usize, f64) {
    let last = grid.len() - 1;
    let x = x.clamp(grid[0], grid[last]);
    let i = grid.partition_point(|&g| g <= x).clamp(1, last) - 1;
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform points of [-7, 7]^2 (beyond the universes, to cover the clamping), seeded.
    fn probes(n: usize) -> impl Iterator<Item = (f64, f64)> {
        let mut s = 12345u64;
        let mut r = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 14.0 - 7.0
        };
        (0..n).map(move |_| (r(), r()))
    }

    fn worst_error(engine: &FuzzyEngine, table: &GainTable) -> [f64; 3] {
        let mut worst = [0.0f64; 3];
        for (x, y) in probes(100_000) {
            let (a, b) = (engine.infer(x, y, Defuzz::Centroid), table.eval(x, y));
            for k in 0..3 {
                worst[k] = worst[k].max((a[k] - b[k]).abs());
            }
        }
        worst
    }

    #[test]
    fn the_table_holds_the_exact_centroid_on_its_nodes() {
        let engine = FuzzyEngine::paper();
        let t = GainTable::build(&engine, 3);
        assert_eq!(t.nodes(), (19, 19));
        for &x in &t.e {
            for &y in &t.ec {
                let (a, b) = (engine.infer(x, y, Defuzz::Centroid), t.eval(x, y));
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() <= 1e-15, "({x}, {y}) output {k}");
                }
            }
        }
    }

    #[test]
    fn random_probes_stay_within_the_measured_error_which_shrinks_with_the_cells() {
        let engine = FuzzyEngine::paper();
        let mut last = [f64::INFINITY; 3];
        for cells in [4, 8, 16] {
            let t = GainTable::build(&engine, cells);
            let worst = worst_error(&engine, &t);
            for k in 0..3 {
                assert!(
                    worst[k] <= t.max_error()[k],
                    "{cells} cells, output {k}: {} above the measured {}",
                    worst[k],
                    t.max_error()[k]
                );
                // First order: the kinks of min() cross the cells, so doubling them about halves it.
                assert!(
                    t.max_error()[k] < 0.7 * last[k],
                    "{cells} cells, output {k}"
                );
            }
            last = t.max_error();
        }
    }

    #[test]
    fn one_table_is_shared_per_rule_base_and_size() {
        let engine = FuzzyEngine::paper();
        let (a, b) = (GainTable::shared(&engine, 2), GainTable::shared(&engine, 2));
        assert!(Arc::ptr_eq(&a, &b));
        assert!(!Arc::ptr_eq(&a, &GainTable::shared(&engine, 3)));
    }
}
