//! What the controller sees of the plant's state.

use crate::model::CubeState;

/// Turns the true state into the measurement the controller receives.
pub trait Sensor {
    fn measure(&mut self, truth: &CubeState) -> CubeState;
}

/// A perfect sensor: the controller sees the true state.
#[derive(Debug, Default, Clone, Copy)]
pub struct Ideal;

impl Sensor for Ideal {
    fn measure(&mut self, truth: &CubeState) -> CubeState {
        *truth
    }
}
