//! `cubli plot`: the paper's figures from run CSVs. For each run, its attitude (Figs. 6 and 7:
//! alpha, beta, gamma against time) and its wheel speeds; for a run that moved over the floor,
//! the corner O's track on it; with several runs, their tilts on one picture, to compare
//! controllers.

use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::model::frames;
use crate::record::plot::{self, Series};

/// One run's columns, read from its CSV.
struct Run {
    name: String,
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Run {
    fn read(path: &Path) -> Result<Self, Error> {
        let bad = |why: String| Error::Usage(format!("{}: {why}", path.display()));
        let text = crate::input::read_text(path, crate::input::TABLE_LIMIT)
            .map_err(|e| bad(format!("cannot read: {e}")))?;
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .ok_or_else(|| bad("is empty".into()))?
            .split(',')
            .map(String::from)
            .collect();
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let row: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
            let row = row.map_err(|_| bad(format!("line {}: not a row of numbers", k + 2)))?;
            if row.len() != columns.len() {
                return Err(bad(format!(
                    "line {}: {} cells under a header of {} columns",
                    k + 2,
                    row.len(),
                    columns.len()
                )));
            }
            rows.push(row);
        }
        for needed in ["t", "alpha", "beta", "gamma", "tilt", "OmA", "OmB", "OmC"] {
            if !columns.iter().any(|c| c == needed) {
                return Err(bad(format!(
                    "has no column `{needed}`: not a trajectory CSV of `cubli run --csv`"
                )));
            }
        }
        Ok(Self {
            name: path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into()),
            columns,
            rows,
        })
    }

    /// The floor tracks (x, y in W) of the corner O and, given the cube's model, of its centre
    /// O + R r_c, if the run moved over the floor.
    fn floor_tracks(&self, model: Option<&crate::model::Model>) -> Vec<Series> {
        let at = |name: &str| self.columns.iter().position(|c| c == name);
        let (Some(x), Some(y)) = (at("x_O"), at("y_O")) else {
            return Vec::new();
        };
        let corner: Vec<(f64, f64)> = self.rows.iter().map(|r| (r[x], r[y])).collect();
        let Some(first) = corner.first().copied() else {
            return Vec::new();
        };
        if corner.iter().all(|p| *p == first) {
            return Vec::new();
        }
        let track = |name: &str, points| Series {
            name: name.into(),
            points,
            intervals: Vec::new(),
            dashed: false,
        };
        let mut out = Vec::new();
        if let (Some(m), Some(w)) = (model, at("qw")) {
            let centre = self.rows.iter().map(|r| {
                let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    r[w],
                    r[w + 1],
                    r[w + 2],
                    r[w + 3],
                ));
                let c = q * m.r_c;
                (r[x] + c.x, r[y] + c.y)
            });
            out.push(track("centre", centre.collect()));
        }
        out.push(track("corner O", corner));
        out
    }

    fn series(&self, column: &str, name: &str, scale: impl Fn(f64) -> f64) -> Series {
        let t = self.columns.iter().position(|c| c == "t").unwrap_or(0);
        let k = self.columns.iter().position(|c| c == column).unwrap_or(0);
        Series {
            name: name.to_string(),
            points: self.rows.iter().map(|r| (r[t], scale(r[k]))).collect(),
            intervals: Vec::new(),
            dashed: false,
        }
    }
}

fn draw(path: PathBuf, paint: impl FnOnce(&Path) -> std::io::Result<()>) -> Result<PathBuf, Error> {
    Ok(plot::to_file(&path, paint)?)
}

/// The PNG names `plot` writes in `out` for `csvs`.
pub fn outputs(csvs: &[PathBuf], out: &Path) -> Vec<PathBuf> {
    let mut names = Vec::new();
    for c in csvs {
        let stem = c
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        names.push(out.join(format!("{stem}-attitude.png")));
        names.push(out.join(format!("{stem}-wheels.png")));
        names.push(out.join(format!("{stem}-floor.png")));
    }
    if csvs.len() > 1 {
        names.push(out.join("tilt.png"));
    }
    names
}

/// Draws the figures of `csvs` into `out`, the centre's floor track with the cube's `model`;
/// returns the files written.
pub fn plot(
    csvs: &[PathBuf],
    out: &Path,
    model: Option<&crate::model::Model>,
) -> Result<Vec<PathBuf>, Error> {
    let runs = csvs
        .iter()
        .map(|c| Run::read(c))
        .collect::<Result<Vec<_>, _>>()?;
    let mut written = Vec::new();
    let deg = frames::to_deg;
    for run in &runs {
        let attitude = [
            run.series("alpha", "alpha", deg),
            run.series("beta", "beta", deg),
            run.series("gamma", "gamma", deg),
        ];
        written.push(draw(out.join(format!("{}-attitude.png", run.name)), |p| {
            plot::lines(
                p,
                &format!("{}: attitude", run.name),
                "t (s)",
                "angle (deg)",
                &attitude,
                None,
            )
        })?);
        let wheels = [
            run.series("OmA", "wheel A", |x| x),
            run.series("OmB", "wheel B", |x| x),
            run.series("OmC", "wheel C", |x| x),
        ];
        written.push(draw(out.join(format!("{}-wheels.png", run.name)), |p| {
            plot::lines(
                p,
                &format!("{}: wheel speeds", run.name),
                "t (s)",
                "speed relative to the cube (rad/s)",
                &wheels,
                None,
            )
        })?);
        let tracks = run.floor_tracks(model);
        if !tracks.is_empty() {
            written.push(draw(out.join(format!("{}-floor.png", run.name)), |p| {
                plot::lines(
                    p,
                    &format!("{}: over the floor", run.name),
                    "x_W (m)",
                    "y_W (m)",
                    &tracks,
                    None,
                )
            })?);
        }
    }
    if runs.len() > 1 {
        let tilts: Vec<Series> = runs
            .iter()
            .map(|r| r.series("tilt", &r.name, deg))
            .collect();
        written.push(draw(out.join("tilt.png"), |p| {
            plot::lines(p, "tilt", "t (s)", "tilt (deg)", &tilts, None)
        })?);
    }
    Ok(written)
}
