//! The trajectory CSV: one row per recorded step, SI units.
//!
//! Columns: t,qw,qx,qy,qz,wx,wy,wz,OmA,OmB,OmC,phiA,phiB,phiC,alpha,beta,gamma,vA,vB,vC,
//! then tilt (rad), currents iA..iC (A), rotor torques tauA..tauC (N m), energy E (J),
//! vertical angular momentum Lz (N m s) and motor work W (J); then the external torque about
//! the pivot tau_ext_x..z (world, N m) and the external work W_ext (J), the measured attitude
//! alpha_meas..gamma_meas (rad), the commanded volts vcA..vcC (V, before the drivers), and the
//! attitude and tilt in degrees alpha_deg, beta_deg, gamma_deg, tilt_deg (the scenes' unit).
//! Then the corner O's position x_O, y_O, z_O (world, m) and velocity vx_O, vy_O, vz_O (m/s),
//! zero unless the cube is on the floor, the number of floor contact points and the total
//! normal force Fn (N) of the floor on the cube over the step before the row's state.
//! The volts of a row are those applied over the step that starts at that row's state.

use std::io::Write;
use std::path::Path;

use super::file::AtomicFile;
use crate::model::{Model, frames};
use crate::sim::{Observer, Outcome, StepRecord};

/// The header line: the column names, as the module doc lists them.
pub const HEADER: &str = "t,qw,qx,qy,qz,wx,wy,wz,OmA,OmB,OmC,phiA,phiB,phiC,alpha,beta,gamma,vA,vB,vC,\
tilt,iA,iB,iC,tauA,tauB,tauC,E,Lz,W,\
tau_ext_x,tau_ext_y,tau_ext_z,W_ext,alpha_meas,beta_meas,gamma_meas,vcA,vcB,vcC,\
alpha_deg,beta_deg,gamma_deg,tilt_deg,x_O,y_O,z_O,vx_O,vy_O,vz_O,contacts,Fn";

/// Number of columns.
pub const COLUMNS: usize = 52;

/// Writes each record as a CSV row, to a partial file renamed when the run ends.
pub struct CsvRecorder {
    file: AtomicFile,
    row: String,
}

impl CsvRecorder {
    /// A recorder writing to `path` when finished.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut file = AtomicFile::create(path)?;
        writeln!(file.writer()?, "{HEADER}")?;
        Ok(Self {
            file,
            row: String::with_capacity(512),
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
        for (k, v) in values(model, r).iter().enumerate() {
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

/// The row of a record, in the order of [`HEADER`].
pub fn values(model: &Model, r: &StepRecord) -> [f64; COLUMNS] {
    let s = &r.state;
    let a = s.angles();
    let m = &r.motor;
    let mut values = [0.0; COLUMNS];
    values[0] = s.t;
    values[1..14].copy_from_slice(&s.to_array());
    let rest = [
        a.x,
        a.y,
        a.z,
        m.volts.x,
        m.volts.y,
        m.volts.z,
        s.tilt(),
        m.current.x,
        m.current.y,
        m.current.z,
        m.torque.x,
        m.torque.y,
        m.torque.z,
        s.energy(model),
        s.vertical_momentum(model),
        r.motor_work,
    ];
    values[14..30].copy_from_slice(&rest);
    let e = &r.external;
    let seen = r.measured.angles();
    let c = &r.commanded_volts;
    let deg = a.map(frames::to_deg);
    values[30..44].copy_from_slice(&[
        e.torque_about_pivot.x,
        e.torque_about_pivot.y,
        e.torque_about_pivot.z,
        e.work,
        seen.x,
        seen.y,
        seen.z,
        c.x,
        c.y,
        c.z,
        deg.x,
        deg.y,
        deg.z,
        frames::to_deg(s.tilt()),
    ]);
    let normal: f64 = r.contacts().iter().map(|c| c.force.z).sum();
    let (p, v) = (&s.position, &s.velocity);
    values[44..].copy_from_slice(&[p.x, p.y, p.z, v.x, v.y, v.z, r.contact_count as f64, normal]);
    values
}
