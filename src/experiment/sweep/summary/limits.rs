//! What a limit sweep found: per controller the least, mean and largest limit, per value of
//! each grid axis the mean and least, and against the optimised limits of its `reference`.

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;

use super::{AxisCell, Rows, by_value, markdown};
use crate::record::table::{
    Align::{Left, Right},
    Table,
};

/// The limits one controller reached.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerLimits {
    pub controller: String,
    pub searches: u64,
    /// Searches that found a limit between low and high.
    pub found: u64,
    /// Searches where even `low` was not survived.
    pub below_low: u64,
    /// Searches where `high` itself was survived.
    pub beyond_high: u64,
    /// Searches that could not run.
    pub failed: u64,
    /// The least, mean and largest limit found (`None` when no search found one).
    pub min: Option<f64>,
    pub mean: Option<f64>,
    pub max: Option<f64>,
}

/// A limit as a table cell: "none found" when there is none.
pub fn limit_cell(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.4}"))
        .unwrap_or_else(|| "none found".into())
}

/// The mean and least limit per value of a grid axis, per controller.
#[derive(Debug, Clone, Serialize)]
pub struct AxisLimits {
    pub path: String,
    /// (value, controller, mean limit, least limit); `None` where no search found one.
    pub values: Vec<(AxisCell, String, Option<f64>, Option<f64>)>,
}

/// The summary of a limit search.
#[derive(Debug, Clone, Serialize)]
pub struct LimitSummary {
    pub sweep: String,
    /// The path searched.
    pub path: String,
    pub searches: u64,
    pub controllers: Vec<ControllerLimits>,
    pub axes: Vec<AxisLimits>,
    /// Per direction, each controller's least limit against the optimised limit of the
    /// sweep's `reference`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub against_optimised: Option<AgainstOptimised>,
}

/// The limits of a sweep against the optimised ones (`cubli limit`).
#[derive(Debug, Clone, Serialize)]
pub struct AgainstOptimised {
    /// The reference file, as the sweep names it.
    pub reference: String,
    pub directions: Vec<DirectionRatio>,
    /// Per controller, the least ratio over the directions.
    pub least_ratio: BTreeMap<String, f64>,
}

/// One direction: the references (N) and each controller's least limit (N) and its ratio to
/// the optimised limit.
#[derive(Debug, Clone, Serialize)]
pub struct DirectionRatio {
    pub azimuth_deg: f64,
    pub optimised_n: f64,
    pub zero_yaw_n: f64,
    pub yaw_free_n: f64,
    pub controllers: BTreeMap<String, ControllerRatio>,
}

/// A controller's limit in one direction, N, and its share of the optimised limit.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ControllerRatio {
    pub limit_n: Option<f64>,
    pub ratio: Option<f64>,
}

impl AgainstOptimised {
    fn of(
        reference: &crate::experiment::sweep::folder::Reference,
        axes: &[AxisLimits],
    ) -> Option<Self> {
        let axis = axes.iter().find(|a| a.path == reference.axis)?;
        let mut least_ratio: BTreeMap<String, f64> = BTreeMap::new();
        let directions = reference
            .directions
            .iter()
            .filter_map(|r| {
                let controllers: BTreeMap<String, ControllerRatio> = axis
                    .values
                    .iter()
                    .filter(|(v, ..)| v.number().is_some_and(|x| (x - r.azimuth_deg).abs() < 1e-9))
                    .map(|(_, c, _, least)| {
                        let ratio = least.map(|l| l / r.optimised_n);
                        if let Some(q) = ratio {
                            let e = least_ratio.entry(c.clone()).or_insert(q);
                            *e = e.min(q);
                        }
                        (
                            c.clone(),
                            ControllerRatio {
                                limit_n: *least,
                                ratio,
                            },
                        )
                    })
                    .collect();
                (!controllers.is_empty()).then_some(DirectionRatio {
                    azimuth_deg: r.azimuth_deg,
                    optimised_n: r.optimised_n,
                    zero_yaw_n: r.zero_yaw_n,
                    yaw_free_n: r.yaw_free_n,
                    controllers,
                })
            })
            .collect();
        Some(Self {
            reference: reference.file.clone(),
            directions,
            least_ratio,
        })
    }

    /// One row per direction: the references, then each controller's limit and ratio.
    fn table(&self) -> Table {
        let names: Vec<String> = self
            .directions
            .first()
            .map(|d| d.controllers.keys().cloned().collect())
            .unwrap_or_default();
        let mut columns: Vec<(String, crate::record::table::Align)> = vec![
            ("azimuth (deg)".into(), Right),
            ("optimised (N)".into(), Right),
            ("1-D zero yaw (N)".into(), Right),
            ("1-D yaw free (N)".into(), Right),
        ];
        columns.extend(
            names
                .iter()
                .map(|n| (format!("{n} (N, / optimised)"), Right)),
        );
        let cols: Vec<(&str, crate::record::table::Align)> =
            columns.iter().map(|(n, a)| (n.as_str(), *a)).collect();
        let mut t = Table::new(
            format!(
                "Limit per direction against the optimised limit ({})",
                self.reference
            ),
            &cols,
        );
        for d in &self.directions {
            let mut row = vec![
                crate::format::num(d.azimuth_deg),
                format!("{:.2}", d.optimised_n),
                format!("{:.2}", d.zero_yaw_n),
                format!("{:.2}", d.yaw_free_n),
            ];
            for n in &names {
                row.push(match d.controllers.get(n) {
                    Some(ControllerRatio {
                        limit_n: Some(l),
                        ratio: Some(q),
                    }) => format!("{l:.2} ({q:.3})"),
                    _ => "none found".into(),
                });
            }
            t.row(row);
        }
        t
    }
}

impl LimitSummary {
    pub fn of(
        sweep: &str,
        path: &str,
        rows: &Rows,
        axes: &[String],
        reference: Option<&crate::experiment::sweep::folder::Reference>,
    ) -> Self {
        let (ci, li, bi, ei) = (
            rows.col("controller"),
            rows.col("limit"),
            rows.col("beyond"),
            rows.col("error"),
        );
        let get =
            |r: &[String], k: Option<usize>| k.and_then(|k| r.get(k)).cloned().unwrap_or_default();
        let mut per: BTreeMap<String, Vec<(Option<f64>, bool, bool)>> = BTreeMap::new();
        for r in &rows.rows {
            per.entry(get(r, ci)).or_default().push((
                get(r, li).parse().ok(),
                Rows::flag(r, bi),
                !get(r, ei).is_empty(),
            ));
        }
        let controllers = per
            .into_iter()
            .map(|(controller, v)| {
                let limits: Vec<f64> = v.iter().filter_map(|x| x.0).collect();
                let (min, mean, max) = spread(&limits);
                ControllerLimits {
                    controller,
                    searches: v.len() as u64,
                    found: v.iter().filter(|x| x.0.is_some() && !x.1).count() as u64,
                    below_low: v.iter().filter(|x| x.0.is_none() && !x.2).count() as u64,
                    beyond_high: v.iter().filter(|x| x.1).count() as u64,
                    failed: v.iter().filter(|x| x.2).count() as u64,
                    min,
                    mean,
                    max,
                }
            })
            .collect();
        let axes: Vec<AxisLimits> = axes
            .iter()
            .filter_map(|a| {
                let k = rows.col(a)?;
                let mut by: BTreeMap<(String, String), (AxisCell, Vec<f64>)> = BTreeMap::new();
                for r in &rows.rows {
                    let v = get(r, Some(k));
                    let x = AxisCell::of(&v);
                    let e = by.entry((v, get(r, ci))).or_insert((x, Vec::new()));
                    if let Ok(l) = get(r, li).parse::<f64>() {
                        e.1.push(l);
                    }
                }
                let mut values: Vec<(AxisCell, String, Option<f64>, Option<f64>)> = by
                    .into_iter()
                    .map(|((_, c), (x, l))| {
                        let (least, mean, _) = spread(&l);
                        (x, c, mean, least)
                    })
                    .collect();
                values.sort_by(|a, b| a.0.order(&b.0).then(a.1.cmp(&b.1)));
                Some(AxisLimits {
                    path: a.clone(),
                    values,
                })
            })
            .collect();
        Self {
            sweep: sweep.into(),
            path: path.into(),
            searches: rows.rows.len() as u64,
            controllers,
            against_optimised: reference.and_then(|r| AgainstOptimised::of(r, &axes)),
            axes,
        }
    }
}

/// The least, mean and largest of `v`; `None` for none.
fn spread(v: &[f64]) -> (Option<f64>, Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None, None);
    }
    (
        Some(v.iter().copied().fold(f64::INFINITY, f64::min)),
        Some(v.iter().sum::<f64>() / v.len() as f64),
        Some(v.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
    )
}

impl LimitSummary {
    /// The limits per controller, then one table per grid axis.
    pub fn tables(&self) -> Vec<Table> {
        let mut per = Table::new(
            format!("Largest {} survived, per controller", self.path),
            &[
                ("controller", Left),
                ("searches", Right),
                ("least", Right),
                ("mean", Right),
                ("largest", Right),
                ("below low", Right),
                ("beyond high", Right),
                ("could not run", Right),
            ],
        );
        for c in &self.controllers {
            per.row(vec![
                c.controller.clone(),
                c.searches.to_string(),
                limit_cell(c.min),
                limit_cell(c.mean),
                limit_cell(c.max),
                c.below_low.to_string(),
                c.beyond_high.to_string(),
                c.failed.to_string(),
            ]);
        }
        let mut out = vec![per];
        for a in &self.axes {
            out.push(by_value(
                format!(
                    "{} over {}",
                    crate::experiment::sweep::spec::axis_label(&self.path),
                    crate::experiment::sweep::spec::axis_label(&a.path)
                ),
                &a.path,
                "mean (least)",
                a.values.iter().map(|(v, c, mean, least)| {
                    (
                        v,
                        c,
                        format!("{} ({})", limit_cell(*mean), limit_cell(*least)),
                    )
                }),
            ));
        }
        if let Some(a) = &self.against_optimised {
            out.push(a.table());
        }
        out
    }
}

impl fmt::Display for LimitSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "# sweep {}: {} limit searches of {}\n",
            self.sweep, self.searches, self.path
        )?;
        let failed: u64 = self.controllers.iter().map(|c| c.failed).sum();
        if failed > 0 {
            writeln!(
                f,
                "{failed} searches could not run (their reasons are in trials.csv, column \
                 error); the limits are those of the searches that ran\n"
            )?;
        }
        markdown(f, &self.tables())
    }
}
