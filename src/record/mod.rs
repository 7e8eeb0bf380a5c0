//! Observers of a run: files and summaries. They see each step's record and never steer.

pub mod csv;
pub mod file;
pub(crate) mod lock;
pub(crate) mod metrics;
pub(crate) mod plot;
pub(crate) mod recovery;
pub mod signals;
pub(crate) mod summary;
pub(crate) mod table;
pub mod track;
pub mod viewer;

pub use csv::CsvRecorder;
pub use lock::FolderLock;
pub use recovery::DisturbanceOutcome;
pub use summary::Summary;
