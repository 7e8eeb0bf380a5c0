//! Runs assembled from scenes, plants, controllers and recorders.

pub mod bench;
pub mod compare;
pub mod crosscheck;
pub mod single;
pub mod surface;
pub mod tune;

pub use crosscheck::{Crosscheck, Drive, crosscheck};
pub use single::{RecordingRequest, RunReport, RunRequest, run_scene, utc_stamp};
