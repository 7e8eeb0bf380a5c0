//! What ran is what the results say: a sweep run by a controller outside the simulator runs
//! its trials again on it and names it, trials that could not run are no outcome, every rule
//! about the controller is checked against the one that runs, and the link's time is counted
//! before a run starts.

use std::path::Path;

use crate::common::{assert_bad_input, cubli, scratch, text, write_scene};

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// A one-case sweep (two controllers) over paper-balance on the exact plant, 1.2 s: the
/// paper's start falls in well under that without a controller.
fn sweep(dir: &Path) -> String {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper-balance.ron"),
    )
    .unwrap()
    .replace("plant: Rapier,", "plant: Exact,");
    write_scene(dir, "base.ron", &base);
    write_scene(
        dir,
        "s.ron",
        "(\n  scene: \"base.ron\",\n  controllers: [FuzzyPid, Pid],\n  duration: Some(1.2),\n  axes: [\n    (path: \"initial.attitude_deg[0]\", values: List([5.0])),\n  ],\n)",
    )
}

/// A controller process that answers every step with 0 V.
fn zero_volts(dir: &Path) -> String {
    crate::pil::peer(
        dir,
        "zero",
        "while True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, bytes(7))\n    else:\n        send(0x82, seq, bytes(29))",
    )
}

#[test]
fn a_trial_is_run_again_on_what_ran_the_sweep() {
    let dir = scratch("outside-rerun");
    let file = sweep(&dir);
    // A process that cannot run: the trial fails, it is not run on the simulator's own.
    let o = cubli(&[
        "sweep",
        &file,
        "--trial",
        "0",
        "--controller-process",
        "exit 7",
    ]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}\n{err}");
    assert!(err.contains("exit status: 7"), "{err}");
    assert!(!out.contains("goal:"), "{out}");
    // A process that sends 0 V: the failure's recording shows the cube falling.
    let zero = zero_volts(&dir);
    let out_dir = dir.join("out");
    let o = cubli(&[
        "sweep",
        &file,
        "--out",
        &s(&out_dir),
        "--record-failures",
        "--controller-process",
        &zero,
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    let rows = std::fs::read_to_string(out_dir.join("trials.csv")).unwrap();
    assert_eq!(
        rows.lines().count(),
        2,
        "one trial for the one case: {rows}"
    );
    let row = rows.lines().nth(1).unwrap();
    assert!(row.contains(&format!("process '{zero}'")), "{row}");
    assert!(row.contains(",fell,"), "{row}");
    let trajectory = std::fs::read_to_string(out_dir.join("failures/trial-0.csv")).unwrap();
    let header: Vec<&str> = trajectory.lines().next().unwrap().split(',').collect();
    let tilt = header.iter().position(|c| *c == "tilt_deg").unwrap();
    let last: Vec<&str> = trajectory.lines().last().unwrap().split(',').collect();
    let final_tilt: f64 = last[tilt].parse().unwrap();
    assert!(
        final_tilt > 30.0,
        "the recorded trial fell: {final_tilt} deg"
    );
}

#[test]
fn summaries_name_what_computed_the_command() {
    let dir = scratch("outside-labels");
    let zero = zero_volts(&dir);
    let o = cubli(&[
        "run",
        "--no-rerun",
        "--plant",
        "exact",
        "--duration",
        "0.2",
        "--json",
        "--controller-process",
        &zero,
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let json: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(json["controller"], format!("process '{zero}'"));
    // The simulator's own run names its kind.
    let o = cubli(&["run", "--no-rerun", "--duration", "0.05", "--json"]);
    let json: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert_eq!(json["controller"], "fuzzy-pid");
}

#[test]
fn trials_that_could_not_run_are_counted_apart_and_fail_the_sweep() {
    let dir = scratch("outside-failed");
    let file = sweep(&dir);
    let out_dir = dir.join("out");
    let o = cubli(&[
        "sweep",
        &file,
        "--out",
        &s(&out_dir),
        "--controller-process",
        "exit 7",
    ]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}\n{err}");
    assert!(err.contains("1 trials could not run"), "{err}");
    assert!(out.contains("could not run"), "{out}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let c = &summary["controllers"][0];
    assert_eq!(c["failed"], 1, "{summary}");
    assert_eq!(c["trials"], 0, "no trial ran: {summary}");
}

#[test]
fn the_recovery_rule_holds_for_the_controller_that_runs() {
    let o = cubli(&[
        "run",
        "--no-rerun",
        "scenes/push-once-recovery.ron",
        "--controller",
        "open-loop",
    ]);
    assert_bad_input(&o, &["recovery", "needs a balance controller", "open-loop"]);
    let o = cubli(&[
        "compare",
        "scenes/push-once-recovery.ron",
        "--controllers",
        "lqr,open-loop",
    ]);
    assert_bad_input(&o, &["recovery", "open-loop"]);
}

#[test]
fn a_run_in_the_loop_is_costed_at_the_link_s_exchange_time() {
    // 1000 s at 1 kHz over a 115 200 baud link: some 5 h of exchanges, refused before the
    // device is opened.
    let o = cubli(&[
        "run",
        "--no-rerun",
        "--duration",
        "1000",
        "--pil-serial",
        "/dev/null",
    ]);
    assert_bad_input(
        &o,
        &["refusing to start", "exchanges with the board on /dev/null"],
    );
}
