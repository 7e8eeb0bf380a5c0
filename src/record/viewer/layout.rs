//! What the viewer shows before any data: the layout (blueprint), the scene's fixed geometry,
//! and the names, units and colours of every time series.

use nalgebra::{UnitQuaternion, Vector3};
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView, Tabs, TimePanel,
    TimeSeriesView, Vertical,
};
use rerun::{RecordingStream, RecordingStreamResult};

use crate::model::Model;

/// Length of a floor contact's force arrow per newton, m/N (a quarter of the weight on each
/// corner of a face: 7 cm).
pub const CONTACT_ARROW_SCALE: f64 = 0.02;
/// Wheel colours A, B, C (red, green, blue), RGBA.
pub const WHEEL_COLOURS: [u32; 3] = [0xE0_40_40_FF, 0x40_B0_40_FF, 0x40_70_E0_FF];
/// Drawn wheel radius as a fraction of the side (the dynamics use only Iw).
pub const WHEEL_RADIUS_FRACTION: f64 = 0.28;
/// Drawn wheel thickness as a fraction of the side.
pub const WHEEL_THICKNESS_FRACTION: f64 = 0.06;
/// Length of a torque arrow per N m, m.
pub const TORQUE_ARROW_SCALE: f64 = 0.1;
/// Length of a push arrow per newton, m.
pub const PUSH_ARROW_SCALE: f64 = 0.01;
/// Length of the gravity arrow, m.
pub const GRAVITY_ARROW_LENGTH: f64 = 0.1;

/// Root of the 3D scene; the cube and a ghost hang below it.
pub const WORLD: &str = "world";

pub fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A rerun quaternion (x, y, z, w) from ours.
pub fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let c = q.coords;
    rerun::Quaternion::from_xyzw([c.x as f32, c.y as f32, c.z as f32, c.w as f32])
}

/// The rotation taking z onto `axis`.
fn z_onto(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), axis).unwrap_or_else(UnitQuaternion::identity)
}

/// What a series shows: the one key its values are read by at each row
/// (`RerunRecorder::push_row`), so that a series and its values cannot fall out of step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shows {
    /// alpha, beta, gamma, deg.
    Attitude,
    /// The scene's reference attitude, deg.
    Reference,
    /// Tilt of the main diagonal, deg.
    Tilt,
    /// Body rates, rad/s.
    BodyRate,
    /// Wheel speeds, rpm.
    WheelSpeed,
    /// Applied volts, V.
    Volts,
    /// +v_max and -v_max, V.
    VoltLimit,
    /// Motor currents, A.
    Current,
    /// Rotor torques, N m.
    Torque,
    /// Energy and the first energy plus the motor work, J.
    Energy,
    /// Vertical angular momentum, N m s.
    VerticalMomentum,
    /// The controller's errors, deg.
    Error,
    /// The controller's error rates, deg/s.
    ErrorRate,
    /// The controller's gain k (0 kp, 1 ki, 2 kd) on each axis.
    Gain(usize),
    /// The attitude the controller was told, deg.
    Measured,
    /// Raw gyro, rad/s.
    Gyro,
    /// Raw specific force, m/s^2.
    Accel,
    /// Differences from ghost k: attitude (deg), tilt (deg), wheel speed (rad/s).
    Ghost(usize),
    /// The controller's channel k, in its unit (deg for an angle in rad).
    Signal(usize),
}

impl Shows {
    /// Values per row.
    pub fn width(self) -> usize {
        match self {
            Shows::Tilt | Shows::VerticalMomentum | Shows::Signal(_) => 1,
            Shows::VoltLimit | Shows::Energy => 2,
            _ => 3,
        }
    }
}

/// A time series group: entity path, one name per instance (with its unit), colours, and what
/// it shows.
pub struct SeriesSpec {
    pub path: String,
    pub names: Vec<String>,
    pub colours: Vec<u32>,
    pub shows: Shows,
}

impl SeriesSpec {
    /// A group of `names.len()` series, as many as `shows` gives values per row.
    pub fn new(
        path: impl Into<String>,
        names: Vec<String>,
        colours: Vec<u32>,
        shows: Shows,
    ) -> Self {
        let path = path.into();
        assert_eq!(
            names.len(),
            shows.width(),
            "series {path}: a name per value"
        );
        assert_eq!(
            colours.len(),
            names.len(),
            "series {path}: a colour per name"
        );
        Self {
            path,
            names,
            colours,
            shows,
        }
    }
}

const AXES: [&str; 3] = ["alpha", "beta", "gamma"];
const AXIS_COLOURS: [u32; 3] = [0xE0_40_40_FF, 0x40_B0_40_FF, 0x40_70_E0_FF];

fn three(
    shows: Shows,
    path: &'static str,
    labels: [&str; 3],
    unit: &str,
    colours: [u32; 3],
) -> SeriesSpec {
    let names = labels.iter().map(|l| format!("{l} ({unit})")).collect();
    SeriesSpec::new(path, names, colours.to_vec(), shows)
}

fn named(shows: Shows, path: &'static str, names: &[&str], colours: &[u32]) -> SeriesSpec {
    let names = names.iter().map(|n| n.to_string()).collect();
    SeriesSpec::new(path, names, colours.to_vec(), shows)
}

/// Every time series a run records (the ghosts' differences are added after these).
pub fn series(with_controller: bool, measured: bool, raw: bool) -> Vec<SeriesSpec> {
    let mut s = plant_series();
    if with_controller {
        s.extend(controller_series());
    }
    if measured {
        s.push(three(
            Shows::Measured,
            "plots/attitude/measured",
            ["alpha measured", "beta measured", "gamma measured"],
            "deg",
            [0xA0_20_20_FF, 0x20_70_20_FF, 0x20_40_A0_FF],
        ));
    }
    if raw {
        let xyz = ["x", "y", "z"];
        s.push(three(
            Shows::Gyro,
            "plots/sensors/gyro",
            xyz,
            "rad/s",
            AXIS_COLOURS,
        ));
        s.push(three(
            Shows::Accel,
            "plots/sensors/accel",
            xyz,
            "m/s^2",
            AXIS_COLOURS,
        ));
    }
    s
}

/// What every run shows: attitude, rates, wheels, motors, invariants.
fn plant_series() -> Vec<SeriesSpec> {
    use Shows::*;
    let wheels = ["A", "B", "C"];
    let refs = ["alpha ref", "beta ref", "gamma ref"];
    let ref_colours = [0xF0_A0_A0_FF, 0xA0_D8_A0_FF, 0xA0_B8_F0_FF];
    let energy = ["E (J)", "E0 + motor work (J)"];
    vec![
        three(Attitude, "plots/attitude/angle", AXES, "deg", AXIS_COLOURS),
        three(
            Reference,
            "plots/attitude/reference",
            refs,
            "deg",
            ref_colours,
        ),
        named(
            Tilt,
            "plots/attitude/tilt",
            &["tilt (deg)"],
            &[0x30_30_30_FF],
        ),
        three(
            BodyRate,
            "plots/body_rate",
            ["wx", "wy", "wz"],
            "rad/s",
            AXIS_COLOURS,
        ),
        three(
            WheelSpeed,
            "plots/wheels/speed",
            wheels,
            "rpm",
            WHEEL_COLOURS,
        ),
        three(Volts, "plots/motors/voltage", wheels, "V", WHEEL_COLOURS),
        named(
            VoltLimit,
            "plots/motors/voltage_limit",
            &["+limit (V)", "-limit (V)"],
            &[0x90_90_90_FF, 0x90_90_90_FF],
        ),
        three(Current, "plots/motors/current", wheels, "A", WHEEL_COLOURS),
        three(Torque, "plots/motors/torque", wheels, "N m", WHEEL_COLOURS),
        named(
            Energy,
            "plots/invariants/energy",
            &energy,
            &[0x80_40_C0_FF, 0xC0_A0_E0_FF],
        ),
        named(
            VerticalMomentum,
            "plots/invariants/vertical_momentum",
            &["Lz (N m s)"],
            &[0x20_80_80_FF],
        ),
    ]
}

/// A feedback controller's errors and gains.
fn controller_series() -> Vec<SeriesSpec> {
    use Shows::*;
    let c = AXIS_COLOURS;
    vec![
        three(Error, "plots/controller/error", AXES, "deg", c),
        three(ErrorRate, "plots/controller/error_rate", AXES, "deg/s", c),
        three(Gain(0), "plots/controller/kp", AXES, "N m/rad", c),
        three(Gain(1), "plots/controller/ki", AXES, "N m/(rad s)", c),
        three(Gain(2), "plots/controller/kd", AXES, "N m s/rad", c),
    ]
}

/// A plot per channel of the controller's own (its telemetry's are the controller plots):
/// an angle in rad beside the true attitude in deg, the others under `plots/signals`.
pub fn signal_series(channels: &[crate::control::Channel]) -> Vec<SeriesSpec> {
    let telemetry = crate::control::signals::telemetry_channels();
    (channels.iter().enumerate())
        .filter(|(_, c)| !telemetry.contains(c))
        .map(|(k, c)| {
            let (path, name) = if c.is_angle() {
                (
                    format!("plots/attitude/signals/{}", c.name),
                    format!("{} (deg)", c.name),
                )
            } else if c.unit.is_empty() {
                (format!("plots/signals/{}", c.name), c.name.clone())
            } else {
                (
                    format!("plots/signals/{}", c.name),
                    format!("{} ({})", c.name, c.unit),
                )
            };
            let colour = [0xD0_80_20_FF, 0x80_20_D0_FF, 0x20_A0_A0_FF, 0x90_90_20_FF][k % 4];
            SeriesSpec::new(path, vec![name], vec![colour], Shows::Signal(k))
        })
        .collect()
}

/// The layout: a large 3D view on the left, time series grouped by meaning on the right.
pub fn blueprint(ghosts: &[&str], extra_tabs: &[(&str, &str)]) -> Blueprint {
    let name_3d = if ghosts.is_empty() {
        "cube".to_string()
    } else {
        format!("cube (ghost: {})", ghosts.join(", "))
    };
    let mut tabs = vec![
        TimeSeriesView::new("motors: voltage")
            .with_origin("plots/motors/voltage")
            .into(),
        TimeSeriesView::new("motors: current")
            .with_origin("plots/motors/current")
            .into(),
        TimeSeriesView::new("motors: torque")
            .with_origin("plots/motors/torque")
            .into(),
        TimeSeriesView::new("controller")
            .with_origin("plots/controller")
            .into(),
        TimeSeriesView::new("invariants")
            .with_origin("plots/invariants")
            .into(),
    ];
    for (name, origin) in extra_tabs {
        tabs.push(TimeSeriesView::new(*name).with_origin(*origin).into());
    }
    let right = Vertical::new([
        TimeSeriesView::new("attitude (deg)")
            .with_origin("plots/attitude")
            .into(),
        TimeSeriesView::new("wheel speed (rpm)")
            .with_origin("plots/wheels")
            .into(),
        TimeSeriesView::new("body rate (rad/s)")
            .with_origin("plots/body_rate")
            .into(),
        Tabs::new(tabs).into(),
    ]);
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new(name_3d.as_str())
                .with_origin(WORLD)
                .into(),
            right.into(),
        ])
        .with_column_shares([0.55, 0.45]),
    )
    .with_time_panel(TimePanel::new().with_timeline("sim_time"))
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
}

/// Logs the fixed geometry of a cube under `root` (e.g. `world/cube`): the box, the wheels on
/// their face normals with a rim marker, in the cube's frame B. The shell is translucent so
/// the wheels show through; a ghost is fainter and blue.
pub fn log_cube(
    rec: &RecordingStream,
    model: &Model,
    root: &str,
    ghost: bool,
) -> RecordingStreamResult<()> {
    let alpha: u8 = if ghost { 0x40 } else { 0xFF };
    let s = model.side;
    let with_alpha = |rgba: u32| (rgba & 0xFFFF_FF00) | alpha as u32;
    // The box's own axes are the wheel axes (its face normals).
    let box_rotation = UnitQuaternion::from_matrix(&model.a);
    rec.log_static(
        format!("{root}/body"),
        &rerun::Boxes3D::from_centers_and_half_sizes([f32x3(&model.r_c)], [[(s / 2.0) as f32; 3]])
            .with_quaternions([quat(&box_rotation)])
            .with_colors([if ghost { 0x60_90_E0_30 } else { 0xD8_C8_A0_70 }])
            .with_fill_mode(rerun::FillMode::Solid),
    )?;
    let radius = (WHEEL_RADIUS_FRACTION * s) as f32;
    let thickness = (WHEEL_THICKNESS_FRACTION * s) as f32;
    for (j, name) in ["A", "B", "C"].iter().enumerate() {
        let axis = model.a.column(j).into_owned();
        let mount = format!("{root}/wheel_{name}");
        rec.log_static(
            mount.as_str(),
            &rerun::Transform3D::from_translation_rotation(
                f32x3(&model.wheel_centre(j)),
                quat(&z_onto(&axis)),
            ),
        )?;
        rec.log_static(
            format!("{mount}/rotor/disc"),
            &rerun::Cylinders3D::from_lengths_and_radii([thickness], [radius])
                .with_colors([with_alpha(WHEEL_COLOURS[j])]),
        )?;
        rec.log_static(
            format!("{mount}/rotor/marker"),
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[0.8 * radius, 0.0, 0.0]],
                [[0.12 * radius, 0.06 * radius, 0.7 * thickness]],
            )
            .with_colors([with_alpha(0xFF_FF_FF_FF)])
            .with_fill_mode(rerun::FillMode::Solid),
        )?;
    }
    Ok(())
}

/// Logs the floor, the pivot and the axes convention.
pub fn log_world(rec: &RecordingStream, model: &Model) -> RecordingStreamResult<()> {
    rec.log_static(WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let half = (2.0 * model.side) as f32;
    rec.log_static(
        format!("{WORLD}/floor"),
        &rerun::Boxes3D::from_centers_and_half_sizes([[0.0, 0.0, -0.001]], [[half, half, 0.001]])
            .with_colors([0x70_78_80_FF])
            .with_fill_mode(rerun::FillMode::Solid),
    )?;
    rec.log_static(
        format!("{WORLD}/pivot"),
        &rerun::Points3D::new([[0.0f32, 0.0, 0.0]])
            .with_radii([0.004])
            .with_colors([0x20_20_20_FF]),
    )?;
    Ok(())
}

/// Logs the names, units and colours of the series.
pub fn log_series_styles(rec: &RecordingStream, specs: &[SeriesSpec]) -> RecordingStreamResult<()> {
    for s in specs {
        rec.log_static(
            s.path.as_str(),
            &rerun::SeriesLines::new()
                .with_names(s.names.iter().map(String::as_str))
                .with_colors(s.colours.iter().copied()),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_series_has_a_name_and_colour_per_value_and_shows_something_of_its_own() {
        let specs = series(true, true, true);
        for (i, a) in specs.iter().enumerate() {
            for b in &specs[i + 1..] {
                assert_ne!(a.shows, b.shows, "{} and {}", a.path, b.path);
            }
        }
        let mut paths: Vec<&str> = specs.iter().map(|s| s.path.as_str()).collect();
        paths.sort_unstable();
        paths.dedup();
        assert_eq!(paths.len(), specs.len());
    }

    #[test]
    #[should_panic(expected = "a name per value")]
    fn a_series_with_a_name_short_is_refused() {
        SeriesSpec::new("plots/x", vec!["a".into()], vec![0], Shows::Attitude);
    }
}
