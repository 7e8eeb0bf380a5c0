//! The cube's moves beyond balancing in place: the turn on the corner, the falls, walking.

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

/// scenes/fall-to-edge.ron lowers the cube from its corner onto edge A and balances it there.
/// With the paper's unlimited current it meets the floor at under 1 rad/s; through its 10 A
/// driver it cannot (the wheels can take only 0.218 J of the 0.340 J over the turn: at least
/// 2.6 rad/s), and it lands as slowly as that and a margin allow, and holds the edge.
#[test]
fn the_fall_lands_on_the_commanded_edge() {
    use cubli::record::Summary;
    let path = format!("{}/scenes/fall-to-edge.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let unlimited = text.replace("        i_max: 10.0,", "");
    assert_ne!(unlimited, text);
    for (label, text, bound) in [("10 A", &text, 3.6), ("unlimited", &unlimited, 1.0)] {
        let scene = cubli::scene::parse(text, &path).unwrap();
        for plant in [PlantKind::Rapier, PlantKind::RapierRigid] {
            let mut summary = Summary {
                balance: scene.balance(),
                ..Summary::default()
            };
            run_on(&scene, plant, &mut [&mut summary]);
            let (t, rate) = summary.landing.expect("a new contact");
            let end = summary.contacts.unwrap().1;
            eprintln!(
                "fall, {label}, {}: lands at {t:.3} s at {rate:.3} rad/s, ends on {end} contacts",
                plant.name()
            );
            assert!(
                rate < bound,
                "{label} on {}: {rate} rad/s at the floor",
                plant.name()
            );
            assert_eq!(
                end,
                2,
                "{label} on {}: on the edge at the end",
                plant.name()
            );
            let off = frames::to_deg(summary.last_balance_error);
            assert!(
                off < 0.1,
                "{label} on {}: {off} deg from the edge balance",
                plant.name()
            );
        }
    }
}

/// scenes/fall-to-face.ron goes from the corner by way of edge A onto face B and lies there;
/// with unlimited current it lies down at under 1 rad/s, through its 10 A driver no slower than
/// one wheel's work allows (0.197 of 0.44 J: 4.3 rad/s at least). From an edge (the shipped edge
/// start) it lowers itself onto the face it is told, C.
#[test]
fn the_fall_lies_down_on_the_commanded_face() {
    use cubli::record::Summary;
    let root = env!("CARGO_MANIFEST_DIR");
    let path = format!("{root}/scenes/fall-to-face.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let unlimited = text.replace("        i_max: 10.0,", "");
    let edge = std::fs::read_to_string(format!("{root}/scenes/edge-balance.ron"))
        .unwrap()
        .replace(
            "controller: FuzzyPid(),",
            "controller: Fall(onto: Face(C)),",
        )
        .replace("duration: 3.0,", "duration: 2.5,");
    for (label, text, bound) in [
        ("10 A", text.as_str(), 5.5),
        ("unlimited", unlimited.as_str(), 1.0),
        ("from edge A onto face C", edge.as_str(), 1.0),
    ] {
        let scene = cubli::scene::parse(text, &path).unwrap();
        let mut summary = Summary {
            balance: scene.balance(),
            ..Summary::default()
        };
        run_on(&scene, PlantKind::Rapier, &mut [&mut summary]);
        let (t, rate) = summary.face_landing.expect("lies down");
        let end = summary.contacts.unwrap().1;
        let off = frames::to_deg(summary.last_balance_error);
        eprintln!(
            "fall, {label}: lies down at {t:.3} s at {rate:.3} rad/s, {end} contacts, {off:.3} deg off the face"
        );
        assert!(rate < bound, "{label}: {rate} rad/s");
        assert!(
            end >= 3 && off < 1.0,
            "{label}: {end} contacts, {off} deg off the face"
        );
    }
}

/// The walk scene with `friction` on its floor.
fn walk_scene(name: &str, friction: &str) -> cubli::scene::Scene {
    let path = format!("{}/scenes/{name}.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text.replace("friction: 0.8", &format!("friction: {friction}"));
    cubli::scene::parse(&text, &path).unwrap()
}

/// scenes/walk.ron rolls the cube once each way (+x, +y, -x, -y) and its centre ends within
/// 2 cm of where it started over the floor; scenes/walk-line.ron rolls it five times along +x,
/// each step moving the centre one side s. Both on floors of friction 0.8 and 0.5, on both
/// contact plants, through the 10 A driver.
#[test]
fn the_walks_end_where_their_steps_take_them() {
    use cubli::record::Summary;
    for friction in ["0.8", "0.5"] {
        for plant in [PlantKind::Rapier, PlantKind::RapierRigid] {
            for (name, steps) in [("walk", 4), ("walk-line", 5)] {
                let scene = walk_scene(name, friction);
                let side = scene.model().side;
                let mut summary = Summary {
                    balance: scene.balance(),
                    ..Summary::default()
                };
                run_on(&scene, plant, &mut [&mut summary]);
                let t = &summary.track;
                let start = t.start_xy.unwrap();
                let moved = [t.last_xy[0] - start[0], t.last_xy[1] - start[1]];
                eprintln!(
                    "{name} on friction {friction}, {}: {} steps at {:?} s, moved ({:.4}, {:.4}) m",
                    plant.name(),
                    t.steps_at_s.len(),
                    t.steps_at_s,
                    moved[0],
                    moved[1]
                );
                assert_eq!(
                    t.steps_at_s.len(),
                    steps,
                    "{name}, {friction}, {}",
                    plant.name()
                );
                if name == "walk" {
                    assert!(t.displacement_m() < 0.02, "{} m", t.displacement_m());
                } else {
                    // Along +x by five sides, within the slip of 2 cm, and straight.
                    assert!((moved[0] - 5.0 * side).abs() < 0.02, "{moved:?}");
                    assert!(moved[1].abs() < 0.02, "{moved:?}");
                }
                let off = frames::to_deg(summary.last_balance_error);
                assert!(off < 1.0, "{off} deg off lying flat");
            }
        }
    }
}

/// A walk refuses a heading its sides do not point to, a heading that is not a number, an
/// empty path, and a scene with no floor or no brakes, each naming the field.
#[test]
fn a_walk_refuses_what_it_cannot_walk() {
    use super::common::assert_scene_rejected;
    let path = format!("{}/scenes/walk.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let path_of = |p: &str| text.replace("path: [0.0, 90.0, 180.0, 270.0]", p);
    let diagonal = path_of("path: [0.0, 45.0]");
    let nan = path_of("path: [0.0, NaN]");
    let empty = path_of("path: []");
    let pivot = text.replace("support: Floor(friction: 0.8, restitution: 0.0),", "");
    let unbraked = text.replace("brake: (torque: 5.0, engage_s: 0.005),   // N m, s", "");
    assert_ne!(pivot, text);
    assert_ne!(unbraked, text);
    assert_scene_rejected(&[
        (
            "diagonal.ron",
            &diagonal,
            vec![
                "controller.path[1]",
                "-90.0, 0.0, 90.0, 180.0 deg",
                "not 45.0",
            ],
        ),
        ("nan.ron", &nan, vec!["controller.path[1]", "finite"]),
        (
            "empty.ron",
            &empty,
            vec!["controller.path", "at least one step"],
        ),
        ("pivot.ron", &pivot, vec!["support", "needs the floor"]),
        ("unbraked.ron", &unbraked, vec!["needs wheel brakes"]),
    ]);
}
