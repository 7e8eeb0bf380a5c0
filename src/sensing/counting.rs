//! The sensors' counts for a controller in the simulator that runs its own front end and
//! estimator, as a firmware does: each step the chain's counts go to a shared slot the
//! controller reads, and the estimate the controller reports comes back as the measured state.

use std::sync::{Arc, Mutex};

use nalgebra::{UnitQuaternion, Vector3};

use super::{CountedReading, Raw, Sensing, Sensor};
use crate::model::CubeState;

/// What the controller reads (the last counts, with their front end) and reports back (its
/// attitude estimate and body rate, if it has one).
#[derive(Debug, Default)]
pub struct CountsSlot {
    /// The counts of the step being taken.
    pub counts: Option<CountedReading>,
    /// The controller's estimate at its last update: attitude, body rate (rad/s).
    pub estimate: Option<(UnitQuaternion<f64>, Vector3<f64>)>,
}

/// A [`Sensor`] that hands the counts of a [`Sensing`] chain to the controller.
pub struct CountingSensor {
    chain: Box<Sensing>,
    slot: Arc<Mutex<CountsSlot>>,
}

impl CountingSensor {
    /// Over `chain`, its counts shared through the returned slot.
    pub fn new(chain: Box<Sensing>) -> (Self, Arc<Mutex<CountsSlot>>) {
        let slot = Arc::new(Mutex::new(CountsSlot::default()));
        (
            Self {
                chain,
                slot: slot.clone(),
            },
            slot,
        )
    }
}

impl Sensor for CountingSensor {
    /// The true state with the counted wheels, and the controller's estimate where it gave
    /// one (as a board's is recorded).
    fn measure(&mut self, truth: &CubeState) -> CubeState {
        let counts = self.chain.read_counts(truth);
        let mut measured = *truth;
        measured.wheel_angle = counts.wheel_angle;
        measured.wheel_speed = counts.wheel_speed;
        let Ok(mut slot) = self.slot.lock() else {
            return measured;
        };
        if let Some((q, rate)) = slot.estimate {
            measured.q = q;
            measured.omega = rate;
        }
        slot.counts = Some(counts);
        measured
    }

    fn raw(&self) -> Option<Raw> {
        self.chain.raw()
    }
}
