//! The command line as a user meets it: scenes, bad input, exit codes, output files.

use std::path::Path;

use crate::common::{
    assert_bad_input, assert_rejected, assert_scene_rejected, cubli, partials, scratch, text,
    write_scene,
};

#[test]
fn every_shipped_scene_is_valid() {
    for entry in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let o = cubli(&["check", path.to_str().unwrap()]);
            assert!(o.status.success(), "{}: {:?}", path.display(), text(&o));
        }
    }
}

#[test]
fn check_prints_resolved_defaults() {
    let o = cubli(&["check", "scenes/passive-fall.ron"]);
    let (out, _) = text(&o);
    assert!(o.status.success());
    for field in ["iw: 0.00155", "kb: 0.0251", "v_max: 24.0", "dt: 0.001"] {
        assert!(out.contains(field), "{field} missing in {out}");
    }
}

#[test]
fn syntax_error_names_file_line_and_column() {
    let dir = scratch("syntax");
    let scene = write_scene(
        &dir,
        "bad.ron",
        "(\n  dt: 0.001,\n  duration: 1.0\n  plant: Rapier,\n)",
    );
    let o = cubli(&["run", &scene]);
    assert_bad_input(&o, &["bad.ron:4:"]);
}

#[test]
fn unknown_field_is_rejected_with_its_name() {
    let dir = scratch("unknown");
    let scene = write_scene(
        &dir,
        "typo.ron",
        "(\n  params: (\n    massss: 1.0,\n  ),\n)",
    );
    let o = cubli(&["check", &scene]);
    assert_bad_input(&o, &["typo.ron:3:", "massss"]);
}

#[test]
fn impossible_physics_names_field_rule_and_line() {
    let dir = scratch("physics");
    let cases = [
        (
            "iw.ron",
            "(\n  params: (\n    iw: 0.02,\n  ),\n)",
            vec!["iw.ron:3", "params.iw", "below"],
        ),
        (
            "mass.ron",
            "(\n  params: (m: -1.0),\n)",
            vec!["mass.ron:2", "params.m", "positive"],
        ),
        (
            "triangle.ron",
            "(\n  params: (ix: 0.03, iy: 0.03, iz: 0.07),\n)",
            vec!["params.iz", "triangle"],
        ),
        (
            "dt.ron",
            "(\n  dt: 0.0,\n)",
            vec!["dt.ron:2", "`dt`", "positive"],
        ),
        (
            "duration.ron",
            "(\n  duration: inf,\n)",
            vec!["duration", "finite"],
        ),
        (
            "nan.ron",
            "(\n  initial: (attitude_deg: (1.0, NaN, 0.0)),\n)",
            vec!["initial.attitude_deg[1]", "finite"],
        ),
        (
            "schedule.ron",
            "(\n  controller: OpenLoop(volts: (0.0, 0.0, 0.0), schedule: [(from: 0.2, volts: (1.0, 0.0, 0.0)), (from: 0.1, volts: (0.0, 0.0, 0.0))]),\n)",
            vec!["controller.schedule[1].from", "increasing"],
        ),
    ];
    assert_rejected(&dir, &["run", "FILE"], &cases);
}

#[test]
fn missing_scene_and_bad_values_exit_2() {
    assert_bad_input(
        &cubli(&["run", "scenes/no-such-scene.ron"]),
        &["no-such-scene.ron"],
    );
    assert_bad_input(
        &cubli(&["run", "scenes/passive-fall.ron", "--duration", "-1"]),
        &["--duration"],
    );
    assert_bad_input(
        &cubli(&["run", "scenes/passive-fall.ron", "--plant", "nope"]),
        &["nope"],
    );
    assert_bad_input(
        &cubli(&[
            "run",
            "scenes/passive-fall.ron",
            "--csv",
            "/no/such/dir/x.csv",
        ]),
        &["/no/such/dir/x.csv"],
    );
}

#[test]
fn run_writes_the_trajectory_csv_and_reports_the_fall() {
    let dir = scratch("csv");
    let csv = dir.join("fall.csv");
    let o = cubli(&[
        "run",
        "scenes/passive-fall.ron",
        "--no-rerun",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out} {err}");
    assert!(out.contains("fell"), "{out}");
    let body = std::fs::read_to_string(&csv).unwrap();
    let mut lines = body.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with(
        "t,qw,qx,qy,qz,wx,wy,wz,OmA,OmB,OmC,phiA,phiB,phiC,alpha,beta,gamma,vA,vB,vC"
    ));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 100);
    let first = &rows[0];
    assert_eq!(first[0], 0.0);
    // alpha, beta, gamma of the scene, in radians.
    assert!((first[14] - 5f64.to_radians()).abs() < 1e-12);
    assert!((first[15] + 5f64.to_radians()).abs() < 1e-12);
    assert!((first[16] - 10f64.to_radians()).abs() < 1e-12);
    assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
}

#[test]
fn non_finite_state_stops_with_time_and_step_and_keeps_the_rows() {
    let dir = scratch("nonfinite");
    let scene = write_scene(
        &dir,
        "blowup.ron",
        "(\n  duration: 1.0,\n  plant: Exact,\n  params: (v_max: 1e308),\n  controller: OpenLoop(volts: (1e308, 0.0, 0.0)),\n)",
    );
    let csv = dir.join("blowup.csv");
    let o = cubli(&["run", &scene, "--no-rerun", "--csv", csv.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("non-finite") && err.contains("step"), "{err}");
    assert!(!err.contains("panicked"));
    let body = std::fs::read_to_string(&csv).expect("rows written before the failure are kept");
    assert!(body.lines().count() >= 2, "{body}");
}

#[test]
fn crosscheck_prints_tables_and_writes_csv() {
    let dir = scratch("crosscheck");
    let csv = dir.join("cc.csv");
    let o = cubli(&[
        "crosscheck",
        "scenes/passive-fall.ron",
        "--no-rerun",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for needle in [
        "rapier vs exact",
        "rapier-rigid vs exact",
        "paper vs exact",
        "invariant drifts",
        "| rapier-rigid |",
        "wheel speeds",
    ] {
        assert!(out.contains(needle), "{needle} missing in {out}");
    }
    let body = std::fs::read_to_string(&csv).unwrap();
    assert!(body.starts_with("t,rapier_alpha"));
    assert!(
        body.lines()
            .next()
            .unwrap()
            .contains(",rapier-rigid_alpha,")
    );
}

#[test]
fn embedded_default_scene_runs_on_every_plant() {
    for plant in ["rapier", "rapier-rigid", "exact", "paper"] {
        let o = cubli(&["run", "--plant", plant, "--duration", "0.05", "--no-rerun"]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{plant}: {err}");
        assert!(out.contains("completed"), "{out}");
    }
}

#[test]
fn bad_rule_files_name_the_file_and_the_cell() {
    let dir = scratch("rules");
    let good =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/fuzzy-pid.ron"))
            .unwrap();
    let cases = [
        (
            "label.ron",
            good.replacen(
                "[\"PB\", \"PB\", \"PM\", \"PM\", \"PS\"",
                "[\"XX\", \"PB\", \"PM\", \"PM\", \"PS\"",
                1,
            ),
            vec![
                "label.ron",
                "outputs.kp.rules[0][0]",
                "unknown label \"XX\"",
            ],
        ),
        (
            "size.ron",
            good.replacen(
                "[\"PB\", \"PB\", \"PM\", \"PM\", \"PS\", ",
                "[\"PB\", \"PM\", \"PM\", \"PS\", ",
                1,
            ),
            vec!["size.ron", "outputs.kp.rules[0]", "one entry per ec term"],
        ),
        (
            "universe.ron",
            good.replacen("universe: (-6, 6)", "universe: (6, 6)", 1),
            vec!["universe.ron", "inputs.e.universe", "min < max"],
        ),
        (
            "syntax.ron",
            good.replacen("inputs:", "inputs", 1),
            vec!["syntax.ron:"],
        ),
    ];
    for (name, text, needles) in cases {
        let rules = dir.join(name);
        std::fs::write(&rules, &text).unwrap();
        // Through the surface command...
        let o = cubli(&[
            "surface",
            "--output",
            "kp",
            "--rules",
            rules.to_str().unwrap(),
        ]);
        assert_bad_input(&o, &needles);
        // ...and through a scene that names the rule file.
        let scene = write_scene(
            &dir,
            &format!("scene-{name}"),
            &format!("(\n  controller: FuzzyPid(rules: \"{name}\"),\n)"),
        );
        assert_bad_input(&cubli(&["run", &scene]), &needles);
    }
    assert_ne!(good.len(), 0);
}

#[test]
fn negative_gains_and_bad_references_are_rejected() {
    let cases = [
        (
            "kp.ron",
            "(\n  controller: Pid(\n    kp: (-1.0, 1.0, 1.0),\n  ),\n)",
            vec!["kp.ron:3", "controller.kp[0]", "negative"],
        ),
        (
            "ke.ron",
            "(\n  controller: FuzzyPid(ke: (1.0, -2.0, 1.0)),\n)",
            vec!["controller.ke[1]", "negative"],
        ),
        (
            "r.ron",
            "(\n  alternatives: [Lqr(r: 0.0)],\n)",
            vec!["alternatives[0].r", "positive"],
        ),
        (
            "ref.ron",
            "(\n  reference: (alpha: Sine(amplitude_deg: NaN, period: 2.0)),\n)",
            vec!["reference.alpha.amplitude_deg", "finite"],
        ),
        (
            "period.ron",
            "(\n  reference: (beta: Square(amplitude_deg: 5.0, period: 0.0)),\n)",
            vec!["reference.beta.period", "positive"],
        ),
        (
            "defuzz.ron",
            "(\n  controller: FuzzyPid(defuzz: Sampled(1)),\n)",
            vec!["controller.defuzz", "at least 2"],
        ),
        (
            "friction.ron",
            "(\n  support: Floor(\n    friction: -0.5,\n    restitution: 0.0,\n  ),\n)",
            vec!["friction.ron:3:", "support.friction", "negative"],
        ),
        (
            "restitution.ron",
            "(\n  support: Floor(friction: 0.8, restitution: NaN),\n)",
            vec!["support.restitution", "finite"],
        ),
        (
            "floor-paper.ron",
            "(\n  plant: Paper,\n  support: Floor(friction: 0.8, restitution: 0.0),\n)",
            vec!["floor-paper.ron:3:", "paper plant cannot model the floor"],
        ),
        (
            "edge-pose.ron",
            "(\n  support: Edge(A),\n)",
            vec!["initial.pose", "Edge(A, deg)"],
        ),
        (
            "brake.ron",
            "(\n  actuator: (\n    brake: (torque: -1.0, engage_s: 0.01),\n  ),\n)",
            vec!["brake.ron:3:", "actuator.brake.torque", "positive"],
        ),
        (
            "jump.ron",
            "(\n  support: Floor(friction: 0.8, restitution: 0.0),\n  initial: (pose: Face(B)),\n  controller: JumpUp(),\n)",
            vec!["jump.ron:4:", "needs wheel brakes"],
        ),
        (
            "imu-outside.ron",
            "(\n  sensors: (\n    imus: [\n      (position: (0.0, 0.0, 0.5)),\n    ],\n  ),\n)",
            vec![
                "imu-outside.ron:4:",
                "sensors.imus[0].position",
                "outside the cube",
            ],
        ),
        (
            "imu-rate.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1), rate_hz: 0.0)],\n  ),\n)",
            vec!["sensors.imus[0].rate_hz", "positive"],
        ),
        (
            "imu-latency.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1), latency_s: 1e300)],\n  ),\n)",
            vec!["sensors.imus[0].latency_s", "at most 1 s"],
        ),
        (
            "imu-gain.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1))],\n    estimator: Complementary(5000.0),\n  ),\n)",
            vec!["imu-gain.ron:4:", "sensors.estimator", "stable range"],
        ),
        (
            "imu-part.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1), part: Bmi088)],\n  ),\n)",
            vec!["imu-part.ron:3:", "Bmi088", "Mpu6050"],
        ),
        (
            "multi-accel.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1))],\n    estimator: MultiAccel(kp: 2.0, ki: 0.1),\n  ),\n)",
            vec!["sensors.imus", "at least four"],
        ),
        (
            "imu-register.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1), part: Icm42688,\n      gyro: (range: 35.0, resolution: 1e-6))],\n  ),\n)",
            vec![
                "imu-register.ron:4:",
                "sensors.imus[0].gyro.resolution",
                "needs 3.50000e7 counts",
                "a resolution of at least 0.0010681",
                "a range of at most 0.032768",
            ],
        ),
        (
            "imu-unbounded.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1), accel: (resolution: 0.01))],\n  ),\n)",
            vec![
                "sensors.imus[0].accel.range",
                "a range of at most 327.68 m/s^2",
            ],
        ),
        (
            "table.ron",
            "(\n  controller: FuzzyPid(defuzz: Table(101)),\n)",
            vec!["controller.defuzz", "1 to 100 cells"],
        ),
        (
            "window.ron",
            "(\n  sensors: (\n    imus: [(position: (0.0, 0.0, 0.1))],\n    encoders: (counts_per_rev: 2048, speed: Window(65)),\n  ),\n)",
            vec![
                "window.ron:4:",
                "sensors.encoders.speed",
                "at most 64 steps, got 65",
            ],
        ),
        (
            "recovery-release.ron",
            "(\n  controller: Lqr(),\n  recovery: (engage: 0.4, release: 0.5),\n)",
            vec![
                "recovery-release.ron:3:",
                "recovery.release",
                "below recovery.engage",
            ],
        ),
        (
            "recovery-band.ron",
            "(\n  controller: Lqr(),\n  recovery: (band: 1.5),\n)",
            vec!["recovery.band", "between 0 and 1"],
        ),
        (
            "recovery-edge.ron",
            "(\n  support: Edge(A),\n  initial: (pose: Edge(A, 3.0)),\n  controller: Lqr(),\n  recovery: (),\n)",
            vec!["recovery", "not the pivot"],
        ),
        (
            "fall-pivot.ron",
            "(\n  controller: Fall(onto: Face(B)),\n)",
            vec!["field `controller`", "a fall starts on the floor"],
        ),
        (
            "fall-duration.ron",
            "(\n  support: Floor(friction: 0.8, restitution: 0.0),\n  controller: Fall(duration_s: 0.0),\n)",
            vec!["controller.duration_s", "positive"],
        ),
        (
            "turn-edge.ron",
            "(\n  support: Edge(A),\n  initial: (pose: Edge(A, 0.0)),\n  controller: Turn(),\n)",
            vec![
                "field `controller`",
                "a turn is about the vertical on the corner",
            ],
        ),
        (
            "turn-nan.ron",
            "(\n  controller: Turn(heading_deg: NaN),\n)",
            vec!["turn-nan.ron:2:", "controller.heading_deg", "finite"],
        ),
        (
            "turn-far.ron",
            "(\n  controller: Turn(heading_deg: 1e308),\n)",
            vec!["controller.heading_deg", "at most 3600 deg"],
        ),
        (
            "turn-rate.ron",
            "(\n  controller: Turn(rate_deg_s: 1e6),\n)",
            vec![
                "controller.rate_deg_s",
                "over half the motors' no-load speed",
                "at most",
            ],
        ),
        (
            "recovery-open-loop.ron",
            "(\n  recovery: (),\n)",
            vec!["recovery", "open-loop"],
        ),
    ];
    assert_scene_rejected(&cases);
}

#[test]
fn compare_tune_and_surface_run_from_the_command_line() {
    let o = cubli(&["compare", "scenes/paper-balance.ron", "--plant", "exact"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for needle in [
        "| fuzzy-pid |",
        "| pid |",
        "| lqr |",
        "2 % settling time",
        "energy drawn",
    ] {
        assert!(out.contains(needle), "{needle} missing in {out}");
    }
    let o = cubli(&[
        "tune",
        "scenes/paper-balance.ron",
        "--controller",
        "pid",
        "--budget",
        "6",
        "--plant",
        "exact",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("Pid(") && out.contains("in 6 runs"), "{out}");
    // The printed settings paste back into a scene.
    let settings: String = out
        .lines()
        .skip_while(|l| !l.starts_with("Pid("))
        .take_while(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("\n");
    let dir = scratch("tuned");
    let scene = write_scene(
        &dir,
        "tuned.ron",
        &format!("(\n  controller: {settings},\n)"),
    );
    assert!(cubli(&["check", &scene]).status.success());
    assert_bad_input(
        &cubli(&["tune", "--controller", "pid", "--budget", "1"]),
        &["--budget"],
    );

    let csv = dir.join("surface.csv");
    let o = cubli(&[
        "surface",
        "--output",
        "kd",
        "--step",
        "1",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let body = std::fs::read_to_string(&csv).unwrap();
    assert!(body.starts_with("e,ec,dkd\n"));
    assert_eq!(body.lines().count(), 1 + 13 * 13);
    assert_bad_input(
        &cubli(&["surface", "--output", "kp", "--step", "0"]),
        &["--step"],
    );
}

#[test]
fn check_output_parses_back_as_the_same_scene() {
    let o = cubli(&["check", "scenes/paper-balance.ron"]);
    let (out, _) = text(&o);
    let body: String = out.lines().skip(1).collect::<Vec<_>>().join("\n");
    let dir = scratch("roundtrip");
    let scene = write_scene(&dir, "resolved.ron", &body);
    let again = cubli(&["check", &scene]);
    let (out2, err2) = text(&again);
    assert!(again.status.success(), "{err2}");
    assert_eq!(
        out.lines().skip(1).collect::<Vec<_>>(),
        out2.lines().skip(1).collect::<Vec<_>>()
    );
}

#[test]
fn run_records_by_default_and_tells_how_to_open_it() {
    let dir = scratch("default-recording");
    let save = dir.join("run.rrd");
    let o = cubli(&[
        "run",
        "scenes/paper-balance.ron",
        "--duration",
        "0.05",
        "--save",
        save.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains(&format!("rerun {}", save.display())), "{out}");
    assert!(save.exists() && partials(&dir).is_empty());
    // Without --save the file goes under runs/, named after the scene and the UTC time.
    let o = cubli(&["run", "scenes/passive-fall.ron", "--duration", "0.02"]);
    let (out, _) = text(&o);
    let line = out
        .lines()
        .find(|l| l.starts_with("recording:"))
        .expect("a recording line");
    let path = line.trim_start_matches("recording:").trim();
    assert!(
        path.starts_with("runs/passive-fall-") && path.ends_with(".rrd") && path.contains("Z"),
        "{path}"
    );
    let full = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    assert!(full.exists());
    std::fs::remove_file(full).unwrap();
}

#[test]
fn a_save_path_that_cannot_be_written_fails_before_the_run() {
    let o = cubli(&[
        "run",
        "scenes/paper-balance.ron",
        "--save",
        "/no/such/folder/run.rrd",
    ]);
    assert_bad_input(&o, &["/no/such/folder/run.rrd"]);
    let (out, _) = text(&o);
    assert!(!out.contains("completed"), "the run must not start: {out}");
}

#[test]
fn a_missing_viewer_is_reported_once_and_the_file_is_still_complete() {
    let dir = scratch("no-viewer");
    let save = dir.join("run.rrd");
    // Nothing listens on port 9 of the loopback interface.
    let start = std::time::Instant::now();
    let o = cubli(&[
        "run",
        "scenes/paper-balance.ron",
        "--duration",
        "0.3",
        "--connect",
        "rerun+http://127.0.0.1:9/proxy",
        "--save",
        save.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("live view off").count(), 1, "{err}");
    assert!(out.contains("completed"));
    assert!(cubli::record::viewer::verify_rrd(&save).is_ok());
    assert!(start.elapsed().as_secs() < 60, "no hang");
}

#[test]
fn crosscheck_records_every_plant() {
    let dir = scratch("crosscheck-rrd");
    let save = dir.join("cc.rrd");
    let o = cubli(&[
        "crosscheck",
        "scenes/passive-fall.ron",
        "--save",
        save.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("rerun "), "{out}");
    assert!(cubli::record::viewer::verify_rrd(&save).unwrap() > 10);
}

#[test]
fn the_manual_s_scene_example_is_a_valid_scene() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenes.md"))
            .unwrap();
    let start = readme
        .find("    (\n        plant: Rapier,")
        .expect("the example block");
    let end = start + readme[start..].find("\n    )\n").expect("its end") + 6;
    let body: String = readme[start..end]
        .lines()
        .map(|l| l.strip_prefix("    ").unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n");
    // The example names its rule file relative to a scene in scenes/.
    let dir = scratch("readme");
    std::fs::create_dir_all(dir.join("scenes")).unwrap();
    std::fs::create_dir_all(dir.join("assets")).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/fuzzy-pid.ron"),
        dir.join("assets/fuzzy-pid.ron"),
    )
    .unwrap();
    let scene = write_scene(&dir.join("scenes"), "example.ron", &body);
    let o = cubli(&["check", &scene]);
    assert!(o.status.success(), "{:?}", text(&o));
}

#[test]
fn learn_jump_refuses_what_it_cannot_learn() {
    use crate::common::{assert_bad_input, cubli};
    let zero = cubli(&["learn-jump", "scenes/jump-up.ron", "--trials", "0"]);
    assert_bad_input(&zero, &["--trials", "at least 1"]);
    let negative = cubli(&["learn-jump", "scenes/jump-up.ron", "--seed", "-1"]);
    assert_bad_input(&negative, &["--seed", "must not be negative"]);
    let balance = cubli(&[
        "learn-jump",
        "scenes/paper-balance.ron",
        "--out",
        "/tmp/never.ron",
    ]);
    assert_bad_input(
        &balance,
        &["paper-balance.ron", "field `controller`", "must be JumpUp"],
    );
    let over = cubli(&[
        "learn-jump",
        "scenes/jump-up.ron",
        "--out",
        "scenes/jump-up.ron",
    ]);
    assert_bad_input(&over, &["--out", "refusing to overwrite it"]);
    // A trial recorded to Rerun, the learnt scene written and valid.
    let dir = crate::common::scratch("learn-jump-record");
    let (record, out) = (dir.join("rec"), dir.join("learnt.ron"));
    let o = cubli(&[
        "learn-jump",
        "scenes/jump-up.ron",
        "--trials",
        "1",
        "--plant",
        "rapier-rigid",
        "--record",
        record.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (text, err) = crate::common::text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        text.starts_with("trial 1: edge 130.00 rad/s, corner 95.00 rad/s; jumped up"),
        "{text}"
    );
    assert!(std::fs::metadata(record.join("trial-1.rrd")).unwrap().len() > 0);
    let check = cubli(&["check", out.to_str().unwrap()]);
    assert!(check.status.success(), "{:?}", crate::common::text(&check));
}
