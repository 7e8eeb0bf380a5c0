//! Disturbances measured against the physics: pushes and blows in every plant, energy
//! accounting, sensor delays and seeds, motor faults, the allocation at its limits, and runs
//! without disturbances unchanged.

use std::path::Path;

use cubli::control::allocation;
use cubli::experiment::{RunRequest, run_scene};
use cubli::model::motor::{Motors, Wiring};
use cubli::model::{Model, Params};
use cubli::plant::{Impulse, PlantInput, PlantKind, Wrench};
use cubli::scene::{self, Scene};
use cubli::sim::{self, Trajectory};
use nalgebra::Vector3;

use crate::common::*;

fn scene_text(body: &str) -> Scene {
    scene::parse(body, "test scene").unwrap()
}

fn balance_with(extra: &str) -> Scene {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper-balance.ron"),
    )
    .unwrap();
    let at = base.rfind(')').unwrap();
    scene_text(&format!("{}{extra}\n)", &base[..at]))
}

fn trajectory(scene: &Scene, plant: PlantKind) -> Trajectory {
    let mut t = Trajectory::default();
    crate::common::run_on(scene, plant, &mut [&mut t]);
    t
}

fn states(t: &Trajectory) -> Vec<cubli::model::CubeState> {
    t.states().copied().collect()
}

#[test]
fn the_same_push_acts_alike_in_every_plant() {
    // A passive cube near upright, pushed sideways at its top and twisted about its diagonal,
    // over 0.2 s: the tilt stays below the 9 deg within which the paper's model holds.
    let scene = scene_text(
        "(\n  duration: 0.2,\n  initial: (attitude_deg: (0.5, -0.5, 0.0)),\n  disturbances: [\n    Push(start: 0.05, duration: 0.1, force: (1.0, 0.5, 0.0), at: Top),\n    Torque(start: 0.1, duration: 0.05, torque: (0.0, 0.0, 0.05), frame: Body),\n  ],\n)",
    );
    let exact = states(&trajectory(&scene, PlantKind::Exact));
    let rapier = states(&trajectory(&scene, PlantKind::Rapier));
    let paper = states(&trajectory(&scene, PlantKind::Paper));
    let undisturbed = states(&trajectory(
        &scene_text("(\n  duration: 0.2,\n  initial: (attitude_deg: (0.5, -0.5, 0.0)),\n)"),
        PlantKind::Exact,
    ));
    let moved = max_attitude_difference_deg(&exact, &undisturbed);
    let rapier_diff = max_attitude_difference_deg(&exact, &rapier);
    let paper_diff = max_attitude_difference_deg(&exact, &paper);
    eprintln!(
        "push: moves the cube {moved:.3} deg; rapier vs exact {rapier_diff:.5} deg, paper vs \
         exact {paper_diff:.4} deg"
    );
    let tilt = exact
        .iter()
        .map(|s| s.tilt().to_degrees())
        .fold(0.0, f64::max);
    eprintln!("largest tilt {tilt:.3} deg");
    assert!(
        moved > 1.0 && tilt < 9.0,
        "moved {moved} deg, tilt {tilt} deg"
    );
    assert!(rapier_diff < 0.1, "rapier vs exact {rapier_diff} deg");
    assert!(paper_diff < 0.02 * moved, "paper vs exact {paper_diff} deg");
}

/// Total angular momentum about the pivot, world frame.
fn momentum(model: &Model, s: &cubli::model::CubeState) -> Vector3<f64> {
    s.q * s.angular_momentum_body(model)
}

#[test]
fn a_blow_changes_the_angular_momentum_about_the_pivot_by_p_cross_j() {
    // Without gravity every other torque is internal, so the momentum changes by the blow only.
    let model = Model::new(Params {
        g: 0.0,
        ..Params::default()
    })
    .unwrap();
    let init = initial([4.0, -3.0, 20.0], [0.3, -0.2, 0.5], [40.0, -20.0, 10.0]);
    let point = model.vertices_body()[7];
    let blow = Impulse {
        linear: Vector3::new(0.2, -0.1, 0.05),
        point,
    };
    for (kind, tolerance) in [(PlantKind::Exact, 1e-12), (PlantKind::Rapier, 2e-2)] {
        let mut plant = build(kind, &config(&model, init, 1e-3, 4));
        let before = momentum(&model, &plant.state());
        let expected = (init.q * point).cross(&blow.linear);
        let mut input = PlantInput::volts(&model, &Vector3::new(3.0, -2.0, 1.0));
        input.impulse = Some(blow);
        plant.step(&input);
        let change = momentum(&model, &plant.state()) - before;
        let error = (change - expected).norm() / expected.norm();
        eprintln!(
            "{}: blow momentum error {error:.3e} (relative)",
            kind.name()
        );
        assert!(error < tolerance, "{}: {error}", kind.name());
    }
}

#[test]
fn energy_balances_with_motor_and_external_work_under_pushes() {
    let scene = balance_with(
        "    disturbances: [\n      Push(start: 0.2, duration: 0.1, force: (6.0, -3.0, 1.0), at: Vertex(5)),\n      Impulse(start: 0.5, impulse: (0.3, 0.2, 0.0), at: FaceCentre(2)),\n      Torque(start: 0.6, duration: 0.2, torque: (0.0, 0.2, 0.3), frame: Body),\n    ],",
    )
    .with_duration(1.2)
    .unwrap();
    let report = run_scene(
        &scene,
        &RunRequest {
            plant: Some(PlantKind::Exact),
            ..RunRequest::default()
        },
    )
    .unwrap();
    let residual = report.summary.max_energy_residual;
    eprintln!("exact plant under pushes: max |E - E0 - W_motor - W_ext| {residual:.3e} J");
    assert!(residual < 1e-9, "{residual}");
    assert_eq!(report.disturbances.len(), 3);
}

#[test]
fn a_sensor_delay_shifts_the_measured_series_by_exactly_its_steps() {
    let scene = balance_with(
        "    sensor: (attitude: (delay_steps: 3), body_rates: (delay_steps: 3), wheel_speeds: (delay_steps: 3)),",
    )
    .with_duration(0.3)
    .unwrap();
    let t = trajectory(&scene, PlantKind::Exact);
    let r = &t.records;
    for k in 0..r.len() {
        let truth = &r[k.saturating_sub(3)].state;
        let seen = &r[k].measured;
        assert_eq!(seen.omega, truth.omega, "step {k}");
        assert_eq!(seen.wheel_speed, truth.wheel_speed, "step {k}");
        assert!(seen.q.angle_to(&truth.q) < 1e-12, "step {k}");
    }
}

#[test]
fn seeded_noise_repeats_bit_for_bit_and_differs_between_seeds() {
    let noisy = |seed: u64| {
        let scene = balance_with(&format!(
            "    seed: {seed},\n    sensor: (attitude: (noise: 0.1, bias_walk: 0.01), body_rates: (noise: 0.003, dropout: 0.05), wheel_speeds: (counts_per_rev: 2048, noise: 0.1)),"
        ))
        .with_duration(0.3)
        .unwrap();
        trajectory(&scene, PlantKind::Exact)
            .records
            .iter()
            .map(|r| (r.measured.to_array(), r.state.to_array()))
            .collect::<Vec<_>>()
    };
    let a = noisy(1);
    assert_eq!(a, noisy(1));
    assert_ne!(a, noisy(2));
    assert!(a.iter().any(|(m, s)| m != s), "the noise must show");
}

#[test]
fn an_open_motor_carries_no_current() {
    let scene =
        scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/motor-failure.ron"))
            .unwrap()
            .with_duration(2.0)
            .unwrap();
    let t = trajectory(&scene, PlantKind::Rapier);
    let after: Vec<_> = t
        .records
        .iter()
        .filter(|r| r.state.t >= 1.0 - 1e-9)
        .collect();
    assert!(after.len() > 100);
    assert!(
        after
            .iter()
            .all(|r| r.motor.current.x == 0.0 && r.motor.torque.x == 0.0)
    );
    let before: Vec<_> = t
        .records
        .iter()
        .filter(|r| r.state.t < 1.0 - 1e-9)
        .collect();
    assert!(before.iter().any(|r| r.motor.current.x != 0.0));
}

#[test]
fn a_shorted_wheel_decays_with_the_motor_time_constant() {
    // A cube so heavy that it barely turns: the shorted wheel is a free rotor braked by its own
    // back-EMF, Omega = Omega0 exp(-t / tau), tau = Iw Rm / (Kt Kb).
    let p = Params {
        ix: 1e3,
        iy: 1e3,
        iz: 1e3,
        g: 0.0,
        ..Params::default()
    };
    let model = Model::new(p).unwrap();
    let tau = p.iw * p.rm / (p.kt * p.kb);
    let dt = 1e-3;
    let init = initial([0.0; 3], [0.0; 3], [100.0, 0.0, 0.0]);
    let mut motors = Motors::healthy(&p);
    motors.wiring[0] = Wiring::Short;
    let mut exact = build(PlantKind::Exact, &config(&model, init, dt, 4));
    let steps = (tau / dt).round() as usize;
    for _ in 0..steps {
        let input = PlantInput {
            volts: Vector3::new(12.0, 0.0, 0.0),
            motors,
            wrench: Wrench::default(),
            impulse: None,
            gravity: Vector3::zeros(),
            brake: [0.0; 3],
        };
        exact.step(&input);
    }
    let t = steps as f64 * dt;
    let expected = 100.0 * (-t / tau).exp();
    let got = exact.state().wheel_speed.x;
    eprintln!(
        "shorted wheel after {t:.3} s: {got:.5} rad/s, expected {expected:.5} (tau {tau:.4} s)"
    );
    assert!(
        (got - expected).abs() / expected < 1e-4,
        "{got} vs {expected}"
    );
    // And the engine against the exact model for the real cube, spinning and shorted.
    let init = initial([2.0, -1.0, 0.0], [0.0; 3], [150.0, -50.0, 30.0]);
    let scene_model = Model::default();
    let c = config(&scene_model, init, dt, 4);
    let mut plants = [build(PlantKind::Exact, &c), build(PlantKind::Rapier, &c)];
    let mut short = Motors::healthy(&scene_model.params);
    short.wiring = [Wiring::Short; 3];
    for _ in 0..300 {
        for p in plants.iter_mut() {
            let mut input = PlantInput::volts(&scene_model, &Vector3::zeros());
            input.motors = short;
            p.step(&input);
        }
    }
    let diff = (plants[0].state().wheel_speed - plants[1].state().wheel_speed).amax();
    eprintln!("shorted wheels, rapier vs exact after 0.3 s: {diff:.3e} rad/s");
    assert!(diff < 0.05, "{diff}");
}

#[test]
fn the_allocation_keeps_the_direction_beyond_the_no_load_speed() {
    let model = Model::default();
    let p = &model.params;
    // Wheel A at 1000 rad/s: its back-EMF (25.1 V) exceeds the 24 V supply, so it can only
    // brake.
    let w = Vector3::new(1000.0, 0.0, 0.0);
    let felt = |v: &Vector3<f64>| {
        let motors = Motors::healthy(p);
        -(model.a * motors.drive(&motors.apply(v), &w).torque)
    };
    // A torque that asks A to brake a little: feasible only by braking harder, keeping the
    // direction.
    let brake = -(model.a * Vector3::new(-0.01, 0.02, -0.015));
    let v = allocation::volts_for_body_torque(&model, &brake, &w);
    let got = felt(&v);
    let cos = got.dot(&brake) / (got.norm() * brake.norm());
    eprintln!(
        "braking beyond no-load speed: cos {cos:.12}, |felt| / |asked| {:.3}",
        got.norm() / brake.norm()
    );
    assert!(cos > 1.0 - 1e-9, "direction lost: cos {cos}");
    // A torque that asks A to drive cannot be had from A; the others still deliver theirs,
    // so the cube is not pushed against the command.
    let drive = -(model.a * Vector3::new(0.002, 0.03, -0.03));
    let got = felt(&allocation::volts_for_body_torque(&model, &drive, &w));
    assert!(
        got.dot(&drive) > 0.0,
        "torque opposite to the command: {got:?}"
    );
}

#[test]
fn two_wheels_realise_the_tilt_torque_when_one_has_failed() {
    let model = Model::default();
    let asked = Vector3::new(0.05, -0.03, 0.02);
    for failed in 0..3 {
        let tau = allocation::rotor_torques_without(&model, &asked, failed);
        assert_eq!(tau[failed], 0.0);
        let felt = -(model.a * tau);
        assert!((felt.x - asked.x).abs() < 1e-15 && (felt.y - asked.y).abs() < 1e-15);
    }
    // And the told controller keeps the cube up on two wheels where the untold one falls.
    for (name, falls) in [("motor-failure", true), ("motor-failure-told", false)] {
        let scene =
            scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.ron")))
                .unwrap();
        let report = run_scene(&scene, &RunRequest::default()).unwrap();
        let fell = matches!(
            report.summary.outcome.unwrap().ending,
            sim::Ending::Fell { .. }
        );
        assert_eq!(fell, falls, "{name}");
    }
}

#[test]
fn a_run_without_disturbances_is_unchanged_by_inactive_ones() {
    // A zero push, a perfect sensor written out, a fault on a wheel that stays healthy for the
    // run: the machinery runs and must change nothing.
    let plain = balance_with("").with_duration(0.5).unwrap();
    let idle = balance_with(
        "    seed: 9,\n    sensor: (attitude: (delay_steps: 0)),\n    disturbances: [\n      Push(start: 0.1, duration: 0.2, force: (0.0, 0.0, 0.0)),\n      Motor(wheel: B, start: 0.2, fault: Derate(1.0)),\n    ],",
    )
    .with_duration(0.5)
    .unwrap();
    for plant in PlantKind::ALL {
        let a = trajectory(&plain, plant);
        let b = trajectory(&idle, plant);
        assert_eq!(a.records.len(), b.records.len());
        for (x, y) in a.records.iter().zip(&b.records) {
            assert_eq!(x.state, y.state, "{}", plant.name());
            assert_eq!(x.motor, y.motor, "{}", plant.name());
        }
    }
}

#[test]
fn push_from_the_command_line_equals_the_same_push_in_a_scene() {
    let dir = scratch("push-cli");
    let a = dir.join("cli.csv");
    let b = dir.join("scene.csv");
    let o = cubli(&[
        "run",
        "scenes/paper-balance.ron",
        "--plant",
        "exact",
        "--duration",
        "1.5",
        "--no-rerun",
        "--push",
        "1.0,6,0.1,30",
        "--csv",
        a.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (s30, c30) = 30f64.to_radians().sin_cos();
    let body = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper-balance.ron"),
    )
    .unwrap();
    let at = body.rfind(')').unwrap();
    let scene = write_scene(
        &dir,
        "pushed.ron",
        &format!(
            "{}    disturbances: [Push(start: 1.0, duration: 0.1, force: ({}, {}, 0.0), frame: World, at: Top)],\n)",
            &body[..at],
            6.0 * c30,
            6.0 * s30
        ),
    );
    let o = cubli(&[
        "run",
        &scene,
        "--plant",
        "exact",
        "--duration",
        "1.5",
        "--no-rerun",
        "--csv",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // The push acts on the steps that start in [1.0, 1.1): 100 rows with an external torque.
    let rows = std::fs::read_to_string(&a).unwrap();
    let pushed = rows
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(30).unwrap().parse::<f64>().unwrap() != 0.0)
        .count();
    assert_eq!(pushed, 100);
}

#[test]
fn json_summary_is_one_object_with_the_recovery_of_each_push() {
    let o = cubli(&[
        "run",
        "scenes/push-recovery.ron",
        "--plant",
        "exact",
        "--no-rerun",
        "--json",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is one JSON object");
    assert_eq!(v["ending"], "fell");
    assert!(v["fell_at_s"].as_f64().unwrap() > 4.0);
    let d = v["disturbances"].as_array().unwrap();
    assert_eq!(d.len(), 2);
    assert_eq!(d[0]["kind"], "push");
    assert_eq!(d[0]["recovered"], true);
    assert!(d[0]["recovery_time_s"].as_f64().unwrap() > 0.0);
    assert_eq!(d[1]["recovered"], false);
    assert!(d[1]["recovery_time_s"].is_null());
    for key in ["final_tilt_deg", "peak_tilt_deg", "start_s"] {
        assert!(!v[key].is_null() || !d[0][key].is_null(), "{key}");
    }
}

#[test]
fn bad_disturbances_name_the_file_line_and_field() {
    let dir = scratch("bad-disturbances");
    let cases = [
        (
            "wheel.ron",
            "(\n  disturbances: [\n    Motor(wheel: D, start: 0.5, fault: Open),\n  ],\n)",
            vec!["wheel.ron:3", "D"],
        ),
        (
            "noise.ron",
            "(\n  sensor: (\n    attitude: (noise: -0.1),\n  ),\n)",
            vec!["noise.ron:3", "sensor.attitude.noise", "negative"],
        ),
        (
            "channel.ron",
            "(\n  sensor: (\n    gps: (noise: 0.1),\n  ),\n)",
            vec!["channel.ron:3", "gps"],
        ),
        (
            "dropout.ron",
            "(\n  sensor: (body_rates: (dropout: 1.5)),\n)",
            vec!["sensor.body_rates.dropout", "[0, 1]"],
        ),
        (
            "late.ron",
            "(\n  duration: 2.0,\n  disturbances: [\n    Push(start: 0.5, duration: 0.1, force: (1.0, 0.0, 0.0)),\n    Push(start: 3.0, duration: 0.1, force: (1.0, 0.0, 0.0)),\n  ],\n)",
            vec!["late.ron:5", "disturbances[1].start", "end of the run"],
        ),
        (
            "vertex.ron",
            "(\n  disturbances: [\n    Impulse(start: 0.5, impulse: (1.0, 0.0, 0.0), at: Vertex(9)),\n  ],\n)",
            vec!["vertex.ron:3", "disturbances[0].at", "0 to 7"],
        ),
        (
            "duration.ron",
            "(\n  disturbances: [\n    Torque(start: 0.5, duration: -1.0, torque: (1.0, 0.0, 0.0)),\n  ],\n)",
            vec!["disturbances[0].duration", "positive"],
        ),
    ];
    assert_scene_rejected(&cases);
    // The scene parses; `check` builds the Rapier plant, which refuses the mass split.
    let split = [(
        "split.ron",
        "(\n  params: (m: 1.68),\n)",
        vec!["rapier", "split"],
    )];
    assert_rejected(&dir, &["check", "FILE"], &split);
    assert_bad_input(
        &cubli(&["run", "--push", "1.0,5"]),
        &["T,FORCE_N,DURATION_S"],
    );
    assert_bad_input(
        &cubli(&["run", "--duration", "1", "--push", "2.0,5,0.1"]),
        &["--push", "end of the run"],
    );
    // A scene without a controller says so.
    let o = cubli(&["run", "scenes/passive-fall.ron", "--no-rerun"]);
    assert!(text(&o).0.contains("no controller (open loop at 0 V)"));
}

#[test]
fn a_tilted_floor_turns_gravity_alike_in_the_engine_and_the_exact_model() {
    // Upright at rest on a floor that tilts 2 deg about world x over 0.05 s: the cube falls
    // away from upright as the slope pulls it.
    let scene = scene_text(
        "(\n  duration: 0.3,\n  disturbances: [Tilt(start: 0.0, angles_deg: (2.0, 0.0), ramp: 0.05)],\n)",
    );
    let exact = states(&trajectory(&scene, PlantKind::Exact));
    let rapier = states(&trajectory(&scene, PlantKind::Rapier));
    let paper = states(&trajectory(&scene, PlantKind::Paper));
    let fell = exact.last().unwrap().tilt().to_degrees();
    let diff = max_attitude_difference_deg(&exact, &rapier);
    let paper_diff = max_attitude_difference_deg(&exact, &paper);
    eprintln!(
        "tilted floor: tilt after 0.3 s {fell:.3} deg; rapier vs exact {diff:.5} deg, paper {paper_diff:.4} deg"
    );
    assert!(fell > 1.0, "{fell}");
    assert!(diff < 0.1, "{diff}");
    assert!(paper_diff < 0.05 * fell, "{paper_diff}");
}

#[test]
fn random_pushes_follow_the_seed_and_the_rate() {
    let model = Model::default();
    let spec = |seed| {
        let s = scene_text(&format!(
            "(\n  duration: 100.0,\n  seed: {seed},\n  disturbances: [RandomPushes(start: 0.0, rate: 2.0, force: (1.0, 3.0), duration: (0.05, 0.1))],\n)"
        ));
        sim::Disturbances::new(
            &s.spec().disturbances,
            &model,
            s.spec().seed,
            s.spec().duration,
        )
        .unwrap()
        .events
    };
    let a = spec(4);
    assert_eq!(a, spec(4));
    assert_ne!(a, spec(5));
    // Poisson arrivals at 2 per s over 100 s: 200 +- 3 sigma (42).
    assert!((158..=242).contains(&a.len()), "{} pushes", a.len());
    assert!(a.windows(2).all(|w| w[0].start < w[1].start));
    for e in &a {
        let (f, _) = e.push_at(&nalgebra::UnitQuaternion::identity()).unwrap();
        assert!((1.0..=3.0).contains(&f.norm()) && f.z == 0.0);
        assert!((0.05..=0.1).contains(&(e.end - e.start)));
    }
}

#[test]
fn drivers_delay_round_and_sag_the_volts_and_the_controller_can_run_slower() {
    let scene = |extra: &str| balance_with(extra).with_duration(0.2).unwrap();
    let plain = trajectory(&scene(""), PlantKind::Exact);
    // A delay of 4 steps: the volts applied at step k were commanded at step k - 4.
    let delayed = trajectory(&scene("    actuator: (delay_steps: 4),"), PlantKind::Exact);
    let r = &delayed.records;
    for k in 0..r.len() - 1 {
        let expected = if k >= 4 {
            r[k - 4].commanded_volts.map(|v| v.clamp(-24.0, 24.0))
        } else {
            Vector3::zeros()
        };
        assert_eq!(r[k].motor.volts, expected, "step {k}");
    }
    // A 5-level duty (0 to 4) on either side of 0 V over 24 V: only multiples of 6 V reach the
    // motors, 0 V among them.
    let pwm = trajectory(&scene("    actuator: (pwm_levels: 5),"), PlantKind::Exact);
    assert!(
        pwm.records
            .iter()
            .all(|r| r.motor.volts.iter().all(|v| (v / 6.0).fract() == 0.0))
    );
    // The supply sags to 12 V at 0.1 s.
    let sag = trajectory(
        &scene("    disturbances: [Supply(start: 0.1, v_max: 12.0)],"),
        PlantKind::Exact,
    );
    for rec in &sag.records {
        let limit = if rec.state.t >= 0.1 - 1e-9 {
            12.0
        } else {
            24.0
        };
        assert!(
            rec.motor.volts.amax() <= limit,
            "{} V at {} s",
            rec.motor.volts.amax(),
            rec.state.t
        );
    }
    assert!(
        sag.records
            .iter()
            .any(|r| r.state.t < 0.1 && r.motor.volts.amax() > 12.0)
    );
    // The controller every 5th step: its command is held for 5 steps.
    let slow = trajectory(&scene("    control_every: 5,"), PlantKind::Exact);
    for (k, rec) in slow.records.iter().enumerate().take(slow.records.len() - 1) {
        let first = &slow.records[k - k % 5];
        assert_eq!(rec.commanded_volts, first.commanded_volts, "step {k}");
    }
    assert_ne!(
        plain.records[3].commanded_volts,
        slow.records[3].commanded_volts
    );
}

#[test]
fn a_seized_wheel_stops_at_once_and_hands_its_momentum_to_the_cube() {
    // No gravity: the total angular momentum about the pivot is kept through the seizure.
    let scene = scene_text(
        "(\n  duration: 0.3,\n  params: (g: 0.0),\n  initial: (attitude_deg: (2.0, -1.0, 0.0), wheel_speeds: (100.0, -30.0, 10.0)),\n  disturbances: [Motor(wheel: A, start: 0.05, fault: Seized)],\n)",
    );
    let model = scene.truth().clone();
    let exact = trajectory(&scene, PlantKind::Exact);
    let rapier = trajectory(&scene, PlantKind::Rapier);
    let paper = trajectory(&scene, PlantKind::Paper);
    let l0 = momentum(&model, &exact.records[0].state);
    // The exact plant's drift is its RK4 error at 1 ms (the jump itself conserves momentum).
    // Rapier's is its first-order error, larger once the cube spins at 9 rad/s with the rotor's
    // momentum (1.5e-3 relative here; 4e-5 over the same run without the seizure).
    let free = trajectory(
        &scene_text(
            "(\n  duration: 0.3,\n  params: (g: 0.0),\n  initial: (attitude_deg: (2.0, -1.0, 0.0), wheel_speeds: (100.0, -30.0, 10.0)),\n)",
        ),
        PlantKind::Rapier,
    );
    let free_drift = free
        .states()
        .map(|s| (momentum(&model, s) - l0).norm())
        .fold(0.0, f64::max);
    eprintln!("rapier without the seizure: momentum drift {free_drift:.3e}");
    for (name, t, tolerance) in [("exact", &exact, 1e-9), ("rapier", &rapier, 5e-3)] {
        let drift = t
            .states()
            .map(|s| (momentum(&model, s) - l0).norm())
            .fold(0.0, f64::max);
        let after: Vec<f64> = t
            .records
            .iter()
            .filter(|r| r.state.t > 0.05 + 1e-9)
            .map(|r| r.state.wheel_speed.x.abs())
            .collect();
        let slip = after.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{name}: seized wheel speed after <= {slip:.3e} rad/s, momentum drift {drift:.3e} of {:.4}",
            l0.norm()
        );
        assert!(
            drift < tolerance * l0.norm(),
            "{name}: momentum drift {drift}"
        );
        assert!(
            slip < 1e3 * tolerance,
            "{name}: wheel A turns at {slip} rad/s"
        );
    }
    let diff = max_attitude_difference_deg(&states(&exact), &states(&rapier));
    let spun = states(&exact).last().unwrap().omega.norm();
    eprintln!(
        "seized: rapier vs exact {diff:.5} deg; paper wheel A after {:.3e}; cube rate {spun:.3} rad/s",
        paper.records.last().unwrap().state.wheel_speed.x
    );
    assert!(
        spun > 1.0,
        "the cube takes the rotor's momentum: {spun} rad/s"
    );
    assert!(diff < 0.1, "{diff}");
    assert!(paper.records.last().unwrap().state.wheel_speed.x.abs() < 1e-12);
    // The energy the impact takes is rotor-torque work: the balance holds on the exact plant.
    let report = run_scene(
        &scene,
        &RunRequest {
            plant: Some(PlantKind::Exact),
            ..RunRequest::default()
        },
    )
    .unwrap();
    assert!(
        report.summary.max_energy_residual < 1e-9,
        "{}",
        report.summary.max_energy_residual
    );
}

#[test]
fn the_one_dimensional_capture_reference_has_the_cubes_geometry_and_ranks_its_forms() {
    use cubli::experiment::capture::{Capture, Form};
    let scene = cubli::scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/push-once.ron"
    )))
    .unwrap();
    let (mut least, mut most) = (f64::INFINITY, 0.0f64);
    for k in 0..24 {
        let c = Capture::new(scene.model(), (15.0 * k as f64).to_radians());
        least = least.min(c.fall_angle());
        most = most.max(c.fall_angle());
        let zero_yaw = c.limit(0.1, Form::ZeroYaw);
        let yaw_free = c.limit(0.1, Form::YawFree);
        // Every motor at full voltage puts at least the torque along the axis that the
        // direction-keeping scale does.
        assert!(
            zero_yaw > 5.0 && zero_yaw <= yaw_free + 0.01,
            "{k}: {zero_yaw} {yaw_free}"
        );
    }
    // Tipping towards an edge, a vertex meets the floor at atan(1/sqrt 2) = 35.26 deg; towards
    // a face at acos(1/sqrt 3) = 54.74 deg (the diagonal's angle when the cube lies on it).
    assert!((least - (1.0 / 2f64.sqrt()).atan()).abs() < 1e-9, "{least}");
    assert!((most - (1.0 / 3f64.sqrt()).acos()).abs() < 1e-9, "{most}");
}
