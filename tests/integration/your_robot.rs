//! Bringing a robot of one's own: `--set PATH=VALUE` (a scene's field from the command line,
//! on every command that reads a scene, checked as the scene file is and named in what the
//! command writes) and `cubli motor` (a motor's constants from its datasheet).

use crate::common::{assert_bad_input, cubli, scratch, text, write_scene};

/// A short balance on the exact plant.
const SHORT: &str = "(plant: Exact, duration: 0.05, initial: (attitude_deg: (2.0, 0.0, 0.0)))";

#[test]
fn set_changes_the_field_and_every_output_says_so() {
    let dir = scratch("set-outputs");
    let scene = write_scene(&dir, "short.ron", SHORT);
    // check shows the field as set.
    let o = cubli(&["check", &scene, "--set", "params.rm=1.7"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("rm: 1.7,"), "{out}");
    assert!(err.contains("set params.rm = 1.7"), "{err}");
    // run: the field acts (another resistance, another trajectory) and the JSON says it.
    let json = |extra: &[&str]| {
        let mut args = vec!["run", scene.as_str(), "--no-rerun", "--json"];
        args.extend_from_slice(extra);
        let o = cubli(&args);
        assert!(o.status.success(), "{}", text(&o).1);
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let plain = json(&[]);
    let set = json(&[
        "--set",
        "params.rm=1.7",
        "--set",
        "initial.attitude_deg=(3.0, 0.0, 0.0)",
    ]);
    assert_eq!(plain["set"], serde_json::json!([]));
    assert_eq!(
        set["set"],
        serde_json::json!([
            ["params.rm", "1.7"],
            ["initial.attitude_deg", "(3.0, 0.0, 0.0)"]
        ])
    );
    assert_ne!(plain["peak_tilt_deg"], set["peak_tilt_deg"]);
    let o = cubli(&["run", &scene, "--no-rerun", "--set", "params.rm=1.7"]);
    assert!(
        text(&o).0.contains("set:            params.rm = 1.7"),
        "{}",
        text(&o).0
    );
    // The recording's properties say what produced it.
    let save = dir.join("set.rrd");
    let o = cubli(&[
        "run",
        &scene,
        "--save",
        save.to_str().unwrap(),
        "--set",
        "params.rm=1.7",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let entities = crate::recording::read_back(&save);
    let property = |name: &str| {
        let chunks = &entities[&format!("__properties/{name}")];
        let component = rerun::TextDocument::descriptor_text().component;
        (chunks.iter())
            .flat_map(|c| {
                c.iter_slices::<String>(component)
                    .flatten()
                    .map(|s| s.to_string())
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(property("set"), ["params.rm = 1.7"]);
    assert_eq!(property("plant"), ["exact"]);
    assert_eq!(property("controller"), ["open-loop"]);
    // compare and crosscheck take it too.
    for command in [
        vec!["compare", scene.as_str(), "--set", "params.rm=1.7"],
        vec![
            "crosscheck",
            scene.as_str(),
            "--no-rerun",
            "--set",
            "params.rm=1.7",
        ],
    ] {
        let o = cubli(&command);
        let (_, err) = text(&o);
        assert!(o.status.success(), "{command:?}: {err}");
        assert!(err.contains("set params.rm = 1.7"), "{command:?}: {err}");
    }
}

#[test]
fn a_sweep_resumed_with_other_fields_set_is_refused() {
    let dir = scratch("set-sweep");
    write_scene(&dir, "short.ron", SHORT);
    let sweep = write_scene(
        &dir,
        "s.ron",
        "(scene: \"short.ron\", controllers: [Lqr], axes: [(path: \"params.m\", values: List([1.3, 1.4]))])",
    );
    let out = dir.join("out").display().to_string();
    let o = cubli(&["sweep", &sweep, "--out", &out, "--set", "params.rm=1.7"]);
    assert!(o.status.success(), "{}", text(&o).1);
    let again = cubli(&[
        "sweep",
        &sweep,
        "--out",
        &out,
        "--resume",
        "--set",
        "params.rm=1.7",
    ]);
    assert!(again.status.success(), "{}", text(&again).1);
    assert_bad_input(
        &cubli(&[
            "sweep",
            &sweep,
            "--out",
            &out,
            "--resume",
            "--set",
            "params.rm=1.8",
        ]),
        &["holds results of another sweep"],
    );
}

#[test]
fn a_set_that_cannot_be_is_refused_naming_its_path() {
    let dir = scratch("set-bad");
    let scene = write_scene(&dir, "short.ron", SHORT);
    for (set, needles) in [
        (
            "params.rmm=1.7",
            vec![
                "--set params.rmm=1.7",
                "no field `rmm` in params; did you mean `rm`?",
            ],
        ),
        (
            "params.rm=-1",
            vec!["--set params.rm=-1", "params.rm", "must be positive"],
        ),
        (
            "params.rm=(1.0, 2.0)",
            vec!["--set params.rm=(1.0, 2.0)", "expected f64"],
        ),
        ("nosuch.x=1", vec!["no field `nosuch` in the scene"]),
        (
            "params.rm=NaN",
            vec!["--set params.rm=NaN", "every number must be finite"],
        ),
        (
            "initial.attitude_deg=(1.0, 1e400, 0.0)",
            vec!["every number must be finite"],
        ),
        (
            "initial.attitude_deg=(1.0,",
            vec!["initial.attitude_deg", "is not a value"],
        ),
        ("params.rm", vec!["is not PATH=VALUE"]),
        ("=1.0", vec!["both a path and a value"]),
    ] {
        for command in ["run", "check"] {
            let mut args = vec![command, scene.as_str(), "--set", set];
            if command == "run" {
                args.push("--no-rerun");
            }
            assert_bad_input(&cubli(&args), &needles);
        }
    }
    // bench and learn-jump take it too, refused the same way.
    let jump = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/jump-up-10a.ron");
    for args in [
        vec!["bench", scene.as_str(), "--set", "params.rmm=1.7"],
        vec!["learn-jump", jump, "--set", "params.rmm=1.7"],
    ] {
        assert_bad_input(
            &cubli(&args),
            &["--set params.rmm=1.7", "did you mean `rm`?"],
        );
    }
}

/// `cubli motor` gives the paper's motor back from its datasheet figures at 24 V (no load at
/// 24 / Kb rad/s, stall at Kt x 24 / Rm N m), as scene lines that `check` takes.
#[test]
fn motor_gives_the_constants_from_a_datasheet() {
    let rpm = 24.0 / 0.0251 * 60.0 / std::f64::consts::TAU;
    let torque = 0.0251 * 24.0 / 0.464;
    let o = cubli(&[
        "motor",
        "--volts",
        "24",
        "--no-load-rpm",
        &rpm.to_string(),
        "--stall-torque",
        &torque.to_string(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("Kt 0.0251 N m/A, Kb 0.0251 V s/rad, Rm 0.464 ohm"),
        "{out}"
    );
    let line = out.lines().find(|l| l.contains("params:")).unwrap();
    let dir = scratch("motor");
    let scene = write_scene(&dir, "m.ron", &format!("({line})"));
    let o = cubli(&["check", &scene]);
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(text(&o).0.contains("rm: 0.464,"), "{}", text(&o).0);
    assert_bad_input(
        &cubli(&["motor", "--volts", "24", "--stall-torque", "1.3"]),
        &["needs two of"],
    );
    assert_bad_input(
        &cubli(&["motor", "--volts", "-1", "--stall-torque", "1.3"]),
        &["--volts", "above zero"],
    );
}

/// `initial: (held_s: 0.3)` holds the body still at its start on every plant, the wheels
/// turning by the motor law alone (Iw Omega' = tau against a fixed body), and lets it go at
/// 0.3 s: then it moves, and the energy balance holds across the release.
#[test]
fn a_held_start_is_still_until_it_is_let_go() {
    use cubli::plant::PlantKind;
    use cubli::record::Summary;
    use cubli::sim::Trajectory;
    let text =
        "(duration: 0.5, initial: (attitude_deg: (2.0, 0.0, 0.0), held_s: 0.3), controller: Lqr())";
    let scene = cubli::scene::parse(text, "held.ron").unwrap();
    let iw = scene.truth().params.iw;
    for plant in [
        PlantKind::Exact,
        PlantKind::Paper,
        PlantKind::Rapier,
        PlantKind::RapierRigid,
    ] {
        let mut traj = Trajectory::default();
        let mut summary = Summary::default();
        crate::common::run_on(&scene, plant, &mut [&mut traj, &mut summary]);
        let r = &traj.records;
        let start = r[0].state.q;
        let dt = 0.001;
        for k in 0..r.len() - 1 {
            let (now, next) = (&r[k], &r[k + 1]);
            if next.state.t <= 0.3 + 1e-9 {
                assert_eq!(
                    next.state.q,
                    start,
                    "{}: moved at {} s",
                    plant.name(),
                    next.state.t
                );
                assert_eq!(next.state.omega.norm(), 0.0);
                let spun =
                    next.state.wheel_speed - now.state.wheel_speed - now.motor.torque * (dt / iw);
                assert!(
                    spun.amax() < 1e-9,
                    "{}: {spun:?} at {} s",
                    plant.name(),
                    now.state.t
                );
            }
        }
        let moved = r
            .iter()
            .find(|x| x.state.q != start)
            .map(|x| x.state.t)
            .unwrap();
        assert!(
            (moved - 0.301).abs() < 1e-9,
            "{}: first moved at {moved} s",
            plant.name()
        );
        assert!(
            r[299].state.wheel_speed.amax() > 10.0,
            "the wheels ran while held"
        );
        assert!(
            summary.max_energy_residual < 1e-4,
            "{}: {} J",
            plant.name(),
            summary.max_energy_residual
        );
    }
    let dir = scratch("held");
    let path = write_scene(&dir, "held.ron", text);
    let o = cubli(&["run", &path, "--no-rerun", "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["released_at_s"], 0.3);
    let o = cubli(&["run", &path, "--no-rerun"]);
    assert!(text_of(&o).contains("held:           still at the start until t = 0.300 s"));
    assert_bad_input(
        &cubli(&["check", &path, "--set", "initial.held_s=-1"]),
        &["initial.held_s", "must not be negative"],
    );
}

fn text_of(o: &std::process::Output) -> String {
    text(o).0
}

/// `params: (viscous, coulomb)` is each rotor's friction from the start: the same run as the
/// `Friction` fault on all three wheels from t = 0, on the exact plant.
#[test]
fn motor_friction_in_params_is_the_friction_fault_from_the_start() {
    use cubli::plant::PlantKind;
    use cubli::sim::Trajectory;
    let base = "(duration: 0.3, initial: (attitude_deg: (2.0, 0.0, 0.0), wheel_speeds: (50.0, -30.0, 10.0)), controller: Lqr()";
    let params = format!("{base}, params: (viscous: 2e-5, coulomb: 1e-3))");
    let faults: Vec<String> = ["A", "B", "C"]
        .iter()
        .map(|w| {
            format!("Motor(wheel: {w}, start: 0.0, fault: Friction(viscous: 2e-5, coulomb: 1e-3))")
        })
        .collect();
    let fault = format!("{base}, disturbances: [{}])", faults.join(", "));
    let plain = format!("{base})");
    let run = |text: &str| {
        let scene = cubli::scene::parse(text, "friction.ron").unwrap();
        let mut traj = Trajectory::default();
        crate::common::run_on(&scene, PlantKind::Exact, &mut [&mut traj]);
        traj.records.last().unwrap().state.wheel_speed
    };
    let (p, f, none) = (run(&params), run(&fault), run(&plain));
    assert!((p - f).amax() < 1e-9, "{p:?} against {f:?}");
    assert!((p - none).amax() > 1e-3, "friction changes nothing: {p:?}");
    assert_bad_input(
        &cubli(&["check", "--set", "params.viscous=-1"]),
        &["params.viscous", "must not be negative"],
    );
}

/// The configuration a process was sent, read back from what it recorded of its input.
fn config_sent(bytes: &[u8]) -> cubli_protocol::message::Config {
    let mut decoder = cubli_protocol::Decoder::new();
    for b in bytes {
        if let Some(Ok(frame)) = decoder.push(*b) {
            return cubli_protocol::message::Config::decode(frame.payload).unwrap();
        }
    }
    panic!("no configuration frame in {} bytes", bytes.len());
}

/// `--input state|imu|counts` configures a process with the input a board gets: the measured
/// state (input 0), the fused IMU reading with the estimator's gains and start (input 1), or
/// the sensors' counts with their front end's description (input 2). A process that only
/// records what it is sent shows the configuration (and the run ends: it never answers).
/// `--input` on a scene without sensors, or `counts` on sensors that give readings, is
/// refused.
#[test]
fn a_process_is_configured_with_the_input_it_asks_for() {
    use cubli_protocol::message::Input;
    let dir = scratch("process-input");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/sensing-multi-accel.ron"
    );
    for (input, expect) in [("state", 0), ("imu", 1), ("counts", 2)] {
        let capture = dir.join(format!("{input}.bin"));
        let command = format!("cat > {}", capture.display());
        let o = cubli(&[
            "run",
            scene,
            "--no-rerun",
            "--duration",
            "0.01",
            "--controller-process",
            &command,
            "--input",
            input,
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o).1);
        assert!(
            text(&o).1.contains("did not answer the configuration"),
            "{}",
            text(&o).1
        );
        let config = config_sent(&std::fs::read(&capture).unwrap());
        let got = match config.input {
            Input::Measured => 0,
            Input::Estimated { .. } => 1,
            Input::Counted { sensors, .. } => {
                assert_eq!(sensors.used().len(), 6, "the scene's 6 IMUs");
                2
            }
        };
        assert_eq!(got, expect, "--input {input}");
    }
    let plain = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper-balance.ron");
    for input in ["imu", "counts"] {
        assert_bad_input(
            &cubli(&[
                "run",
                plain,
                "--no-rerun",
                "--controller-process",
                "cat",
                "--input",
                input,
            ]),
            &[&format!("--input {input}"), "has no `sensors`"],
        );
    }
    assert_bad_input(
        &cubli(&["run", plain, "--input", "counts"]),
        &["--controller-process"],
    );
}
