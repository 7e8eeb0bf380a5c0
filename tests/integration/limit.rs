//! The optimised capture limit held to the simulation: a witness (the voltage history the
//! search found) replayed open loop through the rig every run uses, on the exact plant, keeps
//! the cube up; and the limits shipped in assets/ still hold.

use std::path::Path;

use cubli::experiment::limit::{self, LimitReport, LimitSettings, Search};
use cubli::experiment::sweep::Sweep;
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
    let axes = limit::push_axes(sweep).unwrap();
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
    let axes = limit::push_axes(&sweep).unwrap();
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
    let axes = limit::push_axes(&sweep).unwrap();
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
