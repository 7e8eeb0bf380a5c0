//! The drivers' modes and a controller's own signals: the motor law of each mode against its
//! closed form, a peer's channels in every output, and the example firmware that reads counts.

use std::path::Path;

use cubli::control::{Command, Controller, DriveMode, Drivers};
use cubli::experiment::{RunRequest, Swapped, run_scene_with};
use cubli::model::CubeState;
use cubli::sim::Trajectory;
use nalgebra::Vector3;

use crate::common::{cubli, scratch, text, write_scene};

/// Constant volts with fixed driver modes.
struct Modes {
    volts: f64,
    modes: [DriveMode; 3],
}

impl Controller for Modes {
    fn name(&self) -> &'static str {
        "modes"
    }
    fn update(&mut self, _measured: &CubeState, _dt: f64) -> Command {
        Command::Volts(Vector3::repeat(self.volts))
    }
    fn drivers(&self) -> Drivers {
        Drivers {
            modes: self.modes,
            brake: [0.0; 3],
        }
    }
}

/// Held still, a wheel obeys Iw Omega' = Kt i: coasting (below the supply's back-EMF) it keeps
/// its speed; shorted, Omega = Omega0 exp(-t / tau_m) with tau_m = Rm Iw / (Kt Kb); driven at V,
/// Omega = V / Kb + (Omega0 - V / Kb) exp(-t / tau_m); coasting above the supply's back-EMF,
/// the diodes brake it toward v_max / Kb on the same time constant. The plant's explicit step
/// is within t dt / (2 tau_m^2) of the exponential, relatively.
#[test]
fn each_drive_mode_follows_the_motor_law_s_closed_form() {
    let text = "(plant: Exact, duration: 0.5, initial: (held_s: 1.0, wheel_speeds: (300.0, 300.0, 300.0)))";
    let scene = cubli::scene::parse(text, "modes.ron").unwrap();
    let p = scene.truth().params;
    let tau = p.rm * p.iw / (p.kt * p.kb);
    let volts = 6.0;
    let run = |modes, start: f64| {
        let text = text.replace("300.0, 300.0, 300.0", &format!("{start}, {start}, {start}"));
        let scene = cubli::scene::parse(&text, "modes.ron").unwrap();
        let mut traj = Trajectory::default();
        let controller = Box::new(Modes { volts, modes });
        run_scene_with(
            &scene,
            &RunRequest::default(),
            Some(Swapped::from(controller as Box<dyn Controller>)),
            &mut [&mut traj],
        )
        .unwrap();
        traj
    };
    let exp = |t: f64, from: f64, to: f64| to + (from - to) * (-t / tau).exp();
    let check = |traj: &Trajectory, j: usize, expected: &dyn Fn(f64) -> f64, what: &str| {
        for r in &traj.records {
            let (t, got) = (r.state.t, r.state.wheel_speed[j]);
            let scale = expected(0.0).abs().max(1.0);
            let bound = t * 0.001 / (2.0 * tau * tau) * scale + 1e-9;
            assert!(
                (got - expected(t)).abs() <= bound,
                "{what} at {t} s: {got} rad/s against {}",
                expected(t)
            );
        }
    };
    let traj = run(
        [DriveMode::Coast, DriveMode::Short, DriveMode::Drive],
        300.0,
    );
    check(&traj, 0, &|_| 300.0, "coasting");
    check(&traj, 1, &|t| exp(t, 300.0, 0.0), "shorted");
    check(&traj, 2, &|t| exp(t, 300.0, volts / p.kb), "driven");
    let last = traj.records.last().unwrap();
    assert_eq!(
        last.modes,
        [DriveMode::Coast, DriveMode::Short, DriveMode::Drive]
    );
    assert_eq!((last.motor.current[0], last.motor.volts[0]), (0.0, 0.0));
    // Above the supply's back-EMF the bridge's diodes conduct.
    let fast = 1.5 * p.v_max / p.kb;
    let traj = run([DriveMode::Coast; 3], fast);
    check(
        &traj,
        0,
        &|t| exp(t, fast, p.v_max / p.kb),
        "coasting above the supply",
    );
}

/// The example firmware (crates/cubli-protocol/clients/counts_client.py) reads the MPU6050's
/// and the encoders' counts of scenes/hobby-cube.ron, calibrates while held, estimates, and
/// balances; its channels are in the CSV, `--json` and the recording. A firmware that lets
/// its drivers coast when a command saturates falls from 6 deg where one that clamps holds.
#[test]
fn the_example_firmware_balances_the_hobby_cube_from_its_counts() {
    let dir = scratch("counts-client");
    let root = env!("CARGO_MANIFEST_DIR");
    let client = format!("python3 {root}/crates/cubli-protocol/clients/counts_client.py");
    let scene = format!("{root}/scenes/hobby-cube.ron");
    let csv = dir.join("firmware.csv");
    let save = dir.join("firmware.rrd");
    let run = |start: &str, coast: bool, outputs: &[&str]| {
        let mut args = vec![
            "run",
            &scene,
            "--json",
            "--set",
            "initial.held_s=1.0",
            "--set",
            start,
            "--controller-process",
            &client,
            "--input",
            "counts",
        ];
        args.extend_from_slice(outputs);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_cubli"))
            .args(&args)
            .env("COAST_WHEN_SATURATED", if coast { "1" } else { "0" })
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o).1);
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let json = run(
        "initial.attitude_deg=(2.0, -1.5, 0.0)",
        false,
        &[
            "--csv",
            csv.to_str().unwrap(),
            "--save",
            save.to_str().unwrap(),
        ],
    );
    assert_eq!(json["success"], true, "{json}");
    let signals = json["signals"].as_array().unwrap();
    let names: Vec<&str> = signals
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "alpha_est",
            "beta_est",
            "bias_x",
            "bias_y",
            "bias_z",
            "duty_A",
            "duty_B",
            "duty_C"
        ]
    );
    let duty = &signals[5];
    assert!(duty["max"].as_f64().unwrap() <= 255.0 && duty["min"].as_f64().unwrap() >= -255.0);
    assert_eq!(duty["nan"], 0);
    // Its estimate, recorded beside the true attitude, follows it once let go: off by a steady
    // angle (the MPU6050's zero-g offset, up to 0.4 deg, which no calibration on a held cube
    // at an unknown tilt removes), never by more than 1 deg, and steady within 0.15 deg.
    let rows = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let errors: Vec<f64> = (rows.lines().skip(2001).step_by(50))
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            (v[col("alpha_est")] - v[col("alpha")]).to_degrees()
        })
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean.abs() < 1.0, "the estimate is off by {mean} deg");
    for e in &errors {
        assert!(
            (e - mean).abs() < 0.15,
            "{e} deg off, against {mean} deg on average"
        );
    }
    let entities = crate::recording::read_back(&save);
    for path in ["plots/signals/duty_A", "plots/attitude/signals/alpha_est"] {
        assert!(
            entities.contains_key(path),
            "{path} in {:?}",
            entities.keys()
        );
    }
    let est = crate::recording::scalars(&entities["plots/attitude/signals/alpha_est"]);
    let last = est.last().unwrap();
    assert!(last.1[0].abs() < 1.0, "deg: {:?}", last);
    // Coasting when saturated loses the torque when it is needed most.
    let start = "initial.attitude_deg=(6.0, 0.0, 0.0)";
    assert_eq!(run(start, false, &["--no-rerun"])["success"], true);
    let coasting = run(start, true, &["--no-rerun"]);
    assert_eq!(coasting["ending"], "fell", "{coasting}");
}

/// A peer whose ready frame names channels that cannot be recorded, or that engages a brake
/// the scene does not have, ends the run with a message; a NaN value is recorded and counted.
#[test]
fn a_peer_s_channels_and_commands_are_checked() {
    let dir = scratch("peer-channels");
    let scene = write_scene(&dir, "short.ron", "(plant: Exact, duration: 0.02)");
    let ready = |names: &[&str]| {
        let mut body = format!("b = struct.pack('<BBIB', 0, 0, 0, {})\n", names.len());
        for n in names {
            body += &format!("b += bytes([{}]) + b'{n}' + bytes([0])\n", n.len());
        }
        body
    };
    let peer = |name: &str, names: &[&str], reply: &str| {
        let body = format!(
            "import struct\n{}while True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, b)\n    else:\n        send(0x82, seq, {reply})",
            ready(names)
        );
        crate::pil::peer(&dir, name, &body)
    };
    let run = |command: &str| {
        let o = cubli(&[
            "run",
            &scene,
            "--no-rerun",
            "--json",
            "--controller-process",
            command,
        ]);
        (o.status.code(), text(&o))
    };
    let zero = "struct.pack('<B6fI', 0, 0, 0, 0, 0, 0, 0, 0)";
    let many: Vec<String> = (0..17).map(|k| format!("c{k}")).collect();
    let many: Vec<&str> = many.iter().map(String::as_str).collect();
    for (what, names, needle) in [
        (
            "twice",
            vec!["x", "y", "x"],
            "names channel 2, which cannot be recorded: its name repeats channel 0's",
        ),
        ("many", many, "17 channels named; at most 16"),
        ("comma", vec!["a,b"], "its name holds byte 0x2c"),
    ] {
        let (code, (_, err)) = run(&peer(what, &names, zero));
        assert_eq!(code, Some(1), "{what}: {err}");
        assert!(err.contains(needle), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
    // Values NaN, then 1.5: recorded as they came, counted.
    let nan =
        "struct.pack('<B6fI2f', 8, 0, 0, 0, 0, 0, 0, 0, float('nan') if seq % 2 else 1.5, 2.0)";
    let (code, (out, err)) = run(&peer("nan", &["u", "v"], nan));
    assert_eq!(code, Some(0), "{err}");
    let json: serde_json::Value = serde_json::from_str(&out).unwrap();
    let u = &json["signals"][0];
    assert_eq!(
        (u["name"].as_str(), u["max"].as_f64()),
        (Some("u"), Some(1.5))
    );
    assert!(u["nan"].as_u64().unwrap() >= 10, "{u}");
    assert_eq!(json["signals"][1]["nan"], 0);
    // A brake on a cube without brakes.
    let brake = "struct.pack('<B6fI3B3f', 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0, 1.0, 0.0)";
    let (code, (_, err)) = run(&peer("brake", &[], brake));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("engages wheel B's brake (1 N m), but the scene has no brakes"),
        "{err}"
    );
    assert!(Path::new(&scene).exists());
}

/// `params.r_battery` sags the supply with the drivers' current: held still, the wheels at rest
/// and every driver at full duty draw P = 3 v_max^2 / Rm over the first step, so the next
/// step's bus is the root of V^2 - v_max V + R P = 0; as the wheels reach their no-load speed
/// the current and the sag vanish. Without it the bus is v_max throughout.
#[test]
fn the_battery_sags_with_the_drivers_current() {
    let text = "(plant: Exact, duration: 10.0, initial: (held_s: 20.0), params: (r_battery: 0.01))";
    let run = |text: &str| {
        let scene = cubli::scene::parse(text, "sag.ron").unwrap();
        let mut traj = Trajectory::default();
        let controller = Box::new(Modes {
            volts: 1000.0,
            modes: [DriveMode::Drive; 3],
        });
        run_scene_with(
            &scene,
            &RunRequest::default(),
            Some(Swapped::from(controller as Box<dyn Controller>)),
            &mut [&mut traj],
        )
        .unwrap();
        (scene.truth().params, traj)
    };
    let (p, sagging) = run(text);
    let power = 3.0 * p.v_max * p.v_max / p.rm;
    let root = 0.5 * (p.v_max + (p.v_max * p.v_max - 4.0 * p.r_battery * power).sqrt());
    assert!(root < 0.95 * p.v_max, "{root} V: a sag worth testing");
    let r = &sagging.records;
    assert_eq!(r[0].motor.volts, Vector3::repeat(p.v_max));
    assert!(
        (r[1].motor.volts.x - root).abs() < 1e-9,
        "{} V against {root} V",
        r[1].motor.volts.x
    );
    let last = r.last().unwrap();
    assert!(
        (p.v_max - last.motor.volts.x) / p.v_max < 1e-3,
        "{} V at the end",
        last.motor.volts.x
    );
    let (_, stiff) = run(&text.replace("r_battery: 0.01", "r_battery: 0.0"));
    assert!(stiff.records.iter().all(|r| r.motor.volts.x == p.v_max));
    // The sagging wheels lag the stiff supply's.
    assert!(r[200].state.wheel_speed.x < stiff.records[200].state.wheel_speed.x);
}
