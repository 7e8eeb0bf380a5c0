//! What is wrong with a scene: where (file, line, field) and which rule.

use std::fmt;
use std::path::PathBuf;

/// What is wrong with a scene.
#[derive(Debug)]
pub enum SceneError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    Syntax {
        source: String,
        line: usize,
        col: usize,
        message: String,
    },
    Invalid {
        source: String,
        field: String,
        rule: String,
        line: Option<usize>,
    },
    /// A command-line value that overrides a scene field breaks the field's rule.
    Option { option: String, rule: String },
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneError::Io { path, source } => {
                write!(f, "cannot read {}: {source}", path.display())
            }
            SceneError::Syntax {
                source,
                line,
                col,
                message,
            } => write!(f, "{source}:{line}:{col}: {message}"),
            SceneError::Invalid {
                source,
                field,
                rule,
                line,
            } => match line {
                Some(line) => write!(f, "{source}:{line}: field `{field}`: {rule}"),
                None => write!(f, "{source}: field `{field}` (default value): {rule}"),
            },
            SceneError::Option { option, rule } => write!(f, "{option} {rule}"),
        }
    }
}

impl std::error::Error for SceneError {}
