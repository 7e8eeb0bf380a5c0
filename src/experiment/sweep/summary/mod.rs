//! What a sweep found, computed from its `trials.csv` alone (so a merge of shards and a single
//! run summarise alike): per controller the survival rate with its 95 % interval, and per value
//! of each grid axis the survival rate of each controller.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use crate::record::table::{
    Align::{Left, Right},
    Table,
};
use serde::Serialize;

mod limits;

pub use limits::LimitSummary;

/// The rows of a `trials.csv`, by column name.
pub struct Rows {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Rows {
    /// Reads a `trials.csv` (the error column may be quoted and hold commas).
    pub fn read(path: &Path) -> std::io::Result<Self> {
        let text = crate::input::read_text(path, crate::input::TABLE_LIMIT)?;
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .unwrap_or_default()
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(super::rows::cells)
            .collect();
        Ok(Self { columns, rows })
    }

    pub(super) fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Whether `row`'s cell in column `k` holds `true`: the one reader of the booleans
    /// `rows.rs` writes (`survived`, `success`, `beyond`); a missing cell is false.
    pub fn flag(row: &[String], k: Option<usize>) -> bool {
        k.and_then(|k| row.get(k)).is_some_and(|v| v == "true")
    }
}

/// A proportion with its Wilson score interval at 95 %.
#[derive(Debug, Clone, Serialize)]
pub struct Rate {
    pub trials: u64,
    pub survived: u64,
    pub rate: f64,
    pub ci95: (f64, f64),
}

impl Rate {
    pub fn new(survived: u64, trials: u64) -> Self {
        let n = trials as f64;
        let (rate, ci95) = if trials == 0 {
            (f64::NAN, (0.0, 1.0))
        } else {
            let p = survived as f64 / n;
            let z = 1.959_963_984_540_054f64;
            let z2 = z * z;
            let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
            let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
            (p, ((centre - half).max(0.0), (centre + half).min(1.0)))
        };
        Self {
            trials,
            survived,
            rate,
            ci95,
        }
    }
}

/// One controller's account.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    pub controller: String,
    /// Trials that lasted their duration.
    #[serde(flatten)]
    pub rate: Rate,
    /// Trials that met the scene's goal (`success` in trials.csv).
    pub success: Rate,
    /// Trials that could not run (their reason is in trials.csv).
    pub failed: u64,
}

/// One value of an axis as its cell reads: a number, or text (a vector as `[x y z]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum AxisCell {
    Number(f64),
    Text(String),
}

impl AxisCell {
    pub(super) fn of(cell: &str) -> Self {
        match cell.parse::<f64>() {
            Ok(x) => AxisCell::Number(x),
            Err(_) => AxisCell::Text(cell.to_string()),
        }
    }

    /// The number, for pictures over the axis.
    pub fn number(&self) -> Option<f64> {
        match self {
            AxisCell::Number(x) => Some(*x),
            AxisCell::Text(_) => None,
        }
    }

    /// Numbers in order, then texts in order.
    pub(super) fn order(&self, other: &Self) -> std::cmp::Ordering {
        match (self, other) {
            (AxisCell::Number(a), AxisCell::Number(b)) => a.total_cmp(b),
            (AxisCell::Number(_), AxisCell::Text(_)) => std::cmp::Ordering::Less,
            (AxisCell::Text(_), AxisCell::Number(_)) => std::cmp::Ordering::Greater,
            (AxisCell::Text(a), AxisCell::Text(b)) => a.cmp(b),
        }
    }
}

impl fmt::Display for AxisCell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AxisCell::Number(x) => write!(f, "{x}"),
            AxisCell::Text(t) => f.write_str(t),
        }
    }
}

/// Survival per value of one axis.
#[derive(Debug, Clone, Serialize)]
pub struct AxisSummary {
    pub path: String,
    /// (value, controller, rate).
    pub values: Vec<(AxisCell, String, Rate)>,
}

/// The summary of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepSummary {
    pub sweep: String,
    /// Rows, the trials that could not run included.
    pub trials: u64,
    /// Trials that could not run (counted apart from every rate).
    pub failed: u64,
    pub controllers: Vec<ControllerSummary>,
    pub axes: Vec<AxisSummary>,
}

impl SweepSummary {
    /// Summarises `rows`; `axes` are the grid axes' paths (random axes have no marginal).
    pub fn of(sweep: &str, rows: &Rows, axes: &[String]) -> Self {
        let gi = rows.col("success");
        let (Some(ci), Some(si), Some(ei)) = (
            rows.col("controller"),
            rows.col("survived"),
            rows.col("ending"),
        ) else {
            return Self {
                sweep: sweep.into(),
                trials: 0,
                failed: 0,
                controllers: vec![],
                axes: vec![],
            };
        };
        let mut per: BTreeMap<String, (u64, u64, u64, u64)> = BTreeMap::new();
        for r in &rows.rows {
            let e = per
                .entry(r.get(ci).cloned().unwrap_or_default())
                .or_default();
            e.0 += 1;
            e.1 += u64::from(Rows::flag(r, Some(si)));
            e.2 += u64::from(r.get(ei).is_some_and(|s| s == "failed"));
            e.3 += u64::from(Rows::flag(r, gi));
        }
        // A trial that could not run is no outcome: the rates count only the trials that ran.
        let controllers: Vec<ControllerSummary> = per
            .into_iter()
            .map(|(c, (n, s, f, g))| ControllerSummary {
                controller: c,
                rate: Rate::new(s, n - f),
                success: Rate::new(g, n - f),
                failed: f,
            })
            .collect();
        let axes = axes
            .iter()
            .filter_map(|a| {
                let k = rows.col(a)?;
                let mut by: BTreeMap<(String, String), (AxisCell, u64, u64)> = BTreeMap::new();
                for r in rows
                    .rows
                    .iter()
                    .filter(|r| r.get(ei).is_none_or(|s| s != "failed"))
                {
                    let v = r.get(k).cloned().unwrap_or_default();
                    let x = AxisCell::of(&v);
                    let c = r.get(ci).cloned().unwrap_or_default();
                    let e = by.entry((v, c)).or_insert((x, 0, 0));
                    e.1 += 1;
                    e.2 += u64::from(Rows::flag(r, Some(si)));
                }
                let mut values: Vec<(AxisCell, String, Rate)> = by
                    .into_iter()
                    .map(|((_, c), (x, n, s))| (x, c, Rate::new(s, n)))
                    .collect();
                values.sort_by(|a, b| a.0.order(&b.0).then(a.1.cmp(&b.1)));
                Some(AxisSummary {
                    path: a.clone(),
                    values,
                })
            })
            .collect();
        Self {
            sweep: sweep.into(),
            trials: rows.rows.len() as u64,
            failed: controllers.iter().map(|c| c.failed).sum(),
            controllers,
            axes,
        }
    }
}

impl SweepSummary {
    /// The survival per controller, then one table per grid axis.
    pub fn tables(&self) -> Vec<Table> {
        let mut per = Table::new(
            "Survival per controller",
            &[
                ("controller", Left),
                ("trials", Right),
                ("survived", Right),
                ("rate", Right),
                ("95 % interval", Left),
                ("goal met", Right),
                ("rate", Right),
                ("95 % interval", Left),
                ("could not run", Right),
            ],
        );
        for c in &self.controllers {
            per.row(vec![
                c.controller.clone(),
                c.rate.trials.to_string(),
                c.rate.survived.to_string(),
                format!("{:.3}", c.rate.rate),
                format!("{:.3} to {:.3}", c.rate.ci95.0, c.rate.ci95.1),
                c.success.survived.to_string(),
                format!("{:.3}", c.success.rate),
                format!("{:.3} to {:.3}", c.success.ci95.0, c.success.ci95.1),
                c.failed.to_string(),
            ]);
        }
        let mut out = vec![per];
        for a in &self.axes {
            out.push(by_value(
                format!("Survival over {}", super::spec::axis_label(&a.path)),
                &a.path,
                "survived / trials (rate)",
                a.values.iter().map(|(v, c, r)| {
                    (
                        v,
                        c,
                        format!("{} / {} ({:.3})", r.survived, r.trials, r.rate),
                    )
                }),
            ));
        }
        out
    }
}

/// One row per value of an axis, one column per controller (`what` its cells say): a
/// comparison read along a row.
pub(super) fn by_value<'a>(
    title: String,
    path: &str,
    what: &str,
    cells: impl Iterator<Item = (&'a AxisCell, &'a String, String)>,
) -> Table {
    let mut values: Vec<&AxisCell> = Vec::new();
    let mut controllers: Vec<&String> = Vec::new();
    let mut at: BTreeMap<(String, &String), String> = BTreeMap::new();
    for (v, c, text) in cells {
        if !values.contains(&v) {
            values.push(v);
        }
        if !controllers.contains(&c) {
            controllers.push(c);
        }
        at.insert((v.to_string(), c), text);
    }
    let names: Vec<String> = controllers.iter().map(|c| format!("{c}: {what}")).collect();
    let mut columns: Vec<(&str, crate::record::table::Align)> = vec![(path, Right)];
    columns.extend(names.iter().map(|n| (n.as_str(), Right)));
    let mut t = Table::new(title, &columns);
    for v in values {
        let mut row = vec![v.to_string()];
        row.extend(controllers.iter().map(|c| {
            at.get(&(v.to_string(), *c))
                .cloned()
                .unwrap_or_else(|| "–".into())
        }));
        t.row(row);
    }
    t
}

/// The tables in Markdown, a blank line between them.
pub(super) fn markdown(f: &mut fmt::Formatter<'_>, tables: &[Table]) -> fmt::Result {
    for (i, t) in tables.iter().enumerate() {
        if i > 0 {
            writeln!(f)?;
        }
        f.write_str(&t.markdown())?;
    }
    Ok(())
}

impl fmt::Display for SweepSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "# sweep {}: {} trials\n", self.sweep, self.trials)?;
        if self.failed > 0 {
            writeln!(
                f,
                "{} trials could not run (their reasons are in trials.csv, column error); \
                 the rates count only the trials that ran\n",
                self.failed
            )?;
        }
        markdown(f, &self.tables())
    }
}

/// What a sweep found: survival rates, or the limits of a limit search.
pub enum Summarised {
    Survival(SweepSummary),
    Limits(LimitSummary),
}

impl Summarised {
    /// Trials (or searches) that could not run: a sweep with any has not measured what it
    /// was asked to.
    pub fn failed(&self) -> u64 {
        match self {
            Summarised::Survival(s) => s.failed,
            Summarised::Limits(l) => l.controllers.iter().map(|c| c.failed).sum(),
        }
    }

    /// An error when some trials of the folder `out` could not run, naming how many and the
    /// first reason in its `trials.csv`.
    pub fn all_ran(&self, out: &Path) -> Result<(), crate::error::Error> {
        let n = self.failed();
        if n == 0 {
            return Ok(());
        }
        let path = out.join("trials.csv");
        let first = Rows::read(&path).ok().and_then(|rows| {
            let k = rows.col("error")?;
            rows.rows
                .iter()
                .find_map(|r| r.get(k).filter(|s| !s.is_empty()).cloned())
        });
        Err(crate::error::Error::TrialsFailed(format!(
            "{n} trials could not run (their reasons are in {}, column error; the results count \
             only the trials that ran); the first: {}",
            path.display(),
            first.unwrap_or_default()
        )))
    }
}

impl fmt::Display for Summarised {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Summarised::Survival(s) => s.fmt(f),
            Summarised::Limits(l) => l.fmt(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_table_has_a_row_per_value_and_a_column_per_controller() {
        let (a, b) = ("pid".to_string(), "lqr".to_string());
        let (one, two) = (AxisCell::Number(1.0), AxisCell::Number(2.0));
        let cells = vec![
            (&one, &a, "x".to_string()),
            (&one, &b, "y".to_string()),
            (&two, &a, "z".to_string()),
        ];
        let t = by_value("T".into(), "p", "what", cells.into_iter()).markdown();
        let lines: Vec<&str> = t.lines().filter(|l| l.starts_with('|')).collect();
        assert_eq!(lines[0], "| p | pid: what | lqr: what |", "{t}");
        assert_eq!(lines[2], "| 1 | x | y |", "{t}");
        assert_eq!(lines[3], "| 2 | z | – |", "{t}");
        assert_eq!(lines.len(), 4, "{t}");
    }

    #[test]
    fn wilson_interval_matches_known_values() {
        // 8 of 10: Wilson 95 % interval (0.4902, 0.9433).
        let r = Rate::new(8, 10);
        assert!((r.ci95.0 - 0.4902).abs() < 1e-4 && (r.ci95.1 - 0.9433).abs() < 1e-4);
        let all = Rate::new(20, 20);
        assert_eq!(all.ci95.1, 1.0);
        assert!((all.ci95.0 - 0.8389).abs() < 1e-4);
    }
}
