//! Controllers from outside the library. A user crate registers a kind (its name, its settings
//! type, its constructor) and hands the registry to [`crate::cli::main_with`]; from then on the
//! kind is a controller like the built-in ones: `--controller NAME`, a scene's
//! `controller: Custom(name: "NAME", settings: (...))`, sweeps, compare, tune and recordings.
//!
//! The registry is installed once per process, before any scene is read: scenes, sweeps and
//! their manifests name kinds by string, and they are read in many places (worker threads of a
//! sweep among them), so the table they resolve against is global and immutable.
//!
//! Settings travel as a JSON value (the form sweeps set fields on) and are read into the
//! kind's own type when the scene is validated and when the controller is built; a kind whose
//! settings are absent gets its type's `Default`.

use std::sync::OnceLock;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::{Controller, Precision, Reference};
use crate::model::Model;

/// What a registered constructor is given.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The model the controller may assume: the scene's nominal parameters.
    pub model: &'a Model,
    /// What to track.
    pub reference: Reference,
    /// The control period, s.
    pub dt: f64,
    /// The arithmetic the scene asks for.
    pub precision: Precision,
}

type Build = dyn Fn(&Value, &Context) -> Result<Box<dyn Controller>, String> + Send + Sync;
type Check = dyn Fn(&Value) -> Result<Value, String> + Send + Sync;

/// One registered kind.
struct Entry {
    name: &'static str,
    about: &'static str,
    /// Reads the settings (null for absent) into the kind's type and writes them back whole.
    check: Box<Check>,
    build: Box<Build>,
}

/// The kinds a program adds to the built-in ones.
#[derive(Default)]
pub struct Registry {
    entries: Vec<Entry>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a kind named `name` (as typed after `--controller`; lower case and dashes, not a
    /// built-in name), described by `about`, whose settings are an `S` and which `build`
    /// constructs for a scene.
    ///
    /// # Panics
    /// If `name` is empty, taken by a built-in kind or registered twice: a programming error
    /// of the registering crate, seen on its first run.
    pub fn register<S, F>(mut self, name: &'static str, about: &'static str, build: F) -> Self
    where
        S: Serialize + DeserializeOwned + Default + 'static,
        F: Fn(&S, &Context) -> Result<Box<dyn Controller>, String> + Send + Sync + 'static,
    {
        assert!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c == '-'),
            "a controller kind's name is lower case letters and dashes, got {name:?}"
        );
        assert!(
            super::ControllerKind::BUILT_IN
                .iter()
                .all(|k| k.name() != name)
                && self.entries.iter().all(|e| e.name != name),
            "controller kind {name:?} is registered twice or is a built-in name"
        );
        let read = |v: &Value| -> Result<S, String> {
            match v {
                Value::Null => Ok(S::default()),
                v => serde_json::from_value(v.clone()).map_err(|e| e.to_string()),
            }
        };
        self.entries.push(Entry {
            name,
            about,
            check: Box::new(move |v| {
                read(v).and_then(|s| serde_json::to_value(s).map_err(|e| e.to_string()))
            }),
            build: Box::new(move |v, cx| read(v).and_then(|s| build(&s, cx))),
        });
        self
    }
}

static INSTALLED: OnceLock<Registry> = OnceLock::new();

/// Makes `registry` the process's table of added kinds. Only the first call takes effect;
/// a later one returns its registry back.
pub fn install(registry: Registry) -> Result<(), Registry> {
    INSTALLED.set(registry)
}

fn entries() -> &'static [Entry] {
    INSTALLED.get().map(|r| r.entries.as_slice()).unwrap_or(&[])
}

fn entry(name: &str) -> Option<&'static Entry> {
    entries().iter().find(|e| e.name == name)
}

/// The registered name equal to `name`, with the registry's lifetime.
pub fn find(name: &str) -> Option<&'static str> {
    entry(name).map(|e| e.name)
}

/// The names and descriptions of the registered kinds, in registration order.
pub fn kinds() -> impl Iterator<Item = (&'static str, &'static str)> {
    entries().iter().map(|e| (e.name, e.about))
}

/// The settings of kind `name` read and written back whole (defaults filled in), or why they
/// do not fit its settings type (or no such kind is registered).
pub fn check(name: &str, settings: &Value) -> Result<Value, String> {
    let e = entry(name).ok_or_else(|| unknown(name))?;
    (e.check)(settings)
}

/// Builds the controller of kind `name` with `settings`.
pub fn build(name: &str, settings: &Value, cx: &Context) -> Result<Box<dyn Controller>, String> {
    let e = entry(name).ok_or_else(|| unknown(name))?;
    (e.build)(settings, cx)
}

/// The message for a kind that is not registered.
pub fn unknown(name: &str) -> String {
    let mut known: Vec<&str> = super::ControllerKind::BUILT_IN
        .iter()
        .map(|k| k.name())
        .collect();
    known.extend(entries().iter().map(|e| e.name));
    format!(
        "no controller kind `{name}` (known: {}); a kind of your own is registered by a program \
         that calls cubli::cli::main_with",
        known.join(", ")
    )
}
