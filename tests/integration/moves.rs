//! The cube's moves beyond balancing in place: the turn on the corner.

use cubli::model::frames;
use cubli::plant::PlantKind;
use cubli::sim::Trajectory;

use super::common::{run_on, shipped_for};

/// scenes/turn.ron turns by 90 deg and holds it on every corner plant; the wheels take the
/// turn's vertical momentum as -Iz w_z / Iw predicts, and the cube's total vertical momentum
/// stays what it was.
#[test]
fn the_turn_reaches_its_heading_and_holds_it() {
    let scene = shipped_for("turn", false, None);
    let p = scene.truth().params;
    for plant in [PlantKind::Rapier, PlantKind::Exact] {
        let mut traj = Trajectory::default();
        let out = run_on(&scene, plant, &mut [&mut traj]);
        let last = out.final_state;
        let heading = frames::to_deg(last.angles().z);
        let tilt = frames::to_deg(last.tilt());
        eprintln!(
            "turn on {}: heading {heading:.4} deg, tilt {tilt:.5} deg",
            plant.name()
        );
        assert!(
            (heading - 90.0).abs() < 0.05,
            "{}: heading {heading} deg",
            plant.name()
        );
        assert!(tilt < 0.05, "{}: tilt {tilt} deg", plant.name());
        // At the peak yaw rate (mid-turn) the wheels' mean speed is -Iz w_z / (sqrt3 Iw).
        let peak = traj
            .records
            .iter()
            .max_by(|a, b| a.state.omega.z.abs().total_cmp(&b.state.omega.z.abs()))
            .unwrap();
        let w = peak.state.omega.z;
        assert!(
            (frames::to_deg(w) - 45.0).abs() < 2.0,
            "peak yaw rate {} deg/s",
            frames::to_deg(w)
        );
        let mean = peak.state.wheel_speed.sum() / 3.0;
        let predicted = -p.iz * w / (3f64.sqrt() * p.iw);
        assert!(
            (mean - predicted).abs() < 0.05 * predicted.abs(),
            "{}: wheels {mean} rad/s at the peak rate, {predicted} predicted",
            plant.name()
        );
    }
}
