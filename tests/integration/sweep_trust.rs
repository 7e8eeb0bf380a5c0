//! Sweeps keep the promises single runs keep, tried as a hostile user would: outputs never
//! clobber inputs, one owner per folder, rows that cannot mix or lie, work bounded before it
//! starts, and results that say what they mean.

use std::path::Path;
use std::time::Duration;

use cubli::record::FolderLock;

use crate::common::{
    assert_bad_input, cubli, finish_within, scratch, spawn_cubli, text, write_scene,
};

/// A base scene on the exact plant (fast), with one push at 1 s.
fn base(dir: &Path) {
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/push-once.ron"))
            .unwrap()
            .replace("plant: Rapier,", "plant: Exact,");
    write_scene(dir, "base.ron", &base);
}

/// A sweep of `axes` (RON list entries) over the base scene, PID and LQR, 1.5 s.
fn sweep_file(dir: &Path, name: &str, extra: &str, axes: &str) -> String {
    base(dir);
    write_scene(
        dir,
        name,
        &format!(
            "(\n  scene: \"base.ron\",\n  controllers: [Pid, Lqr],\n  duration: Some(1.5),\n  seed: 5,\n{extra}  axes: [\n{axes}  ],\n)"
        ),
    )
}

const PUSHES: &str = "    (path: \"disturbances[0].force.magnitude\", values: List([2.0, 14.0])),\n    (path: \"disturbances[0].force.azimuth_deg\", values: Range(from: 0.0, to: 90.0, count: 3)),\n";

fn ok(args: &[&str]) -> (String, String) {
    let o = cubli(args);
    let t = text(&o);
    assert!(o.status.success(), "{args:?}: {t:?}");
    t
}

fn rows(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("trials.csv")).unwrap()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn a_sweep_never_writes_over_its_inputs_by_name_or_through_a_link() {
    let dir = scratch("trust-inputs");
    // The sweep file is named like the report the sweep writes beside its results.
    let file = sweep_file(&dir, "report.html", "", PUSHES);
    let before = std::fs::read_to_string(&file).unwrap();
    assert_bad_input(
        &cubli(&["sweep", &file, "--out", &s(&dir)]),
        &["report.html", "input"],
    );
    // The base scene is named like the manifest.
    let other = scratch("trust-inputs-2");
    base(&other);
    std::fs::rename(other.join("base.ron"), other.join("sweep.json")).unwrap();
    let f2 = write_scene(
        &other,
        "s.ron",
        &format!(
            "(\n  scene: \"sweep.json\",\n  controllers: [Pid],\n  duration: Some(1.5),\n  axes: [\n{PUSHES}  ],\n)"
        ),
    );
    let scene_before = std::fs::read_to_string(other.join("sweep.json")).unwrap();
    assert_bad_input(
        &cubli(&["sweep", &f2, "--out", &s(&other)]),
        &["sweep.json", "input"],
    );
    // A link in the output folder to an input.
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    std::os::unix::fs::symlink(dir.join("base.ron"), out.join("summary.json")).unwrap();
    assert_bad_input(
        &cubli(&["sweep", &file, "--out", &s(&out)]),
        &["summary.json", "input"],
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), before);
    assert_eq!(
        std::fs::read_to_string(other.join("sweep.json")).unwrap(),
        scene_before
    );
    assert!(!out.join("trials.csv").exists());
}

#[test]
fn a_sweep_folder_has_one_owner_at_a_time() {
    let dir = scratch("trust-lock");
    let file = sweep_file(&dir, "s.ron", "", PUSHES);
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    let held = FolderLock::exclusive(&out).unwrap();
    let pid = std::process::id().to_string();
    assert_bad_input(
        &cubli(&["sweep", &file, "--out", &s(&out)]),
        &["in use", &pid],
    );
    assert_bad_input(
        &cubli(&["sweep", &file, "--out", &s(&out), "--resume"]),
        &["in use", &pid],
    );
    assert!(!out.join("trials.csv").exists());
    drop(held);
    ok(&["sweep", &file, "--out", &s(&out)]);
    // A reader (merge) is refused while a writer holds a shard.
    let held = FolderLock::exclusive(&out).unwrap();
    assert_bad_input(
        &cubli(&["merge", &s(&out), "--out", &s(&dir.join("m"))]),
        &["in use", &pid],
    );
    drop(held);
    // Two sweeps started together on one folder: one runs, the other is refused; every
    // trial's row is there once.
    let both = dir.join("both");
    let a = spawn_cubli(&["sweep", &file, "--jobs", "1", "--out", &s(&both)]);
    let b = spawn_cubli(&["sweep", &file, "--jobs", "1", "--out", &s(&both)]);
    let ra = finish_within(a, Duration::from_secs(120));
    let rb = finish_within(b, Duration::from_secs(120));
    let codes = [ra.0, rb.0];
    assert!(codes.contains(&0) && codes.contains(&2), "{ra:?} {rb:?}");
    assert_eq!(rows(&both), rows(&out));
}

/// Runs the sweep whole into `dir/whole` and returns its rows.
fn whole(file: &str, dir: &Path) -> String {
    ok(&["sweep", file, "--out", &s(&dir.join("whole"))]);
    rows(&dir.join("whole"))
}

/// A copy of the whole sweep's folder with `trials.csv` replaced by `body`.
fn tampered(dir: &Path, name: &str, body: &[u8]) -> String {
    let t = dir.join(name);
    std::fs::create_dir(&t).unwrap();
    std::fs::copy(dir.join("whole/sweep.json"), t.join("sweep.json")).unwrap();
    std::fs::write(t.join("trials.csv"), body).unwrap();
    s(&t)
}

#[test]
fn resume_repairs_an_empty_or_broken_header_and_writes_the_whole_file() {
    let dir = scratch("trust-header");
    let file = sweep_file(&dir, "s.ron", "", PUSHES);
    let all = whole(&file, &dir);
    let header = all.lines().next().unwrap().to_string();
    for (name, body) in [
        ("empty", String::new()),
        ("no-newline", header.clone()),
        ("edited", all.replacen("peak_tilt_deg", "peak_tilt", 1)),
    ] {
        let t = tampered(&dir, name, body.as_bytes());
        let (out, err) = ok(&["sweep", &file, "--out", &t, "--resume"]);
        assert_eq!(rows(Path::new(&t)), all, "{name}: {err}");
        assert!(out.contains("12 trials"), "{name}: {out}");
        assert!(err.contains("header"), "{name}: {err}");
    }
}

#[test]
fn resume_runs_again_every_row_that_does_not_verify_and_keeps_the_file_sorted() {
    let dir = scratch("trust-rows");
    let file = sweep_file(&dir, "s.ron", "", PUSHES);
    let all = whole(&file, &dir);
    let lines: Vec<&str> = all.lines().collect();
    // Another sweep's rows (another seed): same trial numbers, other seeds.
    let other = sweep_file(&dir, "other.ron", "", PUSHES);
    std::fs::write(
        &other,
        std::fs::read_to_string(&other)
            .unwrap()
            .replace("seed: 5", "seed: 6"),
    )
    .unwrap();
    ok(&["sweep", &other, "--out", &s(&dir.join("other"))]);
    let foreign: Vec<String> = rows(&dir.join("other")).lines().map(String::from).collect();
    let edited = lines[3].replacen(",true,", ",false,", 1);
    assert_ne!(edited, lines[3]);
    let with_nul = format!("{}\0{}", &lines[5][..6], &lines[5][6..]);
    let beyond = lines[1].replacen("0,", "99,", 1);
    let body = [
        lines[0].to_string(),
        lines[1].to_string(),
        lines[2].to_string(),
        lines[2].to_string(),
        edited,
        foreign[4].clone(),
        with_nul,
        beyond,
        lines[7].to_string(),
        lines[12].to_string(),
    ]
    .join("\n")
        + "\n";
    let t = tampered(&dir, "t", body.as_bytes());
    let (_, err) = ok(&["sweep", &file, "--out", &t, "--resume"]);
    assert_eq!(rows(Path::new(&t)), all, "{err}");
    for needle in ["repeats trial 1", "check cell", "NUL", "names trial 99"] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    // Non-UTF-8 bytes in a row: that row is dropped and run again, the file stays.
    let mut bad = all.clone().into_bytes();
    let at = all.find('\n').unwrap() + 3;
    bad[at] = 0xff;
    let t = tampered(&dir, "utf8", &bad);
    let (_, err) = ok(&["sweep", &file, "--out", &t, "--resume"]);
    assert!(err.contains("UTF-8"), "{err}");
    assert_eq!(rows(Path::new(&t)), all);
}

#[test]
fn merge_refuses_rows_that_do_not_verify_naming_the_trial() {
    let dir = scratch("trust-merge");
    let file = sweep_file(&dir, "s.ron", "", PUSHES);
    let (a, b) = (dir.join("a"), dir.join("b"));
    ok(&["sweep", &file, "--shard", "0/2", "--out", &s(&a)]);
    ok(&["sweep", &file, "--shard", "1/2", "--out", &s(&b)]);
    let good = rows(&b);
    let m = |name: &str| s(&dir.join(name));
    // An edited outcome.
    std::fs::write(b.join("trials.csv"), good.replacen(",true,", ",false,", 1)).unwrap();
    assert_bad_input(
        &cubli(&["merge", &s(&a), &s(&b), "--out", &m("m1")]),
        &["trials.csv line", "check cell", "trial"],
    );
    // A row of the other shard.
    let a_rows = rows(&a);
    let stray = a_rows.lines().nth(1).unwrap();
    let number = stray.split(',').next().unwrap();
    std::fs::write(b.join("trials.csv"), format!("{good}{stray}\n")).unwrap();
    assert_bad_input(
        &cubli(&["merge", &s(&a), &s(&b), "--out", &m("m2")]),
        &[&format!("trial {number} is not of its shard 1/2")],
    );
    // An edited header.
    std::fs::write(b.join("trials.csv"), good.replacen("seed", "Seed", 1)).unwrap();
    assert_bad_input(
        &cubli(&["merge", &s(&a), &s(&b), "--out", &m("m3")]),
        &["header"],
    );
    std::fs::write(b.join("trials.csv"), &good).unwrap();
    ok(&["merge", &s(&a), &s(&b), "--out", &m("m4")]);
    assert!(!dir.join("m1/trials.csv").exists() && !dir.join("m3/trials.csv").exists());
}

#[test]
fn two_axes_on_one_field_in_any_spelling_are_refused() {
    let dir = scratch("trust-axes");
    for (name, extra, axes, needles) in [
        (
            "tuple.ron",
            "",
            "    (path: \"initial.attitude_deg.0\", values: List([1.0])),\n    (path: \"initial.attitude_deg[0]\", values: List([2.0])),\n",
            vec!["tuple.ron:8", "axes[1].path", "same field"],
        ),
        (
            "list.ron",
            "",
            "    (path: \"disturbances.0.start\", values: List([1.0])),\n    (path: \"disturbances[0].start\", values: List([1.2])),\n",
            vec!["axes[1].path", "same field"],
        ),
        (
            "inside.ron",
            "",
            "    (path: \"initial.attitude_deg\", values: List([(1.0, 0.0, 0.0)])),\n    (path: \"initial.attitude_deg.2\", values: List([2.0])),\n",
            vec!["axes[1].path", "same field"],
        ),
        (
            "limit.ron",
            "  limit: (path: \"disturbances.0.force.magnitude\", low: 1.0, high: 20.0, tolerance: 0.5),\n",
            "    (path: \"disturbances[0].force.magnitude\", values: List([2.0])),\n",
            vec!["limit.path", "same field"],
        ),
        (
            "seed.ron",
            "",
            "    (path: \"seed\", values: List([1.0, 2.0])),\n",
            vec!["axes[0].path", "samples"],
        ),
    ] {
        let f = sweep_file(&dir, name, extra, axes);
        assert_bad_input(
            &cubli(&["sweep", &f, "--out", &s(&dir.join("x"))]),
            &needles,
        );
    }
    assert!(!dir.join("x").exists());
}

#[test]
fn values_that_leave_the_finite_numbers_or_their_field_are_refused_up_front() {
    let dir = scratch("trust-values");
    for (name, axes, needles) in [
        (
            "range.ron",
            "    (path: \"true_params.m\", values: Range(from: -1.7e308, to: 1.7e308, count: 3)),\n",
            vec!["axes[0].values", "finite"],
        ),
        (
            "normal.ron",
            "    (path: \"true_params.m\", values: Normal(mean: 1.3, sd: 1e308)),\n",
            vec!["axes[0].values", "finite"],
        ),
        (
            "uniform.ron",
            "    (path: \"true_params.m\", values: Uniform(min: -1e308, max: 1e308)),\n",
            vec!["axes[0].values", "finite"],
        ),
        (
            "integer.ron",
            "    (path: \"actuator.delay_steps\", values: Uniform(min: 0.0, max: 3.0)),\n",
            vec!["integer.ron:7", "axes[0].values", "whole numbers"],
        ),
        (
            "fraction.ron",
            "    (path: \"actuator.delay_steps\", values: Range(from: 0.0, to: 3.0, count: 3)),\n",
            vec!["axes[0].values", "whole numbers"],
        ),
        (
            "vector.ron",
            "    (path: \"initial.attitude_deg\", values: List([1.0])),\n",
            vec!["axes[0].values", "vector of 3"],
        ),
    ] {
        let f = sweep_file(&dir, name, "", axes);
        assert_bad_input(
            &cubli(&["sweep", &f, "--out", &s(&dir.join("x"))]),
            &needles,
        );
    }
    // What a scene refuses is refused before any trial: the paper plant has no floor.
    let floor = write_scene(
        &dir,
        "floor.ron",
        &format!(
            "(\n  scene: \"{}/scenes/floor-fall.ron\",\n  controllers: [Lqr],\n  plant: Some(Paper),\n)",
            env!("CARGO_MANIFEST_DIR")
        ),
    );
    assert_bad_input(
        &cubli(&["sweep", &floor, "--out", &s(&dir.join("x"))]),
        &["floor.ron:4", "`plant`", "floor"],
    );
    // A sweep's own duration is its field, not a flag.
    let zero = sweep_file(&dir, "zero.ron", "", PUSHES);
    std::fs::write(
        &zero,
        std::fs::read_to_string(&zero)
            .unwrap()
            .replace("Some(1.5)", "Some(0.0)"),
    )
    .unwrap();
    let o = cubli(&["sweep", &zero, "--out", &s(&dir.join("x"))]);
    assert_bad_input(&o, &["zero.ron:4", "field `duration`"]);
    assert!(!text(&o).1.contains("--duration"));
    // RON errors name the field.
    let neg = sweep_file(&dir, "neg.ron", "  samples: -1,\n", PUSHES);
    assert_bad_input(&cubli(&["sweep", &neg]), &["neg.ron:6", "field `samples`"]);
    assert!(!dir.join("x").exists());
}

#[test]
fn work_is_bounded_before_it_starts() {
    let dir = scratch("trust-bounds");
    for (name, extra, axes, needles) in [
        (
            "tolerance.ron",
            "  limit: (path: \"disturbances[0].force.magnitude\", low: 1.0, high: 20.0, tolerance: 1e-15),\n",
            "",
            vec!["limit.tolerance", "spacing"],
        ),
        (
            "count.ron",
            "",
            "    (path: \"true_params.m\", values: Range(from: 1.2, to: 1.4, count: 1000000000)),\n",
            vec!["refusing to start", "2000000000 trials", "--shard"],
        ),
        (
            "dt.ron",
            "  plant: Some(Rapier),\n",
            "    (path: \"dt\", values: List([0.001, 2e-9])),\n",
            vec!["refusing to start"],
        ),
        (
            "duration.ron",
            "  plant: Some(Rapier),\n",
            "    (path: \"duration\", values: List([1.5, 5e5])),\n",
            vec!["refusing to start"],
        ),
    ] {
        let f = sweep_file(&dir, name, extra, axes);
        let child = spawn_cubli(&["sweep", &f, "--out", &s(&dir.join("x"))]);
        let (code, _, err) = finish_within(child, Duration::from_secs(60));
        assert_eq!(code, 2, "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: {n:?} in {err}");
        }
        assert!(
            !err.contains("--log-every") && !err.contains("panicked"),
            "{err}"
        );
    }
    // --jobs beyond the cores is clamped, and the estimate uses the cores there are.
    let f = sweep_file(&dir, "jobs.ron", "", PUSHES);
    let (_, err) = ok(&[
        "sweep",
        &f,
        "--jobs",
        "100000",
        "--out",
        &s(&dir.join("jobs")),
    ]);
    assert!(
        err.contains("more than the") && err.contains("cores"),
        "{err}"
    );
    assert_bad_input(
        &cubli(&["sweep", &f, "--jobs", "99999999999999999999"]),
        &["--jobs", "at most"],
    );
    // Inputs are regular files, read with a bound: a device and a pipe are refused at once.
    let zero = write_scene(&dir, "zero.ron", "(\n  scene: \"/dev/zero\",\n)");
    let child = spawn_cubli(&["sweep", &zero, "--out", &s(&dir.join("x"))]);
    let (code, _, err) = finish_within(child, Duration::from_secs(30));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a device"), "{err}");
    let fifo = dir.join("pipe.ron");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let child = spawn_cubli(&["check", &s(&fifo)]);
    let (code, _, err) = finish_within(child, Duration::from_secs(30));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("named pipe"), "{err}");
    assert!(!dir.join("x").exists());
}

#[test]
fn a_limit_search_without_any_limit_says_so() {
    let dir = scratch("trust-nolimit");
    // Even the lowest push topples the cube.
    let f = sweep_file(
        &dir,
        "none.ron",
        "  limit: (path: \"disturbances[0].force.magnitude\", low: 200.0, high: 300.0, tolerance: 1.0),\n",
        "",
    );
    let (out, _) = ok(&["sweep", &f, "--out", &s(&dir.join("out"))]);
    assert!(out.contains("none found"), "{out}");
    assert!(!out.contains("inf") && !out.contains("-0.0"), "{out}");
    let summary = std::fs::read_to_string(dir.join("out/summary.json")).unwrap();
    assert!(summary.contains("\"min\": null"), "{summary}");
}

#[test]
fn samples_replicate_any_sweep_and_lists_take_vectors() {
    let dir = scratch("trust-samples");
    let f = sweep_file(
        &dir,
        "rep.ron",
        "  samples: 3,\n",
        "    (path: \"initial.attitude_deg\", values: List([(1.0, 0.0, 0.0), (0.0, 2.0, 0.0)])),\n",
    );
    ok(&["sweep", &f, "--out", &s(&dir.join("out"))]);
    let body = rows(&dir.join("out"));
    let header = body.lines().next().unwrap();
    assert_eq!(header.matches(",seed,").count(), 1, "{header}");
    let trials: Vec<&str> = body.lines().skip(1).collect();
    assert_eq!(trials.len(), 2 * 3 * 2);
    assert!(trials[0].contains(",[1 0 0],"), "{}", trials[0]);
    let seeds: std::collections::BTreeSet<&str> = trials
        .iter()
        .map(|l| l.split(',').nth(5).unwrap())
        .collect();
    assert_eq!(seeds.len(), 6, "one seed per case: {seeds:?}");
    let summary = std::fs::read_to_string(dir.join("out/summary.json")).unwrap();
    assert!(summary.contains("[1 0 0]"), "{summary}");
}

#[test]
fn a_trial_is_run_again_from_its_number_with_its_files() {
    let dir = scratch("trust-trial");
    let f = sweep_file(&dir, "s.ron", "", PUSHES);
    ok(&["sweep", &f, "--out", &s(&dir.join("out"))]);
    let body = rows(&dir.join("out"));
    let row = body.lines().find(|l| l.contains(",fell,")).unwrap();
    let index = row.split(',').next().unwrap();
    let csv = dir.join("t.csv");
    let save = dir.join("t.rrd");
    let (out, _) = ok(&[
        "sweep",
        &f,
        "--trial",
        index,
        "--csv",
        &s(&csv),
        "--save",
        &s(&save),
    ]);
    assert!(out.contains(&format!("trial {index} ")), "{out}");
    assert!(out.contains("fell:"), "{out}");
    assert!(out.contains("goal:           not met"), "{out}");
    assert!(csv.is_file() && save.is_file());
    assert_bad_input(
        &cubli(&["sweep", &f, "--trial", "12"]),
        &["--trial 12", "12 trials"],
    );
    // The output checks of a run hold: the trial's CSV cannot replace the sweep file.
    assert_bad_input(
        &cubli(&["sweep", &f, "--trial", "0", "--csv", &f]),
        &["input"],
    );
}

#[test]
fn success_is_the_scenes_goal_not_only_lasting_the_run() {
    // On the floor the cube topples onto a face and the run completes: not a success.
    let o = cubli(&[
        "run",
        "scenes/floor-fall.ron",
        "--duration",
        "1.5",
        "--no-rerun",
        "--json",
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["success"], false, "{j}");
    assert_ne!(j["ending"], "fell", "{j}");
    assert!(
        j["goal"].as_str().unwrap().contains("from the balance"),
        "{j}"
    );
    let o = cubli(&[
        "run",
        "scenes/paper-balance.ron",
        "--plant",
        "exact",
        "--no-rerun",
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["success"], true, "{j}");
    // A sweep counts it beside survival.
    let dir = scratch("trust-success");
    let f = sweep_file(&dir, "s.ron", "", PUSHES);
    let (out, _) = ok(&["sweep", &f, "--out", &s(&dir.join("out"))]);
    assert!(out.contains("goal met"), "{out}");
    assert!(
        rows(&dir.join("out"))
            .lines()
            .next()
            .unwrap()
            .contains(",success,")
    );
}

#[test]
fn pushes_after_a_fall_are_not_reached_and_the_met_criterion_is_named() {
    let dir = scratch("trust-recovery");
    base(&dir);
    let scene = std::fs::read_to_string(dir.join("base.ron"))
        .unwrap()
        .replace(
            "Push(start: 1.0, duration: 0.1, force: (1.0, 0.0, 0.0), at: Top),",
            "Push(start: 0.5, duration: 0.1, force: (60.0, 0.0, 0.0), at: Top),\n        Push(start: 2.5, duration: 0.1, force: (1.0, 0.0, 0.0), at: Top),",
        );
    let f = write_scene(&dir, "two.ron", &scene);
    let (out, _) = ok(&["run", &f, "--no-rerun"]);
    assert!(out.contains("not reached: the run had ended"), "{out}");
    assert!(!out.contains("peak error 0.000"), "{out}");
    let (out, _) = ok(&[
        "run",
        "scenes/push-once.ron",
        "--plant",
        "exact",
        "--no-rerun",
    ]);
    assert!(
        out.contains("recovered (within 0.5 deg at the end)"),
        "{out}"
    );
    assert!(!out.contains("after never"), "{out}");
}

#[test]
fn the_floor_refuses_starts_it_cannot_reproduce() {
    let dir = scratch("trust-floor");
    let floor = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/floor-fall.ron"),
    )
    .unwrap();
    let inside = write_scene(
        &dir,
        "inside.ron",
        &floor.replace(
            "initial: (",
            "initial: (\n        position: (0.0, 0.0, -0.01),",
        ),
    );
    assert_bad_input(
        &cubli(&["check", &inside]),
        &["inside.ron", "initial.position", "inside the floor"],
    );
    let fast = write_scene(
        &dir,
        "fast.ron",
        &floor.replace(
            "initial: (",
            "initial: (\n        position: (0.0, 0.0, 0.5),\n        velocity: (1000.0, 0.0, 0.0),",
        ),
    );
    assert_bad_input(
        &cubli(&["check", &fast]),
        &["fast.ron", "initial.velocity", "m/s"],
    );
    let push = write_scene(
        &dir,
        "push.ron",
        &floor.replace(
            "controller:",
            "disturbances: [Push(start: 0.1, duration: 0.1, force: (1e308, 0.0, 0.0), at: Top)],\n    controller:",
        ),
    );
    let o = cubli(&["run", &push, "--duration", "0.3", "--no-rerun"]);
    let (out, err) = text(&o);
    assert!(
        err.contains("warning") && err.contains("disturbances[0]"),
        "{err}"
    );
    assert!(!out.contains("inf N"), "{out}");
}

#[test]
fn plot_names_the_line_of_a_short_row_and_imu_overrides_may_be_partial() {
    let dir = scratch("trust-misc");
    let o = cubli(&[
        "run",
        "--plant",
        "exact",
        "--duration",
        "0.05",
        "--no-rerun",
        "--csv",
        &s(&dir.join("r.csv")),
    ]);
    assert!(o.status.success());
    let mut body = std::fs::read_to_string(dir.join("r.csv")).unwrap();
    body.push_str("0.1,2\n");
    std::fs::write(dir.join("r.csv"), &body).unwrap();
    let line = body.lines().count().to_string();
    assert_bad_input(
        &cubli(&["plot", &s(&dir.join("r.csv")), "--out", &s(&dir.join("p"))]),
        &["r.csv", &format!("line {line}"), "cells"],
    );
    let sensing = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sensing-mahony.ron"),
    )
    .unwrap();
    let partial = write_scene(
        &dir,
        "partial.ron",
        &sensing.replace(
            "part: Icm42688)",
            "part: Icm42688, gyro: (noise_density: 0.001))",
        ),
    );
    assert_ne!(partial, sensing);
    let o = cubli(&["check", &partial]);
    assert!(o.status.success(), "{:?}", text(&o));
}
