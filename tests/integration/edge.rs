//! The edge: the one-degree-of-freedom pendulum against the exact model on a hinge, the Rapier
//! hinge and the Rapier floor; the controllers holding the cube on its edge.

use cubli::experiment::rig::{self, RigRequest};
use cubli::model::EdgeModel;
use cubli::model::support::{self, Pose};
use cubli::model::{CubeState, Floor, Model, Support, Wheel, frames};
use cubli::plant::{self, PlantConfig, PlantKind};
use cubli::scene;
use cubli::sim::{self, Trajectory};
use nalgebra::Vector3;

const VOLTS: f64 = 3.0;

fn start(model: &Model, deg: f64) -> CubeState {
    CubeState {
        q: Pose::Edge(Wheel::A, deg).attitude(model),
        ..CubeState::upright()
    }
}

/// theta (deg) over `steps` steps of 1 ms under 3 V on wheel A: from the pendulum, RK4.
fn pendulum(model: &Model, deg: f64, steps: usize) -> Vec<f64> {
    let e = EdgeModel::new(model, Wheel::A);
    let p = &model.params;
    let mut x = e.from_cube(model, &start(model, deg));
    let mut out = vec![frames::to_deg(x[0])];
    for _ in 0..steps {
        x = e.step(&x, 1e-3, |om| p.kt / p.rm * (VOLTS - p.kb * om));
        out.push(frames::to_deg(x[0]));
    }
    out
}

/// theta (deg) over `steps` steps of a plant on `support` under 3 V on wheel A.
fn plant_theta(
    model: &Model,
    kind: PlantKind,
    support: Support,
    deg: f64,
    steps: usize,
) -> Vec<f64> {
    let config = PlantConfig {
        model: model.clone(),
        initial: start(model, deg),
        support,
        dt: 1e-3,
        substeps: 4,
    };
    let mut p = plant::build(kind, &config).unwrap();
    let theta = |s: &CubeState| frames::to_deg(support::edge_angle(model, Wheel::A, &s.q));
    let mut out = vec![theta(&p.state())];
    for _ in 0..steps {
        p.step_volts(&Vector3::new(VOLTS, 0.0, 0.0));
        out.push(theta(&p.state()));
    }
    out
}

/// Largest difference while the reference stays within 30 deg of the balance (the floor
/// meets a face at 45 deg).
fn worst(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .take_while(|(x, _)| x.abs() < 30.0)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_edge_balance_pose_lays_the_axis_flat_over_the_centre_of_mass() {
    let model = Model::default();
    for w in Wheel::ALL {
        let q = support::edge_balance(&model, w);
        let a = q * support::axis(&model, w).into_inner();
        let c = q * model.r_c;
        assert!(a.z.abs() < 1e-15, "{w:?}: axis not horizontal");
        // The centre of mass straight above the edge line through O.
        let off = c - c.dot(&a) * a;
        assert!(off.x.abs() < 1e-15 && off.y.abs() < 1e-15, "{w:?}: {off}");
        assert!((off.z - support::edge_lever(&model, w)).abs() < 1e-15);
        assert!((frames::to_deg(frames::tilt(&q)) - 35.264_389_682_754_654).abs() < 1e-9);
        // The angle reads back.
        let q5 = Pose::Edge(w, 5.0).attitude(&model);
        assert!((frames::to_deg(support::edge_angle(&model, w, &q5)) - 5.0).abs() < 1e-12);
    }
}

/// Falling off the edge from 2 deg under 3 V on wheel A, to 30 deg: the exact model on a hinge,
/// the Rapier hinge and the Rapier floor, and the exact plant on the floor, against the
/// pendulum.
#[test]
fn the_pendulum_matches_the_hinged_exact_model_and_rapier_on_hinge_and_floor() {
    let model = Model::default();
    let steps = 500;
    let reference = pendulum(&model, 2.0, steps);
    let exact = plant_theta(
        &model,
        PlantKind::Exact,
        Support::Edge(Wheel::A),
        2.0,
        steps,
    );
    let hinge = plant_theta(
        &model,
        PlantKind::Rapier,
        Support::Edge(Wheel::A),
        2.0,
        steps,
    );
    let floor = Support::Floor(Floor {
        friction: 2.0,
        restitution: 0.0,
    });
    let on_floor = plant_theta(&model, PlantKind::Rapier, floor, 2.0, steps);
    let (e, h, f) = (
        worst(&reference, &exact),
        worst(&reference, &hinge),
        worst(&reference, &on_floor),
    );
    eprintln!(
        "edge fall to 30 deg: exact on a hinge {e:.2e} deg, rapier hinge {h:.2e} deg, \
         rapier floor {f:.2e} deg from the pendulum"
    );
    assert!(
        reference[steps].abs() > 30.0,
        "the cube falls off the balance"
    );
    assert!(e < 1e-9, "exact hinge {e} deg");
    assert!(h < 0.1, "rapier hinge {h} deg");
    assert!(f < 0.05, "rapier floor {f} deg");
    // The one-body form on the same hinge and floor, held to the same bounds.
    let rigid_hinge = plant_theta(
        &model,
        PlantKind::RapierRigid,
        Support::Edge(Wheel::A),
        2.0,
        steps,
    );
    let rigid_floor = plant_theta(&model, PlantKind::RapierRigid, floor, 2.0, steps);
    let (h, f) = (
        worst(&reference, &rigid_hinge),
        worst(&reference, &rigid_floor),
    );
    eprintln!(
        "edge fall to 30 deg: rapier-rigid hinge {h:.2e} deg, rapier-rigid floor {f:.2e} deg \
         from the pendulum"
    );
    assert!(h < 0.1, "rapier-rigid hinge {h} deg");
    assert!(f < 0.05, "rapier-rigid floor {f} deg");
    // The exact plant's own contacts on the floor, to the floor's bound.
    let exact_floor = plant_theta(&model, PlantKind::Exact, floor, 2.0, steps);
    let f = worst(&reference, &exact_floor);
    eprintln!("edge fall to 30 deg: exact floor {f:.2e} deg from the pendulum");
    assert!(f < 0.05, "exact floor {f} deg");
}

#[test]
fn a_hinged_cube_falls_when_a_face_reaches_the_floor() {
    let text = "(\n  plant: Exact,\n  duration: 3.0,\n  support: Edge(A),\n  initial: (pose: Edge(A, 1.0)),\n  controller: OpenLoop(volts: (0.0, 0.0, 0.0)),\n)";
    let scene = scene::parse(text, "hinged").unwrap();
    let mut rig = rig::build(&scene, &RigRequest::default()).unwrap();
    let out = sim::run(&mut rig, &mut []).unwrap();
    let sim::Ending::Fell { t } = out.ending else {
        panic!("no fall: {:?}", out.ending)
    };
    let theta = frames::to_deg(support::edge_angle(
        scene.truth(),
        Wheel::A,
        &out.final_state.q,
    ));
    eprintln!("hinged fall at t = {t:.3} s, theta {theta:.3} deg");
    assert!((theta.abs() - 45.0).abs() < 1.0, "theta {theta}");
}

/// Every feedback controller catches the cube 3 deg off its edge and holds it, on the floor
/// (Rapier and exact) and on a hinge (exact).
#[test]
fn every_controller_holds_the_edge_on_the_floor_and_on_a_hinge() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/edge-balance.ron");
    let text = std::fs::read_to_string(path).unwrap();
    let hinged = text.replace("plant: Rapier", "plant: Exact").replace(
        "support: Floor(friction: 0.8, restitution: 0.0)",
        "support: Edge(A)",
    );
    let exact_floor = text.replace("plant: Rapier", "plant: Exact");
    for (name, body) in [
        ("floor", text.clone()),
        ("hinge", hinged),
        ("floor, exact", exact_floor),
    ] {
        let scene = scene::parse(&body, name).unwrap();
        for kind in cubli::control::ControllerKind::FEEDBACK {
            let mut rig = rig::build(
                &scene,
                &RigRequest {
                    controller: Some(scene.controller_spec(Some(kind))),
                    ..RigRequest::default()
                },
            )
            .unwrap();
            let mut traj = Trajectory::default();
            let out = sim::run(&mut rig, &mut [&mut traj]).unwrap();
            assert_eq!(out.ending, sim::Ending::Completed, "{name} {}", kind.name());
            let theta = |s: &CubeState| {
                frames::to_deg(support::edge_angle(scene.truth(), Wheel::A, &s.q)).abs()
            };
            let last = theta(&out.final_state);
            let settled = traj
                .records
                .iter()
                .filter(|r| r.state.t > 2.0)
                .map(|r| theta(&r.state))
                .fold(0.0, f64::max);
            eprintln!(
                "edge on the {name}, {}: final {last:.4} deg, largest after 2 s {settled:.4} deg",
                kind.name()
            );
            assert!(
                settled < 0.1,
                "{name} {}: {settled} deg after 2 s",
                kind.name()
            );
        }
    }
}

/// The corner's disturbances act on the edge too: a push off the edge balance is caught.
#[test]
fn a_push_off_the_edge_is_caught() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/edge-balance.ron");
    let text = std::fs::read_to_string(path).unwrap().replace(
        "    controller: FuzzyPid(),",
        "    controller: FuzzyPid(),\n    disturbances: [Push(start: 1.0, duration: 0.1, force: (0.0, 3.0, 0.0))],",
    );
    let scene = scene::parse(&text, "pushed edge").unwrap();
    let mut rig = rig::build(&scene, &RigRequest::default()).unwrap();
    let mut traj = Trajectory::default();
    let out = sim::run(&mut rig, &mut [&mut traj]).unwrap();
    assert_eq!(out.ending, sim::Ending::Completed);
    let theta = |s: &CubeState| frames::to_deg(support::edge_angle(scene.truth(), Wheel::A, &s.q));
    let before = traj
        .records
        .iter()
        .filter(|r| (0.9..1.0).contains(&r.state.t));
    let quiet = before.map(|r| theta(&r.state).abs()).fold(0.0, f64::max);
    let peak = traj
        .records
        .iter()
        .filter(|r| r.state.t > 1.0)
        .map(|r| theta(&r.state).abs())
        .fold(0.0, f64::max);
    let last = theta(&out.final_state).abs();
    eprintln!(
        "pushed edge: {quiet:.3} deg before, {peak:.3} deg at most, {last:.4} deg at the end"
    );
    assert!(peak > quiet + 0.5, "the push did not move the cube");
    assert!(last < 0.1, "not caught: {last} deg");
}

/// The backstepping law in one dimension catches the shipped edge start (3 deg off) and holds
/// the edge, its wheel brought to rest, on the floor and on the hinge.
#[test]
fn the_nonlinear_law_balances_the_edge() {
    let path = format!("{}/scenes/edge-balance.ron", env!("CARGO_MANIFEST_DIR"));
    let scene = scene::load(std::path::Path::new(&path)).unwrap();
    let spec = scene.controller_spec(Some(cubli::control::ControllerKind::Nonlinear));
    for plant in [PlantKind::Rapier, PlantKind::RapierRigid, PlantKind::Exact] {
        let request = RigRequest {
            plant: Some(plant),
            controller: Some(spec.clone()),
            ..RigRequest::default()
        };
        let mut rig = rig::build(&scene, &request).unwrap();
        let out = sim::run(&mut rig, &mut []).unwrap();
        assert_eq!(out.ending, sim::Ending::Completed, "{}", plant.name());
        let theta = frames::to_deg(support::edge_angle(
            scene.truth(),
            Wheel::A,
            &out.final_state.q,
        ));
        assert!(
            theta.abs() < 0.05,
            "{}: {theta} deg off the edge",
            plant.name()
        );
        let wheel = out.final_state.wheel_speed.x;
        assert!(
            wheel.abs() < 0.5,
            "{}: wheel A at {wheel} rad/s",
            plant.name()
        );
    }
}
