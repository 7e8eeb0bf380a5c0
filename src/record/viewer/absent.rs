//! The recorder of a build without the Rerun SDK: the same type, which cannot be made.

use std::convert::Infallible;
use std::path::PathBuf;

use super::{FileRequest, Ghost, Live, NEEDS_VIEWER, RecorderOptions};
use crate::control::Reference;
use crate::model::Model;
use crate::sim::{Observer, Outcome, StepRecord};

/// The Rerun observer of a run; in this build [`RerunRecorder::new`] always refuses.
pub struct RerunRecorder {
    /// Things the user should be told once.
    pub notices: Vec<String>,
    /// The finished file.
    pub saved: Option<PathBuf>,
    /// Why the file could not be finished.
    pub failure: Option<String>,
    never: Infallible,
}

impl RerunRecorder {
    /// Refuses: recordings need the `viewer` feature.
    pub fn new(
        _model: &Model,
        _reference: Reference,
        _options: RecorderOptions,
        _file: Option<FileRequest>,
        _live: &Live,
        _ghosts: Vec<Ghost>,
    ) -> Result<Self, std::io::Error> {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            NEEDS_VIEWER,
        ))
    }
}

impl Observer for RerunRecorder {
    fn observe(&mut self, _model: &Model, _r: &StepRecord) -> std::io::Result<()> {
        match self.never {}
    }

    fn finish(&mut self, _model: &Model, _outcome: &Outcome) -> std::io::Result<()> {
        match self.never {}
    }
}
