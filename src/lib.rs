#![warn(missing_docs)]
#![forbid(unsafe_code)]
//! cubli: a simulator of a cubic robot balancing on one corner with three reaction wheels.
//!
//! Data flows one way: [`scene`] -> [`sim`] (plant, sensor, controller) -> [`record`].
//! - [`model`] holds the immutable parameters, frames, the motor and brake laws and the shared
//!   state; [`numerics`] the integrator and the seeded random streams;
//! - [`plant`] holds the physics behind one trait (Rapier multibody, exact, paper model);
//! - [`control`] holds the controllers;
//! - [`sensing`] holds what the controller reads: the noisy state, IMUs, encoders, estimators;
//! - [`experiment`] assembles runs from the above (single runs, cross-validation).

pub mod cli;
pub mod control;
pub mod error;
pub mod experiment;
pub mod format;
pub mod input;
pub mod link;
pub mod model;
pub mod numerics;
pub mod plant;
pub mod record;
mod rules;
pub mod scene;
pub mod sensing;
pub mod sim;
