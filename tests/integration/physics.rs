//! The plants against each other and against the invariants of the exact model.

use crate::common::*;
use cubli::model::{Model, frames};
use cubli::plant::PlantKind;
use nalgebra::Vector3;

#[test]
fn rapier_passive_fall_matches_exact() {
    let model = Model::default();
    let init = initial([5.0, -5.0, 10.0], [0.0; 3], [0.0; 3]);
    let steps = 300;
    let c = config(&model, init, 1e-3, 4);
    let exact = run(
        build(PlantKind::Exact, &c).as_mut(),
        steps,
        Vector3::zeros(),
    );
    let rapier = run(
        build(PlantKind::Rapier, &c).as_mut(),
        steps,
        Vector3::zeros(),
    );
    let diff = max_attitude_difference_deg(&exact, &rapier);
    eprintln!(
        "tilt exact {:.4} rapier {:.4} deg, max diff {diff:.5} deg",
        frames::to_deg(exact.last().unwrap().tilt()),
        frames::to_deg(rapier.last().unwrap().tilt())
    );
    assert!(diff < 0.1, "max attitude difference {diff} deg");
}
