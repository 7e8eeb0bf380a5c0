//! What is wrong with a scene: where (file, line, field) and which rule.

use std::fmt;
use std::path::PathBuf;

/// What is wrong with a scene.
#[derive(Debug)]
pub enum SceneError {
    /// A file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The text is not valid RON for a scene.
    Syntax {
        /// The file, for messages.
        source: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// The parser's message.
        message: String,
    },
    /// A field breaks a rule.
    Invalid {
        /// The file, for messages.
        source: String,
        /// The field, as a path (`controller.kp`).
        field: String,
        /// The rule broken.
        rule: String,
        /// Where the field is written; none for a default value.
        line: Option<usize>,
    },
    /// A command-line value that overrides a scene field breaks the field's rule.
    Option {
        /// The option, as typed.
        option: String,
        /// The rule it breaks.
        rule: String,
    },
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
