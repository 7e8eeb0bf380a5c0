//! The errors a command can end with, and the exit code of each.

use std::path::PathBuf;

use crate::plant::BuildError;
use crate::scene::SceneError;

/// A controller outside the simulator that failed during a run: why, and when.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{why}; the run stopped at t = {} s (step {step})", crate::format::num(*t))]
pub struct Lost {
    /// The controller's account of its failure.
    pub why: String,
    /// Time of the last step it answered, s.
    pub t: f64,
    /// That step.
    pub step: u64,
}

#[derive(Debug, thiserror::Error)]
/// Why a command failed; every one maps to a message and an exit code.
pub enum Error {
    /// The scene cannot be read or breaks a rule.
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// A command-line value is out of range or inconsistent.
    #[error("{0}")]
    Usage(String),
    /// The parameters cannot be built into a plant.
    #[error("{0}")]
    Build(#[from] BuildError),
    /// An output path is refused before the run (an input, a directory, a missing folder...).
    #[error("{0}")]
    Output(#[from] crate::record::file::OutputError),
    /// An output file cannot be created (checked before the run starts).
    #[error("cannot create {}: {source}", path.display())]
    CreateOutput {
        /// The file that could not be created.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Writing an output failed during or at the end of the run; the partial file was removed.
    #[error("writing {} failed: {source} (no file was left under that name)", path.display())]
    WriteOutput {
        /// The file being written.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The Rerun recording could not be finished (disk full, say); the partial file was removed.
    #[error("{0}")]
    Recording(String),
    /// The simulated state or a command became NaN or infinite.
    #[error(
        "{culprit} became non-finite at t = {} s (step {step}); the step is too large for \
         these parameters or a command is unbounded{}",
        crate::format::num(*t),
        kept.as_ref().map(|p| format!("; rows up to the last finite state are in {}", p.display())).unwrap_or_default()
    )]
    NonFinite {
        /// Time of the non-finite value, s.
        t: f64,
        /// Step at which it appeared.
        step: u64,
        /// What became non-finite.
        culprit: crate::sim::Culprit,
        /// The CSV kept with the rows up to the last finite state.
        kept: Option<PathBuf>,
    },
    /// The controller outside the simulator could not be started or configured.
    #[error(transparent)]
    Link(#[from] crate::link::LinkError),
    /// The controller outside the simulator failed during the run (stopped answering,
    /// refused a step).
    #[error(transparent)]
    Lost(#[from] Lost),
    /// The caller asked the run to stop (a sweep from Python on Ctrl-C); what was finished
    /// is kept.
    #[error("interrupted: {0}")]
    Interrupted(String),
    /// Some trials of a sweep could not run (their rows name why); the others' results are
    /// written.
    #[error("{0}")]
    TrialsFailed(String),
    /// The work asked for is estimated to be too large, and was not allowed.
    #[error("{0}")]
    TooLarge(String),
}

impl From<crate::record::file::WriteError> for Error {
    fn from(e: crate::record::file::WriteError) -> Self {
        use crate::record::file::WriteError;
        match e {
            WriteError::Create { path, source } => Error::CreateOutput { path, source },
            WriteError::Write { path, source } => Error::WriteOutput { path, source },
        }
    }
}

impl Error {
    /// The error of an output that cannot be created at `path`, for `map_err`.
    pub fn create_output(path: &std::path::Path) -> impl Fn(std::io::Error) -> Error + Copy + '_ {
        move |source| Error::CreateOutput {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The error of an output whose writing failed at `path`, for `map_err`.
    pub fn write_output(path: &std::path::Path) -> impl Fn(std::io::Error) -> Error + Copy + '_ {
        move |source| Error::WriteOutput {
            path: path.to_path_buf(),
            source,
        }
    }

    /// 2 for bad input (scene, command line, unusable output path), 1 for a run that failed.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Scene(_)
            | Error::Usage(_)
            | Error::Build(_)
            | Error::Output(_)
            | Error::TooLarge(_)
            | Error::CreateOutput { .. } => 2,
            Error::WriteOutput { .. }
            | Error::Recording(_)
            | Error::NonFinite { .. }
            | Error::Link(_)
            | Error::Lost(_)
            | Error::TrialsFailed(_)
            | Error::Interrupted(_) => 1,
        }
    }
}
