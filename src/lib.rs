//! cubli: a simulator of a cubic robot balancing on one corner with three reaction wheels.
//!
//! Data flows one way: [`scene`] -> [`sim`] (plant, sensor, controller) -> [`record`].

pub mod model;
pub mod plant;
