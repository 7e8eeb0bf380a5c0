//! The optimised capture limit held to the simulation: a witness (the voltage history the
//! search found) replayed open loop through the rig every run uses, on the exact plant, keeps
//! the cube up; and the limits shipped in assets/ still hold.

use std::path::Path;

use cubli::experiment::limit::{self, LimitReport, LimitSettings, Search};
use cubli::experiment::sweep::{Sweep, optimised};
use cubli::sim::Ending;

fn sweep() -> Sweep {
    let path = format!(
        "{}/scenes/sweeps/push-limit.ron",
        env!("CARGO_MANIFEST_DIR")
    );
    Sweep::load_with(Path::new(&path), false).unwrap()
}

/// How the replay of `witness` ends with a push of `force` N from `azimuth` deg.
fn replayed(
    sweep: &Sweep,
    azimuth: f64,
    force: f64,
    witness: &[[f64; 3]],
    settings: &LimitSettings,
) -> Ending {
    let axes = optimised::push_axes(sweep).unwrap();
    let (_, trial) = axes
        .directions
        .iter()
        .find(|(a, _)| (a - azimuth).abs() < 1e-9)
        .unwrap();
    let scene = sweep.scene_with(trial, Some(force)).unwrap();
    let mut rig =
        limit::replay(&scene, axes.push, witness, settings.piece_s, settings.tail).unwrap();
    cubli::experiment::simulate(&mut rig).unwrap().1.ending
}

#[test]
fn a_witness_the_search_finds_keeps_the_cube_up_when_replayed() {
    let sweep = sweep();
    let axes = optimised::push_axes(&sweep).unwrap();
    let (azimuth, trial) = axes
        .directions
        .iter()
        .find(|(a, _)| (*a - 30.0).abs() < 1e-9)
        .unwrap();
    // Coarse settings (a few seconds): 10 pieces of 30 ms, one start.
    let settings = LimitSettings {
        pieces: 10,
        piece_s: 0.03,
        starts: 1,
        iterations: 10,
        tolerance_n: 0.5,
        ..LimitSettings::default()
    };
    let scene_at = |f: f64| sweep.scene_with(trial, Some(f));
    let found = Search {
        scene_at: &scene_at,
        settings,
        azimuth_deg: *azimuth,
        duration_s: axes.duration_s,
        push: axes.push,
        tried: None,
    }
    .run()
    .unwrap();
    // At 30 deg the axis of the push falls between two wheels: spending yaw beats the 1-D
    // zero-yaw reference by far (README: 12.07 N against 10.17 N).
    assert!(found.optimised_n > 1.1 * found.zero_yaw_n, "{found:?}");
    assert!(found.missed_n > found.optimised_n);
    for f in [found.optimised_n, 0.98 * found.optimised_n] {
        let ending = replayed(&sweep, *azimuth, f, &found.witness_v, &settings);
        assert_eq!(ending, Ending::Completed, "{f} N");
    }
    // The same push without the witness, the LQR alone from the first step, falls.
    let scene = sweep.scene_with(trial, Some(found.optimised_n)).unwrap();
    let mut rig = limit::replay(&scene, axes.push, &[], settings.piece_s, settings.tail).unwrap();
    let ending = cubli::experiment::simulate(&mut rig).unwrap().1.ending;
    assert!(matches!(ending, Ending::Fell { .. }), "{ending:?}");
}

/// The limits in `assets/limits/NAME.json`, found for the sweep `sweep_name`, hold: every
/// witness keeps the cube up at its limit, and the history optimised at the limit less 2 %
/// (searched from that witness) keeps it up at that push; both replayed through the rig.
fn shipped_limits_hold(name: &str, sweep_name: &str, directions: usize) {
    let path = format!("{}/assets/limits/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let report: LimitReport =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let path = format!(
        "{}/scenes/sweeps/{sweep_name}.ron",
        env!("CARGO_MANIFEST_DIR")
    );
    let sweep = Sweep::load_with(Path::new(&path), false).unwrap();
    let axes = optimised::push_axes(&sweep).unwrap();
    assert_eq!(report.directions.len(), directions);
    for d in &report.directions {
        // Volts without a current limit, currents with one.
        let witness = if d.witness_v.is_empty() {
            &d.witness_a
        } else {
            &d.witness_v
        };
        assert_eq!(witness.len(), report.settings.pieces);
        let at = |f: f64, w: &[[f64; 3]]| replayed(&sweep, d.azimuth_deg, f, w, &report.settings);
        let tag = format!("{name}: {} deg", d.azimuth_deg);
        assert_eq!(at(d.optimised_n, witness), Ending::Completed, "{tag}");
        let (_, trial) = axes
            .directions
            .iter()
            .find(|(a, _)| (a - d.azimuth_deg).abs() < 1e-9)
            .unwrap();
        let scene_at = |f: f64| sweep.scene_with(trial, Some(f));
        let search = Search {
            scene_at: &scene_at,
            settings: report.settings,
            azimuth_deg: d.azimuth_deg,
            duration_s: report.duration_s,
            push: axes.push,
            tried: None,
        };
        let less = 0.98 * d.optimised_n;
        let near = search.witness_near(less, witness).unwrap();
        let near = near.unwrap_or_else(|| panic!("{tag}: no history found at {less} N"));
        assert_eq!(at(less, &near), Ending::Completed, "{tag}, {less} N");
    }
}

#[test]
fn the_shipped_limits_hold_every_witness_at_the_limit_less_two_per_cent() {
    shipped_limits_hold("push-limit", "push-limit", 24);
    shipped_limits_hold("push-limit-10a", "push-limit-10a", 8);
}

#[test]
fn every_shipped_sweep_loads_with_its_reference() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sweeps");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if let Err(e) = Sweep::load(&path) {
            panic!("{}: {e}", path.display());
        }
    }
}

#[test]
fn a_reference_of_another_push_is_refused_with_its_field() {
    let dir = crate::common::scratch("limit-reference");
    let root = env!("CARGO_MANIFEST_DIR");
    let sweep = format!(
        "(\n    scene: \"{root}/scenes/push-once.ron\",\n    limit: (path: \"disturbances[0].force.magnitude\", low: 0.0, high: 30.0, tolerance: 0.1),\n    reference: \"{root}/assets/limits/push-limit.json\",\n    axes: [(path: \"disturbances[0].force.azimuth_deg\", values: List([0.0, 7.0]))],\n)\n"
    );
    let path = dir.join("other.ron");
    std::fs::write(&path, sweep).unwrap();
    let message = Sweep::load(&path).err().expect("refused").to_string();
    assert!(message.contains("other.ron:4"), "{message}");
    assert!(message.contains("`reference`"), "{message}");
    assert!(
        message.contains("no limit for the direction 7 deg"),
        "{message}"
    );
}

#[test]
fn the_limit_command_refuses_bad_input_with_exit_2() {
    use crate::common::{assert_bad_input, cubli, scratch};
    let out = scratch("limit-cli").join("limit.json");
    let out = out.to_str().unwrap();
    let sweep = "scenes/sweeps/push-limit.ron";
    assert_bad_input(
        &cubli(&["limit", sweep, "--directions", "7", "--out", out]),
        &["--directions", "7 is not a direction"],
    );
    assert_bad_input(
        &cubli(&[
            "limit",
            "scenes/sweeps/region-of-attraction.ron",
            "--out",
            out,
        ]),
        &[
            "region-of-attraction.ron",
            "`limit`",
            "limit sweep over a push",
        ],
    );
    assert_bad_input(&cubli(&["limit", sweep, "--pieces", "0"]), &["--pieces"]);
    // An output folder that does not exist is refused before the search.
    let missing = scratch("limit-cli").join("missing/limit.json");
    assert_bad_input(
        &cubli(&["limit", sweep, "--out", missing.to_str().unwrap()]),
        &["--out", "does not exist"],
    );
    // The sweep's own scene is an input: never overwritten.
    let before = std::fs::read_to_string("scenes/push-once.ron").unwrap();
    assert_bad_input(
        &cubli(&[
            "limit",
            sweep,
            "--directions",
            "0",
            "--out",
            "scenes/push-once.ron",
        ]),
        &["--out", "refusing to overwrite"],
    );
    assert_eq!(
        std::fs::read_to_string("scenes/push-once.ron").unwrap(),
        before
    );
    assert!(!Path::new(out).exists());
}

#[test]
fn a_limit_search_that_would_not_end_or_records_what_did_not_run_is_refused() {
    use crate::common::{assert_bad_input, cubli, scratch};
    let dir = scratch("limit-bounded");
    let out = dir.join("limit.json");
    let out = out.to_str().unwrap();
    let sweep = "scenes/sweeps/push-limit.ron";
    let cases: [(&[&str], &[&str]); 4] = [
        (
            &["--piece-ms", "0.3"],
            &[
                "--piece-ms",
                "whole number of the scene's steps",
                "1 ms or 2 ms",
            ],
        ),
        (
            &["--piece-ms", "1e300"],
            &["--pieces", "past the end of the scene"],
        ),
        (
            &["--pieces", "1000000000"],
            &["--pieces", "past the end of the scene"],
        ),
        (
            &["--tolerance", "1e-300"],
            &["refusing to start", "--allow-large"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec!["limit", sweep, "--out", out];
        all.extend_from_slice(args);
        assert_bad_input(&cubli(&all), needles);
        assert!(!Path::new(out).exists(), "{args:?}: nothing written");
    }
}

#[test]
fn a_limit_search_goes_on_from_its_file_and_never_replaces_it_with_less() {
    use crate::common::{assert_bad_input, cubli, scratch, text};
    let dir = scratch("limit-resume");
    let out = dir.join("limit.json");
    let out_arg = out.to_str().unwrap();
    let coarse = [
        "--pieces",
        "10",
        "--piece-ms",
        "30",
        "--starts",
        "1",
        "--iterations",
        "5",
        "--tolerance",
        "1",
    ];
    let search = |directions: &str| {
        let mut args = vec![
            "limit",
            "scenes/sweeps/push-limit.ron",
            "--out",
            out_arg,
            "--directions",
            directions,
        ];
        args.extend_from_slice(&coarse);
        cubli(&args)
    };
    let o = search("0");
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("limit of scenes/sweeps/push-limit.ron: 1 directions"),
        "{err}"
    );
    assert!(err.contains("      0 deg:"), "a line per direction: {err}");
    let first: LimitReport = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(first.directions.len(), 1);
    assert!(
        first.basis.contains_key("params.v_max"),
        "{:?}",
        first.basis
    );
    // A second direction: the first is kept as found, not searched again.
    let o = search("0,30");
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("1 directions to search, 1 kept"), "{err}");
    let both: LimitReport = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let azimuths: Vec<f64> = both.directions.iter().map(|d| d.azimuth_deg).collect();
    assert_eq!(azimuths, vec![0.0, 30.0]);
    assert_eq!(
        both.directions[0].evaluations,
        first.directions[0].evaluations
    );
    assert_eq!(
        both.directions[0].optimised_n,
        first.directions[0].optimised_n
    );
    // Other settings never replace it, and it is left as it was.
    let before = std::fs::read(&out).unwrap();
    assert_bad_input(
        &cubli(&[
            "limit",
            "scenes/sweeps/push-limit.ron",
            "--out",
            out_arg,
            "--directions",
            "0",
        ]),
        &["--out", "other settings", "choose another file"],
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn a_reference_that_does_not_describe_its_sweep_is_refused_with_its_field() {
    let dir = crate::common::scratch("limit-reference-basis");
    let root = env!("CARGO_MANIFEST_DIR");
    let shipped: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{root}/assets/limits/push-limit.json")).unwrap(),
    )
    .unwrap();
    let sweep = |name: &str, scene: &str, reference: &str| {
        let path = dir.join(name);
        std::fs::write(
            &path,
            format!(
                "(\n    scene: \"{root}/scenes/{scene}\",\n    limit: (path: \"disturbances[0].force.magnitude\", low: 0.0, high: 30.0, tolerance: 0.1),\n    reference: \"{reference}\",\n    axes: [(path: \"disturbances[0].force.azimuth_deg\", values: Range(from: 0.0, to: 345.0, count: 24))],\n)\n"
            ),
        )
        .unwrap();
        path
    };
    let refused = |path: &Path, needles: &[&str]| {
        let message = Sweep::load(path).err().expect("refused").to_string();
        assert!(message.contains("`reference`"), "{message}");
        for n in needles {
            assert!(message.contains(n), "expected {n:?} in {message}");
        }
    };
    // The 10 A limits for the 24 V sweep.
    let p = sweep(
        "24v.ron",
        "push-once.ron",
        &format!("{root}/assets/limits/push-limit-10a.json"),
    );
    refused(&p, &["does not describe this sweep", "params.i_max"]);
    // The 24 V limits for a push of another duration.
    let other = std::fs::read_to_string(format!("{root}/scenes/push-once.ron"))
        .unwrap()
        .replace(
            "Push(start: 1.0, duration: 0.1,",
            "Push(start: 1.0, duration: 0.05,",
        );
    std::fs::write(dir.join("short.ron"), other).unwrap();
    let path = dir.join("short-sweep.ron");
    std::fs::write(
        &path,
        std::fs::read_to_string(sweep("x.ron", "push-once.ron", "r.json"))
            .unwrap()
            .replace(&format!("{root}/scenes/push-once.ron"), "short.ron")
            .replace("r.json", &format!("{root}/assets/limits/push-limit.json")),
    )
    .unwrap();
    refused(&path, &["disturbances[0].duration"]);
    // Limits that are no push, a direction twice, no basis at all.
    let edited = |name: &str, edit: &dyn Fn(&mut serde_json::Value)| {
        let mut r = shipped.clone();
        edit(&mut r);
        let file = dir.join(format!("{name}.json"));
        std::fs::write(&file, r.to_string()).unwrap();
        sweep(
            &format!("{name}.ron"),
            "push-once.ron",
            file.to_str().unwrap(),
        )
    };
    refused(
        &edited("negative", &|r| {
            r["directions"][3]["optimised_n"] = (-2.0).into()
        }),
        &["directions[3].optimised_n", "above 0 N"],
    );
    refused(
        &edited("twice", &|r| {
            let first = r["directions"][0].clone();
            r["directions"].as_array_mut().unwrap().push(first)
        }),
        &["directions[24].azimuth_deg", "listed twice"],
    );
    refused(
        &edited("unsaid", &|r| {
            r.as_object_mut().unwrap().remove("basis");
        }),
        &["does not say what it was computed for"],
    );
}
