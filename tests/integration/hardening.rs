//! What the program promises about files, streams and limits, tried as a careless or unlucky
//! user would: outputs that clobber inputs, concurrent writers, signals, viewers that stop
//! reading or never start, huge work, tiny parameters, non-finite runs, odd flags.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::alloc_count::peak_bytes_during;
use crate::common::{
    assert_bad_input, cubli, finish_within, partials, scratch, spawn_cubli, text, write_scene,
};

const BALANCE: &str = "scenes/paper-balance.ron";

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_before_the_run() {
    let dir = scratch("same-path");
    let original =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(BALANCE)).unwrap();
    let scene = write_scene(&dir, "S.ron", &original);
    let x = dir.join("X").display().to_string();
    let rules = dir.join("rules.ron");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/fuzzy-pid.ron"),
        &rules,
    )
    .unwrap();
    let rules = rules.display().to_string();
    let with_rules = write_scene(
        &dir,
        "R.ron",
        "(\n  controller: FuzzyPid(rules: \"rules.ron\"),\n)",
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", &scene, "--csv", &scene, "--no-rerun"], "input"),
        (vec!["run", &scene, "--save", &scene], "input"),
        (vec!["run", &scene, "--save", &x, "--csv", &x], "--csv"),
        (
            vec!["run", &with_rules, "--csv", &rules, "--no-rerun"],
            "input",
        ),
        (
            vec!["crosscheck", &scene, "--csv", &scene, "--no-rerun"],
            "input",
        ),
        (
            vec![
                "surface", "--output", "kp", "--rules", &rules, "--csv", &rules,
            ],
            "input",
        ),
    ];
    for (args, needle) in cases {
        let o = cubli(&args);
        assert_bad_input(&o, &[needle]);
        assert!(!text(&o).0.contains("completed"), "{args:?} ran");
    }
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), original);
    assert!(!dir.join("X").exists());
    assert!(
        std::fs::read_to_string(&rules)
            .unwrap()
            .contains("universe")
    );
}

#[test]
fn a_directory_a_missing_or_read_only_folder_is_refused_before_the_run() {
    let dir = scratch("bad-folders");
    std::fs::create_dir(dir.join("D")).unwrap();
    let read_only = dir.join("ro");
    std::fs::create_dir(&read_only).unwrap();
    let mut perms = std::fs::metadata(&read_only).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&read_only, perms).unwrap();
    for (target, needle) in [
        (dir.join("D"), "is a directory"),
        (dir.join("missing/x.csv"), "does not exist"),
        (read_only.join("x.csv"), "read-only"),
    ] {
        let t = target.display().to_string();
        for option in ["--csv", "--save"] {
            let o = cubli(&["run", BALANCE, "--duration", "0.05", option, &t]);
            assert_bad_input(&o, &[option, needle]);
            assert!(!text(&o).0.contains("completed"));
        }
    }
    assert_eq!(std::fs::read_dir(&read_only).unwrap().count(), 0);
}

#[test]
fn special_files_and_links_are_written_through_never_replaced() {
    let dir = scratch("special");
    // A device stays a device.
    let o = cubli(&[
        "run",
        BALANCE,
        "--duration",
        "0.05",
        "--csv",
        "/dev/null",
        "--save",
        "/dev/null",
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // A link stays a link, and the file it points to receives the output.
    std::fs::write(dir.join("target.csv"), "old").unwrap();
    std::os::unix::fs::symlink("target.csv", dir.join("link.csv")).unwrap();
    let link = dir.join("link.csv").display().to_string();
    let o = cubli(&[
        "run",
        BALANCE,
        "--duration",
        "0.05",
        "--no-rerun",
        "--csv",
        &link,
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(dir.join("target.csv"))
            .unwrap()
            .starts_with("t,qw")
    );
    // A dangling link and a pipe nobody reads are refused.
    std::os::unix::fs::symlink("nowhere.csv", dir.join("dangling.csv")).unwrap();
    let dangling = dir.join("dangling.csv").display().to_string();
    assert_bad_input(
        &cubli(&["run", BALANCE, "--no-rerun", "--csv", &dangling]),
        &["symbolic link"],
    );
    let fifo = dir.join("pipe");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let fifo = fifo.display().to_string();
    let o = cubli(&[
        "run",
        BALANCE,
        "--duration",
        "0.05",
        "--no-rerun",
        "--csv",
        &fifo,
    ]);
    assert_bad_input(&o, &["named pipe"]);
    assert!(partials(&dir).is_empty());
}

#[test]
fn concurrent_writers_of_one_file_never_mix_and_the_last_wins_whole() {
    let dir = scratch("concurrent");
    let reference = |name: &str, duration: &str| {
        let path = dir.join(name);
        let o = cubli(&[
            "run",
            BALANCE,
            "--plant",
            "exact",
            "--duration",
            duration,
            "--no-rerun",
            "--csv",
            path.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        std::fs::read(path).unwrap()
    };
    let a = reference("a.csv", "3");
    let b = reference("b.csv", "2");
    let shared = dir.join("shared.csv").display().to_string();
    for _ in 0..3 {
        let runs: Vec<Child> = [("3", "a"), ("2", "b")]
            .iter()
            .map(|(d, _)| {
                spawn_cubli(&[
                    "run",
                    BALANCE,
                    "--plant",
                    "exact",
                    "--duration",
                    d,
                    "--no-rerun",
                    "--csv",
                    &shared,
                ])
            })
            .collect();
        for child in runs {
            let (code, _, err) = finish_within(child, Duration::from_secs(120));
            assert_eq!(code, 0, "{err}");
        }
        let body = std::fs::read(&shared).unwrap();
        assert!(body == a || body == b, "the file is a mix of two runs");
        assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
    }
}

/// Waits until a temporary file shows up in `dir` (the run is under way).
fn wait_for_partial(dir: &Path) {
    let start = Instant::now();
    while partials(dir).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_signal_mid_run_leaves_no_partial_and_the_previous_files_intact() {
    for (signal, code) in [("-INT", 130), ("-TERM", 143)] {
        let dir = scratch(&format!("signal{signal}"));
        let csv = dir.join("keep.csv");
        let rrd = dir.join("keep.rrd");
        std::fs::write(&csv, "previous good file").unwrap();
        let child = spawn_cubli(&[
            "run",
            BALANCE,
            "--duration",
            "100",
            "--allow-large",
            "--csv",
            csv.to_str().unwrap(),
            "--save",
            rrd.to_str().unwrap(),
        ]);
        wait_for_partial(&dir);
        std::thread::sleep(Duration::from_millis(300));
        let pid = child.id().to_string();
        assert!(
            Command::new("kill")
                .args([signal, &pid])
                .status()
                .unwrap()
                .success()
        );
        let (status, _, err) = finish_within(child, Duration::from_secs(30));
        assert_eq!(status, code, "{err}");
        assert!(err.contains("interrupted"), "{err}");
        assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "previous good file");
        assert!(!rrd.exists());
    }
}

#[test]
fn a_failing_output_leaves_no_temporary_file_of_the_others() {
    let dir = scratch("failing-csv");
    let rrd = dir.join("run.rrd");
    let o = cubli(&[
        "run",
        BALANCE,
        "--duration",
        "2",
        "--csv",
        "/dev/full",
        "--save",
        rrd.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/full"), "{err}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "left behind");
}

#[test]
fn a_viewer_that_stops_reading_never_stalls_the_run() {
    // A viewer that accepts every connection and never reads a byte.
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for stream in listener.incoming().flatten() {
            held.push(stream);
        }
    });
    let dir = scratch("deaf-viewer");
    let save = dir.join("run.rrd");
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let child = spawn_cubli(&[
        "run",
        BALANCE,
        "--duration",
        "50",
        "--connect",
        &url,
        "--save",
        save.to_str().unwrap(),
    ]);
    let (code, out, err) = finish_within(child, Duration::from_secs(240));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("completed:      50.0000 s"), "{out}");
    assert!(cubli::record::viewer::verify_rrd(&save).unwrap() > 100);
    let notes = err.lines().filter(|l| l.contains("viewer")).count();
    assert_eq!(notes, 1, "one notice about the viewer: {err}");
}

#[test]
fn a_spawned_viewer_that_hangs_at_start_is_given_up() {
    let dir = scratch("hanging-viewer");
    let bin = dir.join("bin");
    std::fs::create_dir(&bin).unwrap();
    let fake = bin.join("rerun");
    std::fs::write(&fake, "#!/bin/sh\nexec sleep 600\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let save = dir.join("run.rrd");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let child = Command::new(env!("CARGO_BIN_EXE_cubli"))
        .args(["run", BALANCE, "--duration", "0.05", "--spawn", "--save"])
        .arg(&save)
        .env("PATH", path)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let limit = cubli::record::viewer::SPAWN_TIMEOUT + Duration::from_secs(30);
    let (code, out, err) = finish_within(child, limit);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("completed"), "{out}");
    assert!(err.contains("did not listen"), "{err}");
    assert!(cubli::record::viewer::verify_rrd(&save).is_ok());
}

#[test]
fn tiny_but_positive_parameters_are_refused_without_a_panic() {
    let dir = scratch("tiny");
    let scene = write_scene(
        &dir,
        "tiny.ron",
        "(\n  params: (\n    m: 1e-300,\n    ix: 1e-200, iy: 1e-200, iz: 1e-200, iw: 1e-201,\n  ),\n)",
    );
    for command in ["check", "run", "compare", "crosscheck"] {
        assert_bad_input(&cubli(&[command, &scene]), &["tiny.ron:4", "params.ix"]);
    }
}

#[test]
fn compare_holds_no_more_memory_for_a_longer_run() {
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(BALANCE)).unwrap();
    let peak = |duration: f64| {
        let scene = cubli::scene::parse(&base, "balance")
            .unwrap()
            .with_duration(duration)
            .unwrap();
        let kinds = [cubli::control::ControllerKind::Lqr];
        peak_bytes_during(|| {
            let results = cubli::experiment::compare::compare(
                &scene,
                cubli::plant::PlantKind::Exact,
                &kinds,
                None,
            )
            .unwrap();
            assert!(results[0].metrics.fell_at.is_none());
        })
    };
    let short = peak(2.0);
    let long = peak(20.0);
    // Keeping the records would take 18000 more of them.
    let kept = 18_000 * std::mem::size_of::<cubli::sim::StepRecord>() as i64;
    assert!(
        long - short < kept / 100,
        "peak {short} B for 2 s, {long} B for 20 s"
    );
}

#[test]
fn work_that_would_take_hours_or_fill_the_disk_is_refused_up_front() {
    let dir = scratch("large");
    // About 3.8 h of physics and a 900 GB recording.
    let o = cubli(&["run", BALANCE, "--duration", "1000000"]);
    assert_bad_input(&o, &["refusing to start", " h ", "GB", "--allow-large"]);
    assert!(!text(&o).0.contains("completed"));
    // A huge number of centroid samples makes even ten steps endless.
    let sampled = write_scene(
        &dir,
        "sampled.ron",
        "(\n  duration: 0.01,\n  plant: Exact,\n  controller: FuzzyPid(defuzz: Sampled(1000000000000)),\n)",
    );
    assert_bad_input(
        &cubli(&["run", &sampled, "--no-rerun"]),
        &["refusing", "fuzzy-pid"],
    );
    assert_bad_input(
        &cubli(&["tune", "--controller", "pid", "--budget", "100000000"]),
        &["refusing", "runs of"],
    );
    assert_bad_input(&cubli(&["compare", &sampled]), &["refusing"]);
}

#[test]
fn steps_and_parameters_outside_the_meaningful_range_warn() {
    let dir = scratch("meaningful");
    // Iw Rm / (Kt Kb) = 7.4e-4 s, below the 1 ms step.
    let stiff = write_scene(
        &dir,
        "stiff.ron",
        "(\n  dt: 0.001,\n  params: (iw: 1e-6),\n)",
    );
    let o = cubli(&["check", &stiff]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("stiff.ron:2: field `dt`") && err.contains("time constant"),
        "{err}"
    );
    // Scaled by 1e-100 (with the motor constants by 1e-50, so the motor time constant holds),
    // the Rapier plant freezes while the exact model falls.
    let frozen = write_scene(
        &dir,
        "frozen.ron",
        "(\n  params: (m: 1.4e-100, ix: 3.47e-102, iy: 3.47e-102, iz: 1.16e-102, iw: 1.55e-103,\n    kt: 2.51e-52, kb: 2.51e-52),\n)",
    );
    let o = cubli(&["check", &frozen]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("field `params`") && err.contains("rapier plant does not reproduce"),
        "{err}"
    );
    // The paper's own scene raises nothing.
    let (_, err) = text(&cubli(&["check", BALANCE]));
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn non_finite_results_are_reported_with_their_step_and_culprit() {
    let dir = scratch("non-finite");
    let blowup = write_scene(
        &dir,
        "blowup.ron",
        "(\n  duration: 1.0,\n  plant: Exact,\n  params: (v_max: 1e308),\n  controller: OpenLoop(volts: (1e308, 0.0, 0.0)),\n)",
    );
    let o = cubli(&["bench", &blowup, "--duration", "0.1"]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out} {err}");
    assert!(
        err.contains("exact plant became non-finite") && err.contains("step 1"),
        "{err}"
    );
    // compare keeps the tables of the runs that stayed finite.
    let o = cubli(&["compare", &blowup, "--controllers", "open-loop,lqr"]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        out.contains("### open-loop") && out.contains("**non-finite**"),
        "{out}"
    );
    assert!(out.contains("### lqr") && out.contains("| lqr |"), "{out}");
    // crosscheck names the plant and keeps the rows up to there.
    let csv = dir.join("cc.csv");
    let o = cubli(&[
        "crosscheck",
        &blowup,
        "--no-rerun",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(out.contains("rapier plant became non-finite"), "{out}");
    assert!(std::fs::read_to_string(&csv).unwrap().lines().count() >= 2);
    // An infinite energy is never summarised as a drift of 0 J.
    let spinning = write_scene(
        &dir,
        "spinning.ron",
        "(\n  plant: Exact,\n  duration: 0.01,\n  initial: (wheel_speeds: (1e160, 0.0, 0.0)),\n)",
    );
    let o = cubli(&["run", &spinning, "--no-rerun"]);
    let (out, _) = text(&o);
    let line = out.lines().find(|l| l.starts_with("invariants:")).unwrap();
    assert!(line.contains("|E - E0 - W| non-finite"), "{line}");
}

#[test]
fn messages_name_the_line_inside_lists_and_the_scene_of_a_failure() {
    let dir = scratch("messages");
    let alt = write_scene(
        &dir,
        "alt.ron",
        "(\n  alternatives: [\n    Pid(kp: (1.0, 1.0, 1.0)),\n    Pid(\n      kp: (-1.0, 0.0, 0.0),\n    ),\n  ],\n)",
    );
    assert_bad_input(
        &cubli(&["check", &alt]),
        &["alt.ron:5:", "alternatives[1].kp[0]"],
    );
    // A key inside a comment is not where the field is.
    let commented = write_scene(
        &dir,
        "commented.ron",
        "(\n  // dt: 1.0\n  /* dt: 2.0 */\n  dt: -1.0,\n)",
    );
    assert_bad_input(
        &cubli(&["check", &commented]),
        &["commented.ron:4:", "`dt`"],
    );
    let lqr = write_scene(
        &dir,
        "lqr.ron",
        "(\n  alternatives: [\n    Lqr(r: 1e-300),\n  ],\n)",
    );
    assert_bad_input(
        &cubli(&["check", &lqr]),
        &["lqr.ron:3", "alternatives[0]", "design failed"],
    );
    let rules = write_scene(
        &dir,
        "rules.ron",
        "(\n  controller: FuzzyPid(rules: \"nope.ron\"),\n)",
    );
    assert_bad_input(
        &cubli(&["check", &rules]),
        &["rules.ron:2", "controller.rules", "nope.ron"],
    );
    let bom = write_scene(&dir, "bom.ron", "\u{feff}(\n  dt: 0.001,\n)");
    assert!(cubli(&["check", &bom]).status.success());
}

#[test]
fn flags_out_of_range_get_a_range_message() {
    for (args, needle) in [
        (vec!["surface", "--output", "kp", "--step", "-1"], "above 0"),
        (
            vec!["tune", "--controller", "pid", "--budget", "-5"],
            "at least 2",
        ),
        (vec!["run", "--log-every", "-1"], "at least 1"),
        (vec!["run", "--connect", "garbage"], "not a viewer URL"),
        (vec!["run", "--duration", "-1"], "--duration"),
    ] {
        let o = cubli(&args);
        assert_bad_input(&o, &[needle]);
        assert!(!text(&o).1.contains("unexpected argument"), "{args:?}");
    }
    let o = cubli(&[
        "run",
        "--no-rerun",
        "--ghost",
        "exact",
        "--realtime",
        "--duration",
        "0.01",
    ]);
    let (_, err) = text(&o);
    assert!(o.status.success());
    assert!(
        err.contains("--ghost is ignored") && err.contains("--realtime is ignored"),
        "{err}"
    );
}
