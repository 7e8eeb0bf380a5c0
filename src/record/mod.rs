//! Observers of a run: files and summaries. They see each step's record and never steer.

pub mod csv;
pub mod file;
pub mod goal;
pub mod lock;
pub mod metrics;
pub mod plot;
pub mod recovery;
pub mod summary;
pub mod table;
pub mod viewer;

pub use csv::CsvRecorder;
pub use summary::Summary;
