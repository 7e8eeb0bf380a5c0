//! A sweep's pictures and its self-contained report, drawn from its rows: survival against
//! each grid axis, a survival map over the first two grid axes (the region of attraction over
//! initial alpha and beta, say), the push-recovery envelope in polar form when a push is swept
//! by magnitude and azimuth, and `report.html` with the pictures inlined, the tables and the
//! sweep file, which opens in any browser without a network.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use base64::Engine;

use super::folder::{Manifest, TaskTiming, Timing, with_timing, write_json};
use super::spec::axis_label;
use super::summary::{LimitSummary, Rows, SweepSummary};
use crate::error::Error;
use crate::record::plot::{self, Map, Series};
use crate::record::table::{Table, escape};

fn draw(
    dir: &Path,
    name: &str,
    paint: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<PathBuf, Error> {
    Ok(plot::to_file(&dir.join(name), paint)?)
}

/// One series per controller from (controller, x, y) points, in controller order.
fn per_controller<'a>(points: impl Iterator<Item = (&'a String, f64, f64)>) -> Vec<Series> {
    let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for (c, x, y) in points {
        by.entry(c.clone()).or_default().push((x, y));
    }
    by.into_iter()
        .map(|(name, points)| Series {
            name,
            points,
            intervals: Vec::new(),
            dashed: false,
        })
        .collect()
}

/// The polar picture of the largest push survived, by direction.
fn envelope(dir: &Path, manifest: &Manifest, series: &[Series]) -> Result<PathBuf, Error> {
    draw(dir, "envelope.png", |p| {
        plot::polar(
            p,
            &format!("{}: largest push survived, by direction", manifest.sweep),
            "",
            series,
        )
    })
}

/// Grouped survival: key -> (trials, survived).
fn tally<K: Ord>(rows: &Rows, key: impl Fn(&[String]) -> Option<K>) -> BTreeMap<K, (u64, u64)> {
    let survived = rows.columns.iter().position(|c| c == "survived");
    let mut out = BTreeMap::new();
    for r in &rows.rows {
        if let Some(k) = key(r) {
            let e = out.entry(k).or_insert((0, 0));
            e.0 += 1;
            e.1 += u64::from(Rows::flag(r, survived));
        }
    }
    out
}

fn number(r: &[String], k: usize) -> Option<i64> {
    // Grid values as exact keys: fixed-point micro-units.
    r.get(k)?
        .parse::<f64>()
        .ok()
        .map(|v| (v * 1e6).round() as i64)
}

/// Draws the plots of the sweep in `dir` and returns their names.
pub fn plots(
    dir: &Path,
    manifest: &Manifest,
    rows: &Rows,
    summary: &SweepSummary,
) -> Result<Vec<PathBuf>, Error> {
    let mut out = Vec::new();
    let col = |name: &str| rows.columns.iter().position(|c| c == name);
    let controller = col("controller");
    for (k, axis) in summary.axes.iter().enumerate() {
        let mut series = per_controller(
            axis.values
                .iter()
                .filter_map(|(v, c, r)| Some((c, v.number()?, r.rate))),
        );
        for s in &mut series {
            s.intervals = axis
                .values
                .iter()
                .filter(|(_, c, _)| *c == s.name)
                .filter_map(|(v, _, r)| Some((v.number()?, r.ci95.0, r.ci95.1)))
                .collect();
        }
        out.push(draw(dir, &format!("survival-{k}.png"), |p| {
            plot::lines(
                p,
                &format!("{}: survival (bars: 95 % Wilson interval)", manifest.sweep),
                &axis_label(&axis.path),
                "survival rate",
                &series,
                Some((0.0, 1.05)),
            )
        })?);
    }
    let grid = &manifest.grid_axes;
    if grid.len() >= 2
        && let (Some(ci), Some(xi), Some(yi)) = (controller, col(&grid[0]), col(&grid[1]))
    {
        let t = tally(rows, |r| {
            Some((r.get(ci)?.clone(), r.get(xi)?.clone(), r.get(yi)?.clone()))
        });
        let mut maps: BTreeMap<String, Vec<(f64, f64, f64)>> = BTreeMap::new();
        for ((c, x, y), (n, s)) in t {
            if let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) {
                maps.entry(c).or_default().push((x, y, s as f64 / n as f64));
            }
        }
        let maps: Vec<Map> = maps
            .into_iter()
            .map(|(name, cells)| Map { name, cells })
            .collect();
        out.push(draw(dir, "map.png", |p| {
            plot::maps(
                p,
                &format!(
                    "{}: survival (green) over {} and {}",
                    manifest.sweep, grid[0], grid[1]
                ),
                &axis_label(&grid[0]),
                &axis_label(&grid[1]),
                &maps,
            )
        })?);
    }
    let magnitude = grid.iter().find(|a| a.ends_with(".magnitude"));
    let azimuth = grid.iter().find(|a| a.ends_with(".azimuth_deg"));
    if let (Some(ci), Some(m), Some(a)) = (controller, magnitude, azimuth)
        && let (Some(mi), Some(ai), Some(si)) = (col(m), col(a), col("survived"))
    {
        // The largest magnitude survived in each direction, per controller.
        let mut best: BTreeMap<String, BTreeMap<i64, f64>> = BTreeMap::new();
        for r in &rows.rows {
            let (Some(c), Some(az), Some(mag)) = (r.get(ci), number(r, ai), r.get(mi)) else {
                continue;
            };
            let mag: f64 = mag.parse().unwrap_or(0.0);
            let e = best.entry(c.clone()).or_default().entry(az).or_insert(0.0);
            if Rows::flag(r, Some(si)) && mag > *e {
                *e = mag;
            }
        }
        let series: Vec<Series> = best
            .into_iter()
            .map(|(name, by)| Series {
                name,
                points: by
                    .into_iter()
                    .map(|(az, m)| (az as f64 * 1e-6, m))
                    .collect(),
                intervals: Vec::new(),
                dashed: false,
            })
            .collect();
        out.push(envelope(dir, manifest, &series)?);
    }
    Ok(out)
}

/// The pictures of a limit search: the mean limit against each grid axis, and the limit by
/// direction in polar form when an axis is an azimuth.
pub fn limit_plots(
    dir: &Path,
    manifest: &Manifest,
    limits: &LimitSummary,
) -> Result<Vec<PathBuf>, Error> {
    let mut out = Vec::new();
    for (k, axis) in limits.axes.iter().enumerate() {
        let series = per_controller(
            axis.values
                .iter()
                .filter_map(|(v, c, mean, _)| Some((c, v.number()?, (*mean)?))),
        );
        out.push(draw(dir, &format!("limit-{k}.png"), |p| {
            plot::lines(
                p,
                &format!("{}: largest {} survived", manifest.sweep, limits.path),
                &axis_label(&axis.path),
                &axis_label(&limits.path),
                &series,
                None,
            )
        })?);
        if axis.path.ends_with(".azimuth_deg") {
            let mut least = per_controller(
                axis.values
                    .iter()
                    .filter_map(|(v, c, _, least)| Some((c, v.number()?, (*least)?))),
            );
            if let Some(r) = manifest.reference.as_ref().filter(|r| r.axis == axis.path) {
                let curve = |name: &str, pick: fn(&super::folder::ReferenceLimit) -> f64| Series {
                    name: name.into(),
                    points: r
                        .directions
                        .iter()
                        .map(|d| (d.azimuth_deg, pick(d)))
                        .collect(),
                    intervals: Vec::new(),
                    dashed: true,
                };
                least.push(curve("optimised (exact plant)", |d| d.optimised_n));
                least.push(curve("1-D zero yaw", |d| d.zero_yaw_n));
            }
            out.push(envelope(dir, manifest, &least)?);
        }
    }
    Ok(out)
}

/// What a picture of the sweep of `manifest` shows, from its file name.
fn caption(name: &str, manifest: &Manifest) -> String {
    let axis = |k: &str| {
        k.parse::<usize>()
            .ok()
            .and_then(|k| manifest.grid_axes.get(k))
            .map(|a| axis_label(a))
            .unwrap_or_default()
    };
    let stem = name.trim_end_matches(".png");
    if let Some(k) = stem.strip_prefix("survival-") {
        return format!(
            "Survival rate against {} (bars: 95 % Wilson interval)",
            axis(k)
        );
    }
    if let Some(k) = stem.strip_prefix("limit-") {
        let limit = manifest
            .limit_path
            .as_deref()
            .map(axis_label)
            .unwrap_or_default();
        return format!("Mean {limit} survived against {}", axis(k));
    }
    match stem {
        "map" => format!("Survival over {} and {}", axis("0"), axis("1")),
        "envelope" => "The largest push survived, by direction".into(),
        other => other.to_string(),
    }
}

/// Writes `report.html` in `dir`: the tables (HTML), the pictures inlined with their
/// captions, the sweep file.
#[allow(clippy::too_many_arguments)]
pub fn html(
    dir: &Path,
    manifest: &Manifest,
    sweep: &str,
    trials: u64,
    tables: &str,
    pictures: &[PathBuf],
    sweep_text: Option<&str>,
) -> Result<PathBuf, Error> {
    let path = dir.join("report.html");
    let mut page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>sweep {0}</title>\n\
         <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;\
         text-align:right}}th{{background:#eee}}img{{max-width:100%;border:1px solid #ddd;margin:.5em 0}}\
         pre{{background:#f6f6f6;padding:1em;overflow:auto}}</style></head><body>\n\
         <h1>Sweep {0}</h1>\n<p>{1} trials.</p>\n{2}",
        escape(sweep),
        trials,
        tables
    );
    for p in pictures {
        let bytes = std::fs::read(p).map_err(Error::write_output(p))?;
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        page.push_str(&format!(
            "<h2>{}</h2>\n<img alt=\"{0}\" src=\"data:image/png;base64,{}\">\n<p>{}</p>\n",
            escape(&caption(&name, manifest)),
            base64::engine::general_purpose::STANDARD.encode(&bytes),
            escape(&name)
        ));
    }
    if let Some(text) = sweep_text {
        page.push_str(&format!(
            "<h2>The sweep file</h2>\n<pre>{}</pre>\n",
            escape(text)
        ));
    }
    page.push_str("</body></html>\n");
    crate::record::file::write_whole(&path, |w| w.write_all(page.as_bytes()))?;
    Ok(path)
}

/// Writes `summary.json`, the plots and `report.html` beside `trials.csv` in `dir` and returns
/// the summary.
pub fn summarise(
    dir: &Path,
    manifest: &Manifest,
    tasks: &[TaskTiming],
) -> Result<super::summary::Summarised, Error> {
    let timing = Timing::of(tasks);
    let trials = dir.join("trials.csv");
    let rows = super::summary::Rows::read(&trials).map_err(Error::write_output(&trials))?;
    if let Some(path) = &manifest.limit_path {
        let limits = super::summary::LimitSummary::of(
            &manifest.sweep,
            path,
            &rows,
            &manifest.grid_axes,
            manifest.reference.as_ref(),
        );
        write_json(&dir.join("summary.json"), &with_timing(&limits, &timing))?;
        let pictures = super::report::limit_plots(dir, manifest, &limits)?;
        super::report::html(
            dir,
            manifest,
            &limits.sweep,
            limits.searches,
            &html_tables(&limits.tables()),
            &pictures,
            Some(&manifest.sweep_file),
        )?;
        return Ok(super::summary::Summarised::Limits(limits));
    }
    let summary = super::summary::SweepSummary::of(&manifest.sweep, &rows, &manifest.grid_axes);
    write_json(&dir.join("summary.json"), &with_timing(&summary, &timing))?;
    let pictures = super::report::plots(dir, manifest, &rows, &summary)?;
    super::report::html(
        dir,
        manifest,
        &summary.sweep,
        summary.trials,
        &html_tables(&summary.tables()),
        &pictures,
        Some(&manifest.sweep_file),
    )?;
    Ok(super::summary::Summarised::Survival(summary))
}

/// The tables of a report, one after another.
fn html_tables(tables: &[Table]) -> String {
    tables.iter().map(Table::html).collect()
}
