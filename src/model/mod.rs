//! The immutable model: parameters, frames, the motor law and the shared state type.

pub(crate) mod brake;
pub(crate) mod edge;
pub mod faces;
pub mod field;
pub mod frames;
pub mod motor;
pub(crate) mod params;
pub(crate) mod state;
pub mod support;

pub use edge::EdgeModel;
pub use field::Field;
pub use motor::MotorOutput;
pub use params::{Model, Params};
pub use state::CubeState;
pub use support::{Balance, Floor, Pose, Stop, Support, Wheel};
