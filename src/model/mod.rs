//! The immutable model: parameters, frames, the motor law and the shared state type.

pub mod brake;
pub mod edge;
pub mod frames;
pub mod motor;
pub mod params;
pub mod state;
pub mod support;

pub use motor::MotorOutput;
pub use params::{Model, Params};
pub use state::CubeState;
pub use support::{Balance, Floor, Pose, Stop, Support, Wheel};
