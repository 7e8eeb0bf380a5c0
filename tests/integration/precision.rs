//! The control crate in f32 against f64 inside the simulator (scene field `precision`): the
//! same scenes under each controller, how far the attitudes part, settling, final tilt and the
//! largest push survived (`cargo test --release -- --nocapture precision` prints the table the
//! README quotes).

use cubli::control::ControllerKind;
use cubli::experiment::compare;
use cubli::experiment::rig::{self, RigRequest};
use cubli::model::frames;
use cubli::plant::PlantKind;
use cubli::scene::Scene;

use super::common::shipped_for;
use cubli::sim::{self, Ending, Trajectory, horizontal_push};

/// A shipped scene as it is, in f64 or f32.
fn shipped(name: &str, f32: bool) -> Scene {
    shipped_for(name, f32, None)
}

/// The states of a run of `scene` under `kind`, with an extra push (N, at 1 s, 0.1 s, world x)
/// when given, and how it ended.
fn run(
    scene: &Scene,
    kind: ControllerKind,
    push: Option<f64>,
) -> (Vec<cubli::model::CubeState>, Ending) {
    let request = RigRequest {
        controller: Some(scene.controller_spec(Some(kind))),
        extra_disturbances: push
            .map(|f| horizontal_push(1.0, f, 0.1, 0.0))
            .into_iter()
            .collect(),
        ..RigRequest::default()
    };
    let mut rig = rig::build(scene, &request).unwrap();
    let mut traj = Trajectory::default();
    let out = sim::run(&mut rig, &mut [&mut traj]).unwrap();
    (traj.records.iter().map(|r| r.state).collect(), out.ending)
}

/// The largest push (N) survived, by bisection to 0.05 N between 0 and 60 N.
fn push_limit(scene: &Scene, kind: ControllerKind) -> f64 {
    let survives = |f| run(scene, kind, Some(f)).1 == Ending::Completed;
    let (mut lo, mut hi) = (0.0, 60.0);
    if survives(hi) {
        return hi;
    }
    while hi - lo > 0.05 {
        let mid = 0.5 * (lo + hi);
        if survives(mid) { lo = mid } else { hi = mid }
    }
    lo
}

#[test]
fn f32_control_follows_f64_on_the_shipped_scenes() {
    println!(
        "| scene | controller | largest attitude difference, deg | settling f64 / f32, s | final tilt f64 / f32, deg | push limit f64 / f32, N |"
    );
    println!("|---|---|---:|---:|---:|---:|");
    for name in [
        "paper-balance",
        "push-recovery",
        "sensing-multi-accel",
        "edge-balance",
    ] {
        let (s64, s32) = (shipped(name, false), shipped(name, true));
        for kind in ControllerKind::FEEDBACK {
            let (a, end_a) = run(&s64, kind, None);
            let (b, end_b) = run(&s32, kind, None);
            assert_eq!(end_a, end_b, "{name} {}", kind.name());
            let apart = a
                .iter()
                .zip(&b)
                .map(|(x, y)| frames::to_deg(x.q.angle_to(&y.q)))
                .fold(0.0, f64::max);
            let e64 = compare::evaluate(&s64, PlantKind::Rapier, &s64.controller_spec(Some(kind)))
                .unwrap();
            let e32 = compare::evaluate(&s32, PlantKind::Rapier, &s32.controller_spec(Some(kind)))
                .unwrap();
            let settle =
                |e: &compare::Evaluation| match (e.metrics.fell_at, e.metrics.settling_all()) {
                    (Some(t), _) => format!("fell at {t:.3}"),
                    (None, Some(s)) => format!("{s:.3}"),
                    (None, None) => "-".into(),
                };
            let limits = if name == "paper-balance" {
                // Balanced by 1 s; pushed there, with two seconds to recover.
                let l64 = shipped_for(name, false, Some(3.0));
                let l32 = shipped_for(name, true, Some(3.0));
                let (a, b) = (push_limit(&l64, kind), push_limit(&l32, kind));
                // Equal to the bisection's resolution, 0.05 N.
                assert!(
                    (a - b).abs() <= 0.05,
                    "{}: push limits {a} and {b} N",
                    kind.name()
                );
                format!("{a:.2} / {b:.2}")
            } else {
                "".into()
            };
            println!(
                "| {name} | {} | {apart:.2e} | {} / {} | {:.5} / {:.5} | {limits} |",
                kind.name(),
                settle(&e64),
                settle(&e32),
                e64.metrics.final_tilt_deg,
                e32.metrics.final_tilt_deg,
            );
            // f32 rounds each input by 6e-8 of its size: a balancing loop that damps errors
            // keeps the two runs within a small fraction of a degree.
            assert!(apart < 0.05, "{name} {}: {apart} deg apart", kind.name());
        }
    }
}

/// The jump-up in f32: the supervisor and its catching laws all from the control crate.
#[test]
fn the_jump_up_in_f32_reaches_the_corner_as_in_f64() {
    let run = |f32: bool| {
        let scene = shipped("jump-up", f32);
        let mut rig = rig::build(&scene, &RigRequest::default()).unwrap();
        let mut summary = cubli::record::Summary::default();
        let mut traj = Trajectory::default();
        sim::run(&mut rig, &mut [&mut summary, &mut traj]).unwrap();
        let states: Vec<_> = traj.records.iter().map(|r| r.state).collect();
        (summary, states)
    };
    let ((a, sa), (b, sb)) = (run(false), run(true));
    let names = |s: &cubli::record::Summary| s.phases.iter().map(|p| p.1).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    let apart = sa
        .iter()
        .zip(&sb)
        .map(|(x, y)| frames::to_deg(x.q.angle_to(&y.q)))
        .fold(0.0, f64::max);
    let tilt = |s: &[cubli::model::CubeState]| frames::to_deg(s.last().unwrap().tilt());
    let stages = |s: &cubli::record::Summary| {
        s.phases
            .iter()
            .map(|p| format!("{:.3}", p.0))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "| jump-up | jump-up (lqr catching) | {apart:.2e} | stages at {} / {} s | {:.5} / {:.5} | |",
        stages(&a),
        stages(&b),
        tilt(&sa),
        tilt(&sb)
    );
    for (p, q) in a.phases.iter().zip(&b.phases) {
        assert!((p.0 - q.0).abs() <= 2e-3, "{}: {} and {} s", p.1, p.0, q.0);
    }
    assert!((tilt(&sa) - tilt(&sb)).abs() < 0.05, "final tilts");
}
