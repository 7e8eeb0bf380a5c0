//! Plots as PNG (plotters' bitmap backend), with the font embedded from assets/ so that a
//! machine without system fonts draws the same picture.

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// The embedded font (DejaVu Sans, assets/DejaVuSans-LICENSE.txt).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

fn failed<E: std::fmt::Display>(e: E) -> std::io::Error {
    std::io::Error::other(format!("drawing failed: {e}"))
}

/// Draws a picture with `paint` into `path`: under a temporary name (with the .png extension
/// the encoder goes by) until it is complete.
pub fn to_file(
    path: &Path,
    paint: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<std::path::PathBuf, crate::record::file::WriteError> {
    use crate::record::file::{Naming, Pending, WriteError};
    let (pending, file) =
        Pending::create_keeping_extension(path, Naming::Replace).map_err(|source| {
            WriteError::Create {
                path: path.to_path_buf(),
                source,
            }
        })?;
    drop(file);
    let failed = |source| WriteError::Write {
        path: path.to_path_buf(),
        source,
    };
    paint(pending.write_path()).map_err(failed)?;
    pending.commit().map_err(failed)
}

/// The colour of a controller (or of the k-th series).
pub fn colour(name: &str, k: usize) -> RGBColor {
    match name {
        "fuzzy-pid" => RGBColor(0xD0, 0x30, 0x30),
        "pid" => RGBColor(0x30, 0x60, 0xD0),
        "lqr" => RGBColor(0x20, 0x90, 0x40),
        _ => {
            let (r, g, b) = Palette99::pick(k).to_rgba().rgb();
            RGBColor(r, g, b)
        }
    }
}

/// One named series of (x, y) points.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Error bars (x, low, high), drawn as vertical whiskers (a rate's 95 % interval).
    pub intervals: Vec<(f64, f64, f64)>,
    /// Drawn dashed, in black and greys: a reference, not a measured series (polar only).
    pub dashed: bool,
}

fn bounds(series: &[Series], pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.points.iter().map(&pick))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.03 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Lines with points, x and y labelled; `y_range` fixes the y axis (else it fits the data).
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> std::io::Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(failed)?;
    let (x0, x1) = bounds(series, |p| p.0);
    let (y0, y1) = y_range.unwrap_or_else(|| bounds(series, |p| p.1));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FAMILY, 22))
        .margin(16)
        .x_label_area_size(46)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(failed)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FAMILY, 15))
        .draw()
        .map_err(failed)?;
    for (k, s) in series.iter().enumerate() {
        let c = colour(&s.name, k);
        // Series that coincide stay visible: each earlier one is drawn wider under the later
        // ones, and each has its own marker.
        let width = 2 + 3 * (series.len() - 1 - k) as u32;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                c.mix(if k == 0 { 0.9 } else { 1.0 }).stroke_width(width),
            ))
            .map_err(failed)?
            .label(s.name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(width.min(6)))
            });
        // Each series' bars are set a little apart, so that equal rates do not hide them.
        let dodge = (k as f64 - (series.len() as f64 - 1.0) / 2.0) * 0.008 * (x1 - x0);
        for (x, lo, hi) in &s.intervals {
            let x = x + dodge;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, *lo), (x, *hi)],
                    c.stroke_width(2),
                )))
                .map_err(failed)?;
        }
        // Points mark the samples of a sweep (a marker shape per series); a time series is a
        // line alone.
        if s.points.len() <= 60 {
            let size = 4 + 2 * (series.len() - 1 - k) as i32;
            match k % 3 {
                0 => chart.draw_series(s.points.iter().map(|p| Circle::new(*p, size, c.filled()))),
                1 => chart.draw_series(
                    s.points
                        .iter()
                        .map(|p| TriangleMarker::new(*p, size + 2, c.filled())),
                ),
                _ => chart.draw_series(
                    s.points
                        .iter()
                        .map(|p| Cross::new(*p, size + 1, c.stroke_width(2))),
                ),
            }
            .map_err(failed)?;
        }
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(failed)?;
    root.present().map_err(failed)
}

/// A grid of cells coloured by a value in [0, 1] (red 0 to green 1), one panel per name.
pub struct Map {
    pub name: String,
    /// (x, y, value) per cell.
    pub cells: Vec<(f64, f64, f64)>,
}

pub fn maps(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    maps: &[Map],
) -> std::io::Result<()> {
    register_font();
    let width = 420 * maps.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, 470)).into_drawing_area();
    root.fill(&WHITE).map_err(failed)?;
    let root = root.titled(title, (FAMILY, 22)).map_err(failed)?;
    let panels = root.split_evenly((1, maps.len().max(1)));
    for (panel, map) in panels.iter().zip(maps) {
        // Cells by the rank of their values, so uneven grids (lists) draw as even cells.
        let distinct = |pick: fn(&(f64, f64, f64)) -> f64| {
            let mut u: Vec<f64> = map.cells.iter().map(pick).collect();
            u.sort_by(f64::total_cmp);
            u.dedup();
            u
        };
        let xs = distinct(|c| c.0);
        let ys = distinct(|c| c.1);
        let rank = |u: &[f64], v: f64| u.iter().position(|x| *x == v).unwrap_or(0) as f64;
        let label = |u: &[f64], i: &f64| {
            let k = i.round();
            if (i - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < u.len() {
                format!("{}", u[k as usize])
            } else {
                String::new()
            }
        };
        let (nx, ny) = (xs.len().max(1), ys.len().max(1));
        let mut chart = ChartBuilder::on(panel)
            .caption(map.name.as_str(), (FAMILY, 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5..(nx as f64 - 0.5), -0.5..(ny as f64 - 0.5))
            .map_err(failed)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_labels(nx.min(13) * 2 + 1)
            .y_labels(ny.min(13) * 2 + 1)
            .x_label_formatter(&|i| label(&xs, i))
            .y_label_formatter(&|i| label(&ys, i))
            .label_style((FAMILY, 13))
            .draw()
            .map_err(failed)?;
        chart
            .draw_series(map.cells.iter().map(|&(x, y, v)| {
                let v = v.clamp(0.0, 1.0);
                let c = RGBColor(
                    (230.0 * (1.0 - v) + 20.0) as u8,
                    (170.0 * v + 40.0) as u8,
                    60,
                );
                let (i, j) = (rank(&xs, x), rank(&ys, y));
                Rectangle::new([(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)], c.filled())
            }))
            .map_err(failed)?;
    }
    root.present().map_err(failed)
}

/// Closed curves in polar form: (angle in degrees, radius) per series, with rings and the
/// directions labelled every 30 deg.
pub fn polar(
    path: &Path,
    title: &str,
    radius_label: &str,
    series: &[Series],
) -> std::io::Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (640, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(failed)?;
    let r_max = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(1e-9f64, f64::max)
        * 1.2;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FAMILY, 20))
        .margin(20)
        .build_cartesian_2d(-r_max..r_max, -r_max..r_max)
        .map_err(failed)?;
    polar_grid(&mut chart, r_max, radius_label)?;
    for (k, s) in series.iter().enumerate() {
        let c = colour(&s.name, k);
        let mut pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|&(deg, r)| {
                let a = deg.to_radians();
                (r * a.cos(), r * a.sin())
            })
            .collect();
        if let Some(first) = pts.first().copied() {
            pts.push(first);
        }
        if s.dashed {
            // The first reference black, the others in lighter greys.
            let d = series[..k].iter().filter(|s| s.dashed).count() as u8;
            let grey = d.saturating_mul(70).min(160);
            let c = RGBColor(grey, grey, grey);
            chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, c.stroke_width(2)))
                .map_err(failed)?
                .label(s.name.as_str())
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 3, c.stroke_width(2))
                });
        } else {
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(failed)?
                .label(s.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(failed)?;
    root.present().map_err(failed)
}

/// The polar chart's rings (labelled in `radius_label`) up to `r_max` and its directions
/// every 30 deg.
fn polar_grid(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    r_max: f64,
    radius_label: &str,
) -> std::io::Result<()> {
    let ring_step = nice_step(r_max / 4.0);
    let mut r = ring_step;
    while r < r_max {
        let ring: Vec<(f64, f64)> = (0..=72)
            .map(|k| {
                let a = (k as f64 * 5.0).to_radians();
                (r * a.cos(), r * a.sin())
            })
            .collect();
        chart
            .draw_series(LineSeries::new(ring, RGBColor(200, 200, 200)))
            .map_err(failed)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{r} {radius_label}"),
                (r * 0.71, r * 0.71),
                (FAMILY, 13).into_font().color(&RGBColor(120, 120, 120)),
            )))
            .map_err(failed)?;
        r += ring_step;
    }
    // Direction labels every 30 deg, in degrees from world x, just inside the frame.
    for k in 0..12 {
        let deg = 30.0 * k as f64;
        let a = deg.to_radians();
        let at = 0.95 * r_max;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{deg:.0}\u{b0}"),
                (at * a.cos() - 0.03 * r_max, at * a.sin() + 0.02 * r_max),
                (FAMILY, 13).into_font().color(&RGBColor(90, 90, 90)),
            )))
            .map_err(failed)?;
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, 0.0), (0.88 * r_max * a.cos(), 0.88 * r_max * a.sin())],
                RGBColor(230, 230, 230),
            ))
            .map_err(failed)?;
    }
    Ok(())
}

/// 1, 2 or 5 times a power of ten, near `x`.
fn nice_step(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}
