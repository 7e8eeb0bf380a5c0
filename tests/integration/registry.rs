//! A controller from outside the library (examples/custom-controller): registered, it is a
//! controller like the built-in ones on the whole command line; without it, scenes naming it
//! are refused with their file, line and field.

use std::path::PathBuf;
use std::process::{Command, Output};

use super::common::{cubli, scratch, text};

/// The example's binary (cargo builds examples with the tests, beside the binaries).
fn example() -> PathBuf {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_cubli"));
    bin.parent().unwrap().join("examples/custom-controller")
}

fn custom(args: &[&str]) -> Output {
    Command::new(example())
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the example runs")
}

#[test]
fn a_registered_controller_balances_from_its_scene_and_from_the_flag() {
    let out = custom(&[
        "run",
        "examples/custom-controller/my-pd.ron",
        "--no-rerun",
        "--json",
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["controller"], "my-pd");
    assert_eq!(json["success"], true, "{stdout}");
    assert!(json["final_tilt_deg"].as_f64().unwrap() < 0.1, "{stdout}");
    // The flag swaps it in for the scene's fuzzy PID, on the Rapier plant.
    let out = custom(&["run", "--controller", "my-pd", "--no-rerun", "--json"]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (&json["controller"], &json["plant"]),
        (&"my-pd".into(), &"rapier".into())
    );
    assert_eq!(json["success"], true, "{stdout}");
}

#[test]
fn a_registered_controller_is_swept_and_compared() {
    let dir = scratch("registry-sweep");
    let sweep = dir.join("sweep.ron");
    std::fs::write(
        &sweep,
        format!(
            "(scene: \"{}/examples/custom-controller/my-pd.ron\", controllers: [Custom(\"my-pd\"), Lqr],
              duration: Some(1.0),
              axes: [(path: \"initial.attitude_deg.0\", values: List([2.0, 8.0]))])",
            env!("CARGO_MANIFEST_DIR")
        ),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = custom(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out).1);
    let trials = std::fs::read_to_string(out_dir.join("trials.csv")).unwrap();
    assert_eq!(
        trials.lines().filter(|l| l.contains("my-pd")).count(),
        2,
        "{trials}"
    );
    let out = custom(&["compare", "--controllers", "my-pd,lqr", "--plant", "exact"]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("my-pd") && stdout.contains("lqr"),
        "{stdout}"
    );
}

#[test]
fn unknown_kinds_and_bad_settings_are_refused_with_file_line_and_field() {
    let dir = scratch("registry-bad");
    let scene = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/custom-controller/my-pd.ron"),
    )
    .unwrap();
    let line = scene.lines().position(|l| l.contains("Custom(")).unwrap() + 1;
    let short = dir.join("short.ron");
    std::fs::write(
        &short,
        scene.replace("kp: (20.0, 20.0, 4.0)", "kp: (20.0, 20.0)"),
    )
    .unwrap();
    let out = custom(&["run", short.to_str().unwrap(), "--no-rerun"]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let at = format!("short.ron:{line}: field `controller.settings`");
    assert!(stderr.contains(&at), "{stderr}");
    // The plain binary has no such kind.
    let out = cubli(&["run", "examples/custom-controller/my-pd.ron", "--no-rerun"]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("field `controller.name`: no controller kind `my-pd`"),
        "{stderr}"
    );
    let out = custom(&["run", "--controller", "my-pdx", "--no-rerun"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out).1.contains("my-pd"),
        "the message lists the registered kinds"
    );
}
