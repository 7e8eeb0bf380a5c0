//! Runs assembled from scenes, plants, controllers and recorders.

pub mod crosscheck;
pub mod single;

pub use crosscheck::{Crosscheck, crosscheck};
pub use single::{RunRequest, run_scene};
