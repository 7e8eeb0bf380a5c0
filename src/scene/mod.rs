//! Scenes: RON files describing one simulation, read with serde and validated into plain data.
//!
//! Every field has a default (the paper's Table 1 for the parameters), so a scene names only
//! what it changes. Syntax errors carry the file, line and column; physically impossible values
//! carry the field, the rule broken and, where the field is written in the file, its line.

mod compiled;
mod error;
mod load;
mod locate;
mod spec;
mod validate;

pub use compiled::Scene;
pub use error::SceneError;
pub use load::{
    from_spec, load, load_or_default, load_rules, load_with_duration, parse, parse_rules,
    parse_with, start_angles, to_ron,
};
pub(crate) use load::{read_ron, read_text};
pub use locate::locate_field;
pub use spec::{InitialSpec, PartialParams, SceneSpec};
pub use validate::{Violation, unsupported, validate};

/// The scene shipped inside the binary, used when no scene file is given.
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/paper-balance.ron");
/// The name reported for the embedded default scene.
pub const DEFAULT_SCENE_NAME: &str = "scenes/paper-balance.ron (embedded)";
