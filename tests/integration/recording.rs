//! The Rerun recording, read back as a user's viewer would read it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use crate::common::scratch;

use cubli::experiment::{RecordingRequest, RunRequest, run_scene};
use cubli::model::frames;
use cubli::plant::PlantKind;
use cubli::record::viewer::verify_rrd;
use cubli::scene;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_log_types::LogMsg;
use rerun::log::Chunk;

/// Per entity of the recording store (not the layout): temporal rows and the chunks.
pub(crate) fn read_back(path: &Path) -> BTreeMap<String, Vec<Chunk>> {
    let mut out: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    let reader = BufReader::new(File::open(path).unwrap());
    for msg in DecoderApp::decode_lazy(reader) {
        if let LogMsg::ArrowMsg(store, arrow) = msg.expect("the file decodes") {
            if !store.is_recording() {
                continue;
            }
            let chunk = Chunk::from_arrow_msg(&arrow).expect("a valid chunk");
            let path = chunk
                .entity_path()
                .to_string()
                .trim_start_matches('/')
                .to_string();
            out.entry(path).or_default().push(chunk);
        }
    }
    out
}

fn temporal_rows(chunks: &[Chunk]) -> usize {
    chunks
        .iter()
        .filter(|c| !c.is_static())
        .map(|c| c.num_rows())
        .sum()
}

/// Scalars of an entity in row order of the `step` timeline: (step, values).
pub(crate) fn scalars(chunks: &[Chunk]) -> Vec<(i64, Vec<f64>)> {
    let component = rerun::Scalars::descriptor_scalars().component;
    let mut rows = Vec::new();
    for c in chunks.iter().filter(|c| !c.is_static()) {
        let steps = c
            .timelines()
            .get(&rerun::TimelineName::from("step"))
            .expect("rows carry the step timeline")
            .times_raw()
            .to_vec();
        for (step, values) in steps.into_iter().zip(c.iter_slices::<f64>(component)) {
            rows.push((step, values.to_vec()));
        }
    }
    rows.sort_by_key(|r| r.0);
    rows
}

#[test]
fn a_recorded_run_reads_back_with_its_entities_rows_and_values() {
    let dir = scratch("rrd");
    let save = dir.join("balance.rrd");
    let csv = dir.join("balance.csv");
    let scene =
        scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper-balance.ron"))
            .unwrap();
    let request = RunRequest {
        duration: Some(0.25),
        csv: Some(csv.clone()),
        recording: Some(RecordingRequest {
            ghost: Some(PlantKind::Exact),
            ..RecordingRequest::file(&save)
        }),
        ..RunRequest::default()
    };
    let report = run_scene(&scene, &request).unwrap();
    assert_eq!(report.recording.as_deref(), Some(save.as_path()));
    assert!(crate::common::partials(&dir).is_empty());
    let entities = read_back(&save);
    for path in [
        "world/cube",
        "world/cube/body",
        "world/cube/wheel_A/rotor",
        "world/cube/wheel_C/rotor/marker",
        "world/cube/motor_torque",
        "world/gravity",
        "world/floor",
        "world/ghost_exact",
        "plots/attitude/angle",
        "plots/attitude/tilt",
        "plots/wheels/speed",
        "plots/motors/voltage",
        "plots/motors/current",
        "plots/controller/kp",
        "plots/invariants/energy",
        "plots/difference/exact",
        "events",
    ] {
        assert!(
            entities.contains_key(path),
            "{path} missing; have {:?}",
            entities.keys()
        );
    }
    // 250 steps and the final state: 251 rows per series and per transform.
    for path in [
        "plots/attitude/angle",
        "plots/wheels/speed",
        "world/cube",
        "world/cube/wheel_B/rotor",
    ] {
        assert_eq!(temporal_rows(&entities[path]), 251, "{path}");
    }
    // Values against the simulation's own trajectory (the CSV of the same run).
    let body = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = body
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let angles = scalars(&entities["plots/attitude/angle"]);
    let wheels = scalars(&entities["plots/wheels/speed"]);
    let volts = scalars(&entities["plots/motors/voltage"]);
    assert_eq!(angles.len(), rows.len());
    for k in [0, 1, 100, 250] {
        assert_eq!(angles[k].0, k as i64);
        for i in 0..3 {
            assert!((angles[k].1[i] - frames::to_deg(rows[k][14 + i])).abs() < 1e-9);
            let rpm = rows[k][8 + i] * 60.0 / std::f64::consts::TAU;
            assert!((wheels[k].1[i] - rpm).abs() < 1e-9);
            assert!((volts[k].1[i] - rows[k][17 + i]).abs() < 1e-12);
        }
    }
    // The ghost runs the same voltages on the exact model: it stays close to the engine.
    let diff = scalars(&entities["plots/difference/exact"]);
    let worst = diff.iter().map(|r| r.1[0]).fold(0.0, f64::max);
    assert!(
        worst > 0.0 && worst < 0.1,
        "attitude difference from the ghost {worst} deg"
    );
    assert!(verify_rrd(&save).unwrap() > 10);
}

/// Records the embedded default scene for `duration` s, every `log_every`-th step, to `save`.
fn record_default_scene(save: &Path, duration: f64, log_every: u64) {
    let scene = scene::load_or_default(None).unwrap();
    let request = RunRequest {
        duration: Some(duration),
        recording: Some(RecordingRequest {
            log_every,
            ..RecordingRequest::file(save)
        }),
        ..RunRequest::default()
    };
    run_scene(&scene, &request).unwrap();
}

#[test]
fn log_every_thins_the_rows() {
    let dir = scratch("thin");
    let save = dir.join("thin.rrd");
    record_default_scene(&save, 0.1, 10);
    let entities = read_back(&save);
    assert_eq!(temporal_rows(&entities["plots/attitude/tilt"]), 11);
    assert!(!entities.contains_key("world/ghost_exact"));
}

#[test]
fn a_truncated_recording_fails_verification() {
    let dir = scratch("truncated");
    let save = dir.join("full.rrd");
    record_default_scene(&save, 0.05, 1);
    let bytes = std::fs::read(&save).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert!(verify_rrd(&save).is_ok());
    assert!(verify_rrd(&cut).is_err());
}

/// Runs `scene` recording every step to `save`, no ghost.
fn record_scene(scene: &scene::Scene, save: &Path) {
    let request = RunRequest {
        recording: Some(RecordingRequest::file(save)),
        ..RunRequest::default()
    };
    run_scene(scene, &request).unwrap();
}

/// Texts of the `events` entity, in order.
fn event_texts(chunks: &[Chunk]) -> Vec<String> {
    let component = rerun::TextLog::descriptor_text().component;
    let mut out = Vec::new();
    for c in chunks.iter().filter(|c| !c.is_static()) {
        for texts in c.iter_slices::<String>(component) {
            out.extend(texts.iter().map(|t| t.to_string()));
        }
    }
    out
}

#[test]
fn disturbances_show_in_the_recording() {
    let dir = scratch("rrd-disturbances");
    let save = dir.join("pushed.rrd");
    let scene = scene::parse(
        "(\n  plant: Exact,\n  duration: 0.4,\n  initial: (attitude_deg: (0.5, 0.0, 0.0)),\n  sensor: (attitude: (noise: 0.05)),\n  disturbances: [\n    Push(start: 0.1, duration: 0.1, force: (1.0, 0.0, 0.0)),\n    Motor(wheel: B, start: 0.2, fault: Open),\n  ],\n)",
        "pushed",
    )
    .unwrap();
    record_scene(&scene, &save);
    let entities = read_back(&save);
    for path in [
        "world/cube/push",
        "world/cube/wheel_B/fault",
        "plots/attitude/measured",
    ] {
        assert!(entities.contains_key(path), "{path} missing");
    }
    let events = event_texts(&entities["events"]);
    for needle in [
        "push of 1.000 N for 0.1 s starts",
        "push of 1.000 N for 0.1 s ends",
        "motor B open circuit starts",
    ] {
        assert!(
            events.iter().any(|e| e.contains(needle)),
            "{needle} not in {events:?}"
        );
    }
    // The measured attitude differs from the true one by the noise, not more.
    let measured = scalars(&entities["plots/attitude/measured"]);
    let truth = scalars(&entities["plots/attitude/angle"]);
    let worst = measured
        .iter()
        .zip(&truth)
        .map(|(m, t)| (m.1[0] - t.1[0]).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.0 && worst < 0.5, "{worst} deg");
}

/// On the floor the cube's frame moves and the floor's contacts are drawn, row by row.
#[test]
fn a_floor_run_records_the_moving_cube_and_its_contacts() {
    let dir = scratch("rrd-floor");
    let save = dir.join("fall.rrd");
    let scene = scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/floor-fall.ron"
    )))
    .unwrap();
    record_scene(&scene, &save);
    let entities = read_back(&save);
    let rows = temporal_rows(&entities["world/cube"]);
    assert_eq!(rows, scene.steps() as usize + 1);
    assert_eq!(temporal_rows(&entities["world/contacts"]), rows);
    let translation = rerun::Transform3D::descriptor_translation().component;
    let moved: usize = entities["world/cube"]
        .iter()
        .filter(|c| !c.is_static())
        .map(|c| c.iter_slices::<[f32; 3]>(translation).count())
        .sum();
    assert_eq!(moved, rows, "every row of the cube carries its translation");
    let vectors = rerun::Arrows3D::descriptor_vectors().component;
    let per_row: Vec<usize> = entities["world/contacts"]
        .iter()
        .filter(|c| !c.is_static())
        .flat_map(|c| {
            c.iter_slices::<[f32; 3]>(vectors)
                .map(|v| v.len())
                .collect::<Vec<_>>()
        })
        .collect();
    eprintln!(
        "contact arrows per row: first {:?}, last {:?}",
        &per_row[..3],
        per_row.last()
    );
    assert_eq!(per_row.len(), rows);
    assert!(
        per_row.iter().any(|&n| n >= 4),
        "no face resting on four contacts"
    );
    // A static component hides the temporal one in the viewer: changing arrows keep their
    // vectors out of the static chunks.
    for path in ["world/contacts", "world/cube/motor_torque"] {
        let hidden = entities[path]
            .iter()
            .filter(|c| c.is_static())
            .any(|c| c.iter_slices::<[f32; 3]>(vectors).next().is_some());
        assert!(!hidden, "{path}: static vectors hide the recorded ones");
    }
}

/// With real sensing the estimate is a second cube, its error a series, the raw IMU series too.
#[test]
fn a_sensing_run_records_the_estimate_and_the_raw_readings() {
    let dir = scratch("rrd-sensing");
    let save = dir.join("sensing.rrd");
    let scene = scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/sensing-mahony.ron"
    )))
    .unwrap()
    .with_duration(0.2)
    .unwrap();
    record_scene(&scene, &save);
    let entities = read_back(&save);
    for path in [
        "world/ghost_estimate",
        "plots/difference/estimate",
        "plots/sensors/gyro",
        "plots/sensors/accel",
        "plots/attitude/measured",
    ] {
        assert!(entities.contains_key(path), "{path} missing");
    }
    // At rest-ish near upright the accelerometer reads about g.
    let accel = scalars(&entities["plots/sensors/accel"]);
    let first = &accel[1].1;
    let norm = (first[0] * first[0] + first[1] * first[1] + first[2] * first[2]).sqrt();
    assert!((norm - 9.81).abs() < 1.5, "specific force {norm} m/s^2");
}

/// A walk's recording draws the centre's track on the floor and has an event for each step.
#[test]
fn a_walk_records_its_track_and_its_steps() {
    let dir = scratch("rrd-walk");
    let save = dir.join("walk.rrd");
    let scene = scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/walk.ron"
    )))
    .unwrap();
    record_scene(&scene, &save);
    let entities = read_back(&save);
    let events = event_texts(&entities["events"]);
    let steps: Vec<&String> = events
        .iter()
        .filter(|e| e.contains(" done, the centre at"))
        .collect();
    assert_eq!(steps.len(), 4, "{events:?}");
    assert!(steps[3].contains("step 4 done"), "{steps:?}");
    // Drawn again at each step and at the end.
    assert_eq!(temporal_rows(&entities["world/track"]), 5);
}
