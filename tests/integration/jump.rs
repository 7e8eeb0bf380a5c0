//! The jump-up: the shipped sequence ends on the corner; each stage needs at least the wheel
//! speed its energy bound says, and the shipped speeds leave a margin.

use cubli::control::ControllerSpec;
use cubli::control::jump::{self, JumpSettings};
use cubli::experiment::rig::{self, RigRequest};
use cubli::model::{Wheel, frames};
use cubli::plant::PlantKind;
use cubli::record::Summary;
use cubli::scene::{self, Scene};
use cubli::sim;

fn shipped() -> Scene {
    scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/jump-up.ron"
    )))
    .unwrap()
}

fn settings(scene: &Scene) -> JumpSettings {
    match &scene.spec().controller {
        ControllerSpec::JumpUp(j) => *j,
        other => panic!("the jump-up scene runs {other:?}"),
    }
}

/// Runs `scene` for `duration` s with the jump settings changed by `f`; returns the summary.
fn run(scene: &Scene, duration: f64, f: impl Fn(&mut JumpSettings)) -> Summary {
    let mut j = settings(scene);
    f(&mut j);
    let scene = scene.with_duration(duration).unwrap();
    let mut rig = rig::build(
        &scene,
        &RigRequest {
            controller: Some(ControllerSpec::JumpUp(j)),
            ..RigRequest::default()
        },
    )
    .unwrap();
    let mut summary = Summary::default();
    sim::run(&mut rig, &mut [&mut summary]).unwrap();
    summary
}

fn reached(s: &Summary, stage: &str) -> Option<f64> {
    s.phases.iter().find(|p| p.1.name() == stage).map(|p| p.0)
}

#[test]
fn the_shipped_jump_up_ends_balanced_on_the_corner() {
    let scene = shipped();
    let s = run(&scene, scene.spec().duration, |_| {});
    let names: Vec<_> = s.phases.iter().map(|p| p.1.name()).collect();
    assert_eq!(
        names,
        [
            "spin-up for the edge",
            "brake: rising to the edge",
            "balancing on the edge",
            "spin-up for the corner",
            "brake: rising to the corner",
            "balancing on the corner",
        ]
    );
    let last = s.last.unwrap();
    let tilt = frames::to_deg(last.tilt());
    eprintln!("jump-up: stages {:?}, final tilt {tilt:.3} deg", s.phases);
    assert!(tilt < 1.0, "final tilt {tilt} deg");
    assert!(
        last.omega.norm() < 0.05,
        "still turning at {} rad/s",
        last.omega.norm()
    );
}

/// The one-body gyrostat (rapier-rigid) runs the jump-up as the multibody plant does: every
/// stage at the same millisecond, give or take one, the same ending; and both account for the
/// brakes' work (the multibody's brake, a joint motor, read off the rotors' momentum), so that
/// the energy balance is an integration check on both. The exact plant on the floor, whose
/// contacts are rigid where Rapier's are soft, rises onto the edge and the corner a few
/// milliseconds later (2 and 5 ms when first measured; held to 6) and ends as they do.
#[test]
fn the_gyrostat_and_the_exact_plant_jump_up_as_the_multibody_does() {
    let scene = shipped();
    let on = |plant| {
        let mut summary = Summary::default();
        crate::common::run_on(&scene, plant, &mut [&mut summary]);
        summary
    };
    let multibody = on(PlantKind::Rapier);
    let tilt = |s: &Summary| frames::to_deg(s.last.unwrap().tilt());
    for (plant, within) in [(PlantKind::RapierRigid, 1.5e-3), (PlantKind::Exact, 6e-3)] {
        let other = on(plant);
        assert_eq!(multibody.phases.len(), other.phases.len());
        let mut worst = 0.0f64;
        for (a, b) in multibody.phases.iter().zip(&other.phases) {
            assert_eq!(a.1.name(), b.1.name());
            worst = worst.max((a.0 - b.0).abs());
        }
        let name = plant.name();
        eprintln!(
            "jump-up, multibody against {name}: stages within {:.1} ms; final tilt {:.4} and \
             {:.4} deg; max |E - E0 - W| {:.3e} and {:.3e} J",
            worst * 1e3,
            tilt(&multibody),
            tilt(&other),
            multibody.max_energy_residual,
            other.max_energy_residual
        );
        assert!(worst <= within, "{name}: stages {worst} s apart");
        assert!((tilt(&multibody) - tilt(&other)).abs() < 0.05, "{name}");
        assert!(
            other.max_energy_residual < 0.1,
            "{name}: energy off its balance"
        );
    }
    assert!(
        multibody.max_energy_residual < 0.1,
        "the multibody's energy off its balance"
    );
}

/// Bisects the least speed in [lo, hi] (rad/s) for which `ok` holds, to 0.5 rad/s.
fn least(mut lo: f64, mut hi: f64, ok: impl Fn(f64) -> bool) -> f64 {
    assert!(
        ok(hi) && !ok(lo),
        "the bracket [{lo}, {hi}] does not hold the threshold"
    );
    while hi - lo > 0.5 {
        let mid = 0.5 * (lo + hi);
        if ok(mid) { hi = mid } else { lo = mid }
    }
    hi
}

#[test]
fn each_stage_needs_at_least_its_energy_bound_and_the_shipped_speeds_clear_it() {
    let scene = shipped();
    let j = settings(&scene);
    let (edge_bound, corner_bound) = jump::energy_bounds(scene.truth(), Wheel::A);
    // Stage 1: the edge is reached and held a moment later.
    let edge_ok = |speed: f64| {
        let s = run(&scene, 1.5, |j| j.edge_speed = speed);
        reached(&s, "balancing on the edge").is_some()
            && (frames::to_deg(s.last.unwrap().tilt()) - 35.26).abs() < 2.0
    };
    let edge_need = least(0.8 * edge_bound, j.edge_speed, edge_ok);
    // Stage 2: the corner is reached and held.
    let corner_ok = |speed: f64| {
        let s = run(&scene, 3.5, |j| j.corner_speed = speed);
        reached(&s, "balancing on the corner").is_some()
            && frames::to_deg(s.last.unwrap().tilt()) < 2.0
    };
    let corner_need = least(0.8 * corner_bound, j.corner_speed, corner_ok);
    eprintln!(
        "jump-up: edge stage needs {edge_need:.1} rad/s (energy bound {edge_bound:.1}, shipped \
         {:.0}, margin {:.0} %); corner stage needs {corner_need:.1} rad/s per wheel (bound \
         {corner_bound:.1}, shipped {:.0}, margin {:.0} %)",
        j.edge_speed,
        100.0 * (j.edge_speed / edge_need - 1.0),
        j.corner_speed,
        100.0 * (j.corner_speed / corner_need - 1.0),
    );
    assert!(
        edge_need >= edge_bound,
        "stage 1 rose on less than its energy"
    );
    assert!(
        corner_need >= corner_bound,
        "stage 2 rose on less than its energy"
    );
    assert!(j.edge_speed > 1.1 * edge_need && j.corner_speed > 1.1 * corner_need);
}

/// `learn-jump`'s learning: on 10 A cubes whose rotors or mass differ from the supervisor's
/// model (Iw -20 %, m -15 %, -30 %, +15 %), where the scene's fixed speeds fail, the jump-up
/// succeeds within 4 trials.
#[test]
fn the_jump_up_learns_its_speeds_on_mismatched_cubes() {
    use cubli::experiment::learn_jump;
    let path = format!("{}/scenes/jump-up-10a.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    for mismatch in ["iw: 0.00124", "m: 1.19", "m: 0.98", "m: 1.61"] {
        let mismatched = text.replacen(
            "    controller: JumpUp(",
            &format!("    true_params: ({mismatch}),\n    controller: JumpUp("),
            1,
        );
        let scene = cubli::scene::parse(&mismatched, &path).unwrap();
        let (trials, learnt) =
            learn_jump::learn(&scene, Some(PlantKind::RapierRigid), 4, None, |_| {}).unwrap();
        let speeds: Vec<_> = trials
            .iter()
            .map(|t| (t.edge_speed, t.corner_speed))
            .collect();
        eprintln!(
            "learn-jump, {mismatch}: {} trials, speeds {speeds:?}",
            trials.len()
        );
        assert!(
            !trials[0].success,
            "{mismatch}: the fixed speeds jump up already"
        );
        assert!(trials.last().unwrap().success, "{mismatch}: {speeds:?}");
        let cubli::control::ControllerSpec::JumpUp(j) = learnt.spec().controller else {
            panic!("a jump-up")
        };
        assert_eq!((j.edge_speed, j.corner_speed), speeds[speeds.len() - 1]);
    }
}

/// `scenes/jump-up-10a.ron` without the lines that hold any of `settings`.
fn jump_10a_without(settings: &[&str]) -> String {
    let path = format!("{}/scenes/jump-up-10a.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let cut = text
        .lines()
        .filter(|l| !settings.iter().any(|s| l.contains(s)))
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(cut, text, "{settings:?}");
    cut
}

/// Whether the 10 A jump-up of `text` jumps up with this edge speed, brake torque and floor
/// friction.
fn jumps_10a(text: &str, edge: f64, brake: f64, friction: f64) -> bool {
    use cubli::experiment::sweep::{AxisValue, with_fields};
    let path = format!("{}/scenes/jump-up-10a.ron", env!("CARGO_MANIFEST_DIR"));
    let scene = cubli::scene::parse(text, &path).unwrap();
    let scene = with_fields(
        &scene,
        &[
            ("controller.edge_speed", AxisValue::Number(edge)),
            ("actuator.brake.torque", AxisValue::Number(brake)),
            ("support.Floor.friction", AxisValue::Number(friction)),
        ],
        None,
    )
    .unwrap();
    cubli::experiment::run_scene(&scene, &Default::default())
        .unwrap()
        .verdict
        .success
}

/// The edge brake let go on energy: through 10 A, edge speeds 10 and 15 % over the scene's
/// jump up whatever the brake's torque within +-20 %, where braking the rotor to a stop passes
/// the edge and falls (cells of `scenes/sweeps/jump-up-robust.ron` on friction 1.0), each in
/// one attempt (no retry).
#[test]
fn the_edge_brake_let_go_on_energy_takes_faster_wheels() {
    let released = jump_10a_without(&["retries"]);
    let held = jump_10a_without(&["retries", "release_margin"]);
    for (edge, brake) in [(126.5, 4.0), (126.5, 6.0), (132.25, 4.0), (132.25, 6.0)] {
        assert!(
            jumps_10a(&released, edge, brake, 1.0),
            "{edge} rad/s, {brake} N m: released"
        );
        assert!(
            !jumps_10a(&held, edge, brake, 1.0),
            "{edge} rad/s, {brake} N m: held to a stop"
        );
    }
}

/// A first stage that falls back short of the edge is jumped again with its speed learnt:
/// edge speeds 15 and 10 % under the scene's jump up through 10 A on floors of friction 0.5
/// and 1.0 (cells of `scenes/sweeps/jump-up-robust.ron`), where one attempt does not reach
/// the edge.
#[test]
fn a_jump_that_falls_back_is_taken_again_faster() {
    let path = format!("{}/scenes/jump-up-10a.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let once = jump_10a_without(&["retries"]);
    for (edge, brake, friction) in [(97.75, 5.0, 1.0), (103.5, 4.0, 0.5), (97.75, 6.0, 0.5)] {
        assert!(
            jumps_10a(&text, edge, brake, friction),
            "{edge} rad/s, {brake} N m, friction {friction}: with retries"
        );
        assert!(
            !jumps_10a(&once, edge, brake, friction),
            "{edge} rad/s, {brake} N m, friction {friction}: once"
        );
    }
}
