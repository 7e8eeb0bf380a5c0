//! Controllers: each maps a measured state to a command, every physics step.

pub mod open_loop;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::CubeState;

pub use open_loop::{OpenLoop, OpenLoopSettings, Replay, VoltageSegment};

/// What a controller asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Wheel voltages, V (clipped by the plant to the supply limit).
    Volts(Vector3<f64>),
}

/// A discrete-time controller acting once per physics step.
pub trait Controller {
    /// Short name used in reports.
    fn name(&self) -> &'static str;
    /// The command for the step that starts at the measured state `measured`; `dt` is the
    /// step, s.
    fn update(&mut self, measured: &CubeState, dt: f64) -> Command;
}

/// The controller a scene asks for, with its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControllerSpec {
    /// Constant volts, optionally changed at given times.
    OpenLoop(OpenLoopSettings),
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec::OpenLoop(OpenLoopSettings::default())
    }
}

impl ControllerSpec {
    /// Builds the controller.
    pub fn build(&self) -> Box<dyn Controller> {
        match self {
            ControllerSpec::OpenLoop(s) => Box::new(OpenLoop::new(s.clone())),
        }
    }
}
