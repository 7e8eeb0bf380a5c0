//! The trajectory CSV: one row per recorded step, SI units.
//!
//! The columns, each with its unit, are the table [`COLUMNS`]: the state (time, quaternion,
//! body rates, wheel speeds and angles), attitude, applied volts, tilt, currents, rotor
//! torques, energy, vertical momentum and motor work; the external torque about the pivot and
//! its work; the measured attitude; the commanded volts (before the drivers); attitude and tilt
//! in degrees (the scenes' unit); the corner O's position and velocity on the floor (zero
//! on a pivot or an edge); the floor's contact points and their total normal force over the
//! step before the row's state. docs/csv.md lists them for users.
//! The volts of a row are those applied over the step that starts at that row's state.

use std::io::Write;
use std::path::Path;

use super::file::AtomicFile;
use nalgebra::Vector3;

use crate::control::Channel;
use crate::model::{Model, frames};
use crate::sim::{Observer, Outcome, StepRecord};

/// A record with the quantities several columns read, worked out once per row.
pub struct Row<'a> {
    /// The record.
    pub r: &'a StepRecord,
    /// Attitude angles (alpha, beta, gamma), rad.
    pub angles: Vector3<f64>,
    /// The measured attitude angles, rad.
    pub measured: Vector3<f64>,
    /// Tilt, rad.
    pub tilt: f64,
    /// Energy, J.
    pub energy: f64,
    /// Vertical angular momentum, N m s.
    pub momentum: f64,
}

impl<'a> Row<'a> {
    /// The row of `r` on `model`.
    pub fn of(model: &Model, r: &'a StepRecord) -> Self {
        Self {
            r,
            angles: r.state.angles(),
            measured: r.measured.angles(),
            tilt: r.state.tilt(),
            energy: r.state.energy(model),
            momentum: r.state.vertical_momentum(model),
        }
    }
}

/// One column: its name, unit and value in a row.
pub struct Column {
    /// The header's name.
    pub name: &'static str,
    /// Its unit ("1" for a pure number or a count).
    pub unit: &'static str,
    /// The value in a row.
    pub value: fn(&Row<'_>) -> f64,
}

const fn col(name: &'static str, unit: &'static str, value: fn(&Row<'_>) -> f64) -> Column {
    Column { name, unit, value }
}

/// Every column, in the order of the module doc: the one table the header, the rows and the
/// Python arrays are read from.
pub const COLUMNS: [Column; 52] = [
    col("t", "s", |w| w.r.state.t),
    col("qw", "1", |w| w.r.state.q.coords.w),
    col("qx", "1", |w| w.r.state.q.coords.x),
    col("qy", "1", |w| w.r.state.q.coords.y),
    col("qz", "1", |w| w.r.state.q.coords.z),
    col("wx", "rad/s", |w| w.r.state.omega.x),
    col("wy", "rad/s", |w| w.r.state.omega.y),
    col("wz", "rad/s", |w| w.r.state.omega.z),
    col("OmA", "rad/s", |w| w.r.state.wheel_speed.x),
    col("OmB", "rad/s", |w| w.r.state.wheel_speed.y),
    col("OmC", "rad/s", |w| w.r.state.wheel_speed.z),
    col("phiA", "rad", |w| w.r.state.wheel_angle.x),
    col("phiB", "rad", |w| w.r.state.wheel_angle.y),
    col("phiC", "rad", |w| w.r.state.wheel_angle.z),
    col("alpha", "rad", |w| w.angles.x),
    col("beta", "rad", |w| w.angles.y),
    col("gamma", "rad", |w| w.angles.z),
    col("vA", "V", |w| w.r.motor.volts.x),
    col("vB", "V", |w| w.r.motor.volts.y),
    col("vC", "V", |w| w.r.motor.volts.z),
    col("tilt", "rad", |w| w.tilt),
    col("iA", "A", |w| w.r.motor.current.x),
    col("iB", "A", |w| w.r.motor.current.y),
    col("iC", "A", |w| w.r.motor.current.z),
    col("tauA", "N m", |w| w.r.motor.torque.x),
    col("tauB", "N m", |w| w.r.motor.torque.y),
    col("tauC", "N m", |w| w.r.motor.torque.z),
    col("E", "J", |w| w.energy),
    col("Lz", "N m s", |w| w.momentum),
    col("W", "J", |w| w.r.motor_work),
    col("tau_ext_x", "N m", |w| w.r.external.torque_about_pivot.x),
    col("tau_ext_y", "N m", |w| w.r.external.torque_about_pivot.y),
    col("tau_ext_z", "N m", |w| w.r.external.torque_about_pivot.z),
    col("W_ext", "J", |w| w.r.external.work),
    col("alpha_meas", "rad", |w| w.measured.x),
    col("beta_meas", "rad", |w| w.measured.y),
    col("gamma_meas", "rad", |w| w.measured.z),
    col("vcA", "V", |w| w.r.commanded_volts.x),
    col("vcB", "V", |w| w.r.commanded_volts.y),
    col("vcC", "V", |w| w.r.commanded_volts.z),
    col("alpha_deg", "deg", |w| frames::to_deg(w.angles.x)),
    col("beta_deg", "deg", |w| frames::to_deg(w.angles.y)),
    col("gamma_deg", "deg", |w| frames::to_deg(w.angles.z)),
    col("tilt_deg", "deg", |w| frames::to_deg(w.tilt)),
    col("x_O", "m", |w| w.r.state.position.x),
    col("y_O", "m", |w| w.r.state.position.y),
    col("z_O", "m", |w| w.r.state.position.z),
    col("vx_O", "m/s", |w| w.r.state.velocity.x),
    col("vy_O", "m/s", |w| w.r.state.velocity.y),
    col("vz_O", "m/s", |w| w.r.state.velocity.z),
    col("contacts", "1", |w| w.r.contact_count as f64),
    col("Fn", "N", |w| {
        w.r.contacts().iter().map(|c| c.force.z).sum()
    }),
];

/// The header line: the column names, comma-separated, then the controller's `channels`.
pub fn header(channels: &[Channel]) -> String {
    let fixed = COLUMNS.iter().map(|c| c.name);
    let named = channels.iter().map(|c| c.name.as_str());
    fixed.chain(named).collect::<Vec<_>>().join(",")
}

/// Writes each record as a CSV row, to a partial file renamed when the run ends.
pub struct CsvRecorder {
    file: AtomicFile,
    row: String,
    channels: usize,
}

impl CsvRecorder {
    /// A recorder writing to `path` when finished, with a column per channel of the
    /// controller after the fixed ones (NaN where a step gave no value).
    pub fn create(path: &Path, channels: &[Channel]) -> std::io::Result<Self> {
        let mut file = AtomicFile::create(path)?;
        writeln!(file.writer()?, "{}", header(channels))?;
        Ok(Self {
            file,
            row: String::with_capacity(512),
            channels: channels.len(),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        self.file.path()
    }
}

impl Observer for CsvRecorder {
    fn observe(&mut self, model: &Model, r: &StepRecord) -> std::io::Result<()> {
        use std::fmt::Write as _;
        self.row.clear();
        let named = (0..self.channels).map(|k| r.signals.get(k));
        for (k, v) in values(model, r).into_iter().chain(named).enumerate() {
            if k > 0 {
                self.row.push(',');
            }
            let _ = write!(self.row, "{v}");
        }
        self.row.push('\n');
        self.file.writer()?.write_all(self.row.as_bytes())
    }

    fn finish(&mut self, _model: &Model, _outcome: &Outcome) -> std::io::Result<()> {
        self.file.commit()
    }
}

/// The row of a record, in the order of [`COLUMNS`].
pub fn values(model: &Model, r: &StepRecord) -> [f64; COLUMNS.len()] {
    let row = Row::of(model, r);
    COLUMNS.each_ref().map(|c| (c.value)(&row))
}

#[cfg(test)]
mod tests {
    use super::COLUMNS;

    /// The manual's table names every column with its unit, in order.
    #[test]
    fn the_manual_lists_every_column_with_its_unit_in_order() {
        let listed: Vec<(&str, &str)> = include_str!("../../docs/csv.md")
            .lines()
            .filter_map(|l| l.strip_prefix("| `"))
            .filter_map(|l| {
                let (name, rest) = l.split_once("` | ")?;
                Some((name, rest.split(" |").next()?))
            })
            .collect();
        let table: Vec<(&str, &str)> = COLUMNS.iter().map(|c| (c.name, c.unit)).collect();
        assert_eq!(listed, table);
    }
}
