//! Helpers shared by the test modules.

use cubli::model::{CubeState, Model, frames};
use cubli::plant::{self, Plant, PlantConfig, PlantKind};
use nalgebra::Vector3;

/// A state at rest-free initial conditions from attitude angles in degrees.
pub fn initial(angles_deg: [f64; 3], omega: [f64; 3], wheel_speed: [f64; 3]) -> CubeState {
    let a = Vector3::new(
        frames::to_rad(angles_deg[0]),
        frames::to_rad(angles_deg[1]),
        frames::to_rad(angles_deg[2]),
    );
    CubeState {
        t: 0.0,
        q: frames::quat_from_angles(&a),
        omega: Vector3::from(omega),
        wheel_speed: Vector3::from(wheel_speed),
        wheel_angle: Vector3::zeros(),
    }
}

pub fn config(model: &Model, initial: CubeState, dt: f64, substeps: usize) -> PlantConfig {
    PlantConfig {
        model: model.clone(),
        initial,
        dt,
        substeps,
    }
}

pub fn build(kind: PlantKind, config: &PlantConfig) -> Box<dyn Plant> {
    plant::build(kind, config).expect("default parameters build every plant")
}

/// Runs `steps` steps of constant volts and returns every state, the initial one first.
pub fn run(plant: &mut dyn Plant, steps: usize, volts: Vector3<f64>) -> Vec<CubeState> {
    let mut out = vec![plant.state()];
    for _ in 0..steps {
        plant.step(&volts);
        out.push(plant.state());
    }
    out
}

/// Largest angle between the attitudes of two trajectories, degrees.
pub fn max_attitude_difference_deg(a: &[CubeState], b: &[CubeState]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| frames::to_deg(x.q.angle_to(&y.q)))
        .fold(0.0, f64::max)
}
