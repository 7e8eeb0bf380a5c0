//! Every run streamed to the Rerun viewer: a 3D cube pivoting on its corner with turning
//! wheels, torque and gravity arrows, optional translucent ghosts (the same voltages on an
//! analytic plant), and time series grouped by meaning, with events as text.
//!
//! Rows are buffered and sent with `send_columns` in chunks, so recording costs little next to
//! the physics; a live viewer gets each chunk as it is made.
//!
//! The Rerun SDK is the `viewer` cargo feature (on by default). Built without it, the options
//! and addresses stay, and [`RerunRecorder::new`] refuses with [`NEEDS_VIEWER`]; the commands
//! refuse before the run, with exit code 2.

mod address;
mod ghost;

#[cfg(feature = "viewer")]
pub(crate) mod layout;
#[cfg(feature = "viewer")]
mod limits;
#[cfg(feature = "viewer")]
mod recorder;
#[cfg(feature = "viewer")]
pub(crate) mod sinks;
#[cfg(feature = "viewer")]
mod stream;

#[cfg(not(feature = "viewer"))]
mod absent;

pub use address::{DEFAULT_URL, Live, SPAWN_TIMEOUT, viewer_address};
pub use ghost::{Ghost, GhostSource};

#[cfg(not(feature = "viewer"))]
pub use absent::RerunRecorder;
#[cfg(feature = "viewer")]
pub use limits::LIMIT_GAP_S;
#[cfg(feature = "viewer")]
pub use recorder::RerunRecorder;
#[cfg(feature = "viewer")]
pub use sinks::verify_rrd;

use crate::record::file::Naming;
use crate::sim::disturbance::Event;

/// Whether this build can record (the `viewer` feature).
pub const AVAILABLE: bool = cfg!(feature = "viewer");

/// Why a build without the `viewer` feature records nothing.
pub const NEEDS_VIEWER: &str = "recordings need the default build: this cubli was built \
    without the `viewer` feature (cargo build --no-default-features); build it with `cargo build \
    --release`";

/// `Ok` when this build can record; otherwise why not, naming what asked for it.
pub fn require(what: &str) -> Result<(), String> {
    if AVAILABLE {
        Ok(())
    } else {
        Err(format!("{what}: {NEEDS_VIEWER}"))
    }
}

/// How to record.
#[derive(Debug, Clone, Default)]
pub struct RecorderOptions {
    /// Record every n-th step (1: all).
    pub log_every: u64,
    /// Pace the run to the wall clock (for watching live).
    pub realtime: bool,
    /// Log the controller's internals (e, ec, gains).
    pub with_controller: bool,
    /// Log the measured attitude beside the true one (the sensors are not perfect).
    pub measured: bool,
    /// The run's disturbances, in the order of [`crate::sim::ExternalRecord::active`].
    pub disturbances: Vec<Event>,
    /// The cube is a free body on the floor: log its position and the floor's contacts.
    pub floating: bool,
    /// Log the first IMU's raw readings (real sensing).
    pub raw: bool,
    /// When a held start is let go, s (`initial.held_s`).
    pub released_at_s: Option<f64>,
    /// The controller's channels (a plot for each of its own).
    pub channels: Vec<crate::control::Channel>,
    /// What produced the run, as the recording's properties (name, text): the scene, the
    /// fields set from the command line, the plant, the controller.
    pub properties: Vec<(String, String)>,
}

/// Where the recording file goes.
pub struct FileRequest<'a> {
    /// Where the recording goes.
    pub path: &'a std::path::Path,
    /// How the file is named and replaced.
    pub naming: Naming,
}
