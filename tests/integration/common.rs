//! Helpers shared by the test modules.

use cubli::model::{CubeState, Model, frames};
use cubli::plant::{self, Plant, PlantConfig, PlantKind};
use cubli::scene::{self, Scene};
use nalgebra::Vector3;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `scene` on `plant` with `observers` watching; how it ended.
pub fn run_on(
    scene: &Scene,
    plant: PlantKind,
    observers: &mut [&mut dyn cubli::sim::Observer],
) -> cubli::sim::Outcome {
    let request = cubli::experiment::rig::RigRequest {
        plant: Some(plant),
        ..Default::default()
    };
    let mut rig = cubli::experiment::rig::build(scene, &request).unwrap();
    cubli::sim::run(&mut rig, observers).unwrap()
}

/// A state at rest-free initial conditions from attitude angles in degrees.
pub fn initial(angles_deg: [f64; 3], omega: [f64; 3], wheel_speed: [f64; 3]) -> CubeState {
    let a = Vector3::new(
        frames::to_rad(angles_deg[0]),
        frames::to_rad(angles_deg[1]),
        frames::to_rad(angles_deg[2]),
    );
    CubeState {
        t: 0.0,
        q: frames::quat_from_angles(&a),
        omega: Vector3::from(omega),
        wheel_speed: Vector3::from(wheel_speed),
        wheel_angle: Vector3::zeros(),
        ..CubeState::upright()
    }
}

pub fn config(model: &Model, initial: CubeState, dt: f64, substeps: usize) -> PlantConfig {
    PlantConfig {
        model: model.clone(),
        initial,
        support: Default::default(),
        dt,
        substeps,
    }
}

pub fn build(kind: PlantKind, config: &PlantConfig) -> Box<dyn Plant> {
    plant::build(kind, config).expect("default parameters build every plant")
}

/// Runs `steps` steps of constant volts and returns every state, the initial one first.
pub fn run(plant: &mut dyn Plant, steps: usize, volts: Vector3<f64>) -> Vec<CubeState> {
    let mut out = vec![plant.state()];
    for _ in 0..steps {
        plant.step_volts(&volts);
        out.push(plant.state());
    }
    out
}

/// Largest angle between the attitudes of two trajectories, degrees.
pub fn max_attitude_difference_deg(a: &[CubeState], b: &[CubeState]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| frames::to_deg(x.q.angle_to(&y.q)))
        .fold(0.0, f64::max)
}

/// Runs the cubli binary from the project folder.
pub fn cubli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cubli"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A fresh scratch folder under the target directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn write_scene(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path.display().to_string()
}

pub fn assert_bad_input(o: &Output, needles: &[&str]) {
    let (out, err) = text(o);
    assert_eq!(o.status.code(), Some(2), "stdout {out}\nstderr {err}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err:?}");
    }
}

/// Writes each case (file name, text, needles) into `dir` and checks that `command`, with
/// `FILE` replaced by the case's path, refuses it as bad input naming every needle.
pub fn assert_rejected(dir: &Path, command: &[&str], cases: &[(&str, &str, Vec<&str>)]) {
    for (name, body, needles) in cases {
        let file = write_scene(dir, name, body);
        let args: Vec<&str> = command
            .iter()
            .map(|a| if *a == "FILE" { file.as_str() } else { a })
            .collect();
        assert_bad_input(&cubli(&args), needles);
    }
}

/// Checks that the scene parser refuses each case (file name, text, needles) with a message
/// naming every needle: the same text `cubli check` prints before it exits with 2.
pub fn assert_scene_rejected(cases: &[(&str, &str, Vec<&str>)]) {
    for (name, body, needles) in cases {
        let message = match cubli::scene::parse(body, name) {
            Ok(_) => panic!("{name}: accepted"),
            Err(e) => e.to_string(),
        };
        for n in needles {
            assert!(message.contains(n), "{name}: expected {n:?} in {message:?}");
        }
    }
}

/// Names of the unfinished (temporary) output files in `dir`.
pub fn partials(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".partial"))
                .collect()
        })
        .unwrap_or_default()
}

/// Starts the cubli binary from the project folder with piped output.
pub fn spawn_cubli(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_cubli"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Waits for `child` at most `limit`; kills it and fails the test if it is still running.
pub fn finish_within(mut child: Child, limit: Duration) -> (i32, String, String) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let (mut out, mut err) = (String::new(), String::new());
            child
                .stdout
                .take()
                .unwrap()
                .read_to_string(&mut out)
                .unwrap();
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code().unwrap_or(-1), out, err);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("the command still ran after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A shipped scene, with `precision: F32` added when `f32`, lasting `duration` s if given.
pub fn shipped_for(name: &str, f32: bool, duration: Option<f64>) -> Scene {
    let path = format!("{}/scenes/{name}.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let text = if f32 {
        let at = text
            .find("\n(\n")
            .expect("a scene opens with a lone parenthesis")
            + 3;
        format!("{}    precision: F32,\n{}", &text[..at], &text[at..])
    } else {
        text
    };
    scene::parse_with(&text, &path, duration).unwrap()
}
