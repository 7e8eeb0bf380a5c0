//! Controllers outside the simulator through the step protocol: the firmware's code behind a
//! socket in this process, the firmware on the emulated STM32F405 (`CUBLI_FIRMWARE` names its
//! ELF; .ci/run builds it), a Python client over stdin and stdout; each against the simulator
//! running the same controller in f32 (`precision: F32`), column by column of the CSV.

use std::path::{Path, PathBuf};

use cubli::experiment::{self, RunRequest};
use cubli::link::{Remote, Telemetry};
use cubli::scene::Scene;

use super::common::{scratch, shipped_for};

/// The scenes of the equality check, with the duration each runs (push-recovery's first push
/// comes at 1 s and its second at 4 s, so it runs 4.5 s; push-catch's recovery law hands back
/// to the LQR within 1 s of its push at 0.5 s; the turn is half-way at 1.5 s, the host
/// streaming its heading to the board's LQR). The three with sensors send their counts:
/// the board runs the sensors' front end (one IMU; six fused by their intercept; one through a
/// push at 1 s).
const SCENES: [(&str, f64); 7] = [
    ("paper-balance", 1.0),
    ("turn", 1.5),
    ("push-recovery", 4.5),
    ("sensing-mahony", 1.0),
    ("push-catch", 1.5),
    ("sensing-multi-accel", 1.0),
    ("push-once-mahony", 1.5),
];

/// The CSV of `scene` run with `remote` as its controller (the simulator's own when `None`),
/// and the run's report.
fn csv_of(
    scene: &Scene,
    remote: Option<Remote>,
    dir: &Path,
    name: &str,
) -> (String, experiment::RunReport) {
    let path = dir.join(format!("{name}.csv"));
    let request = RunRequest {
        csv: Some(path.clone()),
        remote,
        ..RunRequest::default()
    };
    let report = experiment::run_scene(scene, &request).unwrap();
    (std::fs::read_to_string(&path).unwrap(), report)
}

/// The first line where two CSVs differ, and the columns that differ there.
/// The CSV's fixed columns only (the controller's channels follow them).
fn fixed_columns(csv: &str) -> String {
    let n = cubli::record::csv::COLUMNS.len();
    csv.lines()
        .map(|l| l.split(',').take(n).collect::<Vec<_>>().join(",") + "\n")
        .collect()
}

fn first_difference(a: &str, b: &str) -> Option<String> {
    let header: Vec<&str> = a.lines().next()?.split(',').collect();
    for (k, (x, y)) in a.lines().zip(b.lines()).enumerate() {
        if x != y {
            let cols: Vec<String> = x
                .split(',')
                .zip(y.split(','))
                .enumerate()
                .filter(|(_, (p, q))| p != q)
                .map(|(j, (p, q))| format!("{} {p} vs {q}", header[j]))
                .collect();
            return Some(format!("line {}: {}", k + 1, cols.join("; ")));
        }
    }
    (a.lines().count() != b.lines().count()).then(|| "lengths differ".into())
}

/// Runs every equality scene with `remote` and asserts each CSV equals the f32 simulation's.
fn assert_equal_to_f32(remote: Remote, tag: &str) {
    let dir = scratch(&format!("pil-{tag}"));
    for (name, duration) in SCENES {
        let f32 = shipped_for(name, true, Some(duration));
        let f64 = shipped_for(name, false, Some(duration));
        let (want, _) = csv_of(&f32, None, &dir, &format!("{tag}-{name}-sim"));
        let (got, report) = csv_of(
            &f64,
            Some(remote.clone()),
            &dir,
            &format!("{tag}-{name}-link"),
        );
        let link = report.link.expect("a link's counters");
        assert_eq!(
            link.steps as usize,
            want.lines().count() - 1,
            "{name}: one exchange per row"
        );
        assert_eq!((link.resent, link.refused), (0, 0), "{name}: {link}");
        let reads = if f64.spec().sensors.is_some() {
            cubli::link::StepInput::Counts
        } else {
            cubli::link::StepInput::State
        };
        assert_eq!(link.reads, reads, "{name}: what the steps carried");
        assert!(
            got == want,
            "{name} through {tag}: {}",
            first_difference(&want, &got).unwrap_or_default()
        );
    }
}

#[test]
fn the_firmware_code_in_process_equals_the_f32_simulation() {
    assert_equal_to_f32(Remote::InProcess(Telemetry::Asked), "in-process");
}

/// The firmware ELF `.ci/run` builds, if this run was given one.
fn firmware() -> Option<PathBuf> {
    let elf = std::env::var_os("CUBLI_FIRMWARE").map(PathBuf::from);
    if elf.is_none() {
        eprintln!("CUBLI_FIRMWARE is not set: the emulated board's tests are skipped");
    }
    elf
}

#[test]
fn the_emulated_board_equals_the_f32_simulation() {
    if let Some(elf) = firmware() {
        assert_equal_to_f32(Remote::Emulated(elf, Telemetry::Asked), "emulated");
    }
}

#[test]
fn the_emulated_board_starts_without_the_clock_tree_and_says_which_clock_it_reached() {
    let Some(elf) = firmware() else { return };
    // QEMU does not model the RCC: the PLL never says it locked, every wait on it ends, and
    // the board runs on (and reports) its 16 MHz internal oscillator.
    let elf = elf.display().to_string();
    let (code, out, err) = run_cubli(&["--duration", "0.01", "--json", "--pil", &elf], &[]);
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(json["link"]["clock_hz"], 16_000_000, "{out}");
    // Nor does its USART raise a transmit interrupt: the firmware finds that out at start and
    // sends by waiting on the line, and says so.
    assert_eq!(json["link"]["replies_by_interrupt"], false, "{out}");
    let (_, text, _) = run_cubli(&["--duration", "0.01", "--pil", &elf], &[]);
    assert!(
        text.contains("instructions per control step, emulated")
            && text.contains("its clock 16 MHz")
            && text.contains("its replies sent by waiting on the line"),
        "{text}"
    );
}

/// The reference client's command line.
fn pd_client() -> String {
    format!(
        "python3 {}/crates/cubli-protocol/clients/pd_client.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn the_python_reference_client_balances_the_paper_experiment() {
    let scene = shipped_for("paper-balance", false, None);
    let dir = scratch("pil-process");
    let (csv, report) = csv_of(
        &scene,
        Some(Remote::Process(pd_client(), cubli::link::StepInput::State)),
        &dir,
        "pd",
    );
    assert!(report.verdict.success, "{}", report.verdict.reason);
    assert_eq!(csv.lines().count(), 1002);
    let link = report.link.unwrap();
    assert_eq!((link.steps, link.resent, link.refused), (1001, 0, 0));
}

/// A peer written in Python from `body` (after the reference client's framing functions).
pub(crate) fn peer(dir: &Path, name: &str, body: &str) -> String {
    let client = std::fs::read_to_string(format!(
        "{}/crates/cubli-protocol/clients/pd_client.py",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let framing = &client[..client.find("drive, volts, torque").unwrap()];
    let path = dir.join(format!("{name}.py"));
    std::fs::write(&path, format!("{framing}\n{body}\n")).unwrap();
    format!("python3 {}", path.display())
}

/// Runs the binary on paper-balance with `args`; (exit code, stdout, stderr).
fn run_cubli(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cubli"))
        .args(["run", "--no-rerun"])
        .args(args)
        .envs(env.iter().copied())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (
        out.status.code().unwrap_or(-1),
        text(&out.stdout),
        text(&out.stderr),
    )
}

#[test]
fn faults_of_the_peer_end_the_run_with_one_message_and_keep_the_rows() {
    let dir = scratch("pil-faults");
    // Answers the configuration, then only the first 40 steps, then is silent.
    let silent = peer(
        &dir,
        "silent",
        "n = 0\nwhile True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, bytes(7))\n    elif n < 40:\n        n += 1\n        send(0x82, seq, bytes(29))",
    );
    // Every reply damaged: its CRC wrong.
    let damaging = peer(
        &dir,
        "damaging",
        "import struct\nwhile True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, bytes(7))\n    else:\n        body = struct.pack('<BBHH', 3, 0x82, seq, 29) + bytes(29)\n        OUT.write(b'\\xb1\\xc0' + body + b'\\0\\0\\0\\0'); OUT.flush()",
    );
    // Another protocol version.
    let other = peer(
        &dir,
        "version",
        "import struct\nwhile True:\n    ok, kind, seq, p = read_frame()\n    send(0xE0, seq, struct.pack('<BBH', 2, 9, seq))",
    );
    // Whole frames of protocol version 4, CRC and all.
    let version4 = peer(
        &dir,
        "version4",
        "import struct, zlib\nwhile True:\n    ok, kind, seq, p = read_frame()\n    body = struct.pack('<BBHH', 4, 0x81, seq, 7) + bytes(7)\n    OUT.write(b'\\xb1\\xc0' + body + struct.pack('<I', zlib.crc32(body))); OUT.flush()",
    );
    // Noise, then sync words only: neither holds a frame, nor a version.
    let noise = peer(
        &dir,
        "noise",
        "import random, time\nrandom.seed(61)\nOUT.write(bytes(random.randrange(256) for _ in range(20000))); OUT.flush()\ntime.sleep(30)",
    );
    let syncs = peer(
        &dir,
        "syncs",
        "import time\nOUT.write(b'\\xb1\\xc0' * 3000); OUT.flush()\ntime.sleep(30)",
    );
    // Intact replies of 12 bytes.
    let short = peer(
        &dir,
        "short",
        "while True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, bytes(7))\n    else:\n        send(0x82, seq, bytes(12))",
    );
    let csv = dir.join("kept.csv");
    let csv_arg = csv.display().to_string();
    // A firmware as an output: the real one where there is one (a file that is none is refused
    // before any output is looked at).
    let elf = dir.join("board.elf");
    let image = match firmware() {
        Some(f) => std::fs::read(f).unwrap(),
        None => b"not an image".to_vec(),
    };
    std::fs::write(&elf, &image).unwrap();
    let elf_arg = elf.display().to_string();
    let (elf_code, elf_needle) = match (firmware(), cubli::link::check_emulator()) {
        (Some(_), _) => (2, "refusing to overwrite it"),
        (None, Ok(())) => (2, "is not an ELF file"),
        (None, Err(_)) => (1, "--pil needs QEMU"),
    };
    let cases: [(&str, Vec<&str>, i32, &str); 14] = [
        (
            "noise",
            vec!["--controller-process", &noise],
            1,
            "did not answer the configuration within 2 s; it sent 20000 bytes that are not a frame",
        ),
        (
            "sync words",
            vec!["--controller-process", &syncs],
            1,
            "did not answer the configuration within 2 s; it sent 6000 bytes that are not a frame",
        ),
        (
            "version frames",
            vec!["--controller-process", &version4],
            1,
            "speaks protocol version 4; this simulator speaks version 3",
        ),
        (
            "short replies",
            vec!["--controller-process", &short],
            1,
            "refused step 0 4 times: what came back could not be read; the last: a reply of 12 bytes that does not read: it ends before its last field (a reply is 29 to 200 bytes)",
        ),
        (
            "silent",
            vec!["--controller-process", &silent, "--csv", &csv_arg],
            1,
            "stopped answering at step 40",
        ),
        (
            "no answer",
            vec!["--controller-process", "sleep 30"],
            1,
            "did not answer the configuration within 2 s",
        ),
        (
            "damaged",
            vec!["--controller-process", &damaging],
            1,
            "refused step 0 4 times: what came back could not be read; the last: a frame with a bad CRC",
        ),
        (
            "version",
            vec!["--controller-process", &other],
            1,
            "speaks protocol version 9; this simulator speaks version 3",
        ),
        (
            "no elf",
            vec!["--pil", "no-such.elf"],
            2,
            "--pil: no-such.elf is not a file",
        ),
        (
            "baud",
            vec!["--pil-serial", "/dev/null,12"],
            2,
            "12 baud is not one of",
        ),
        (
            "empty",
            vec!["--controller-process", " "],
            2,
            "the command is empty",
        ),
        (
            "exits",
            vec!["--controller-process", "exit 3"],
            1,
            "closed the connection at step 0; it exited: exit status: 3",
        ),
        (
            "elf as output",
            vec!["--pil", &elf_arg, "--csv", &elf_arg],
            elf_code,
            elf_needle,
        ),
        (
            "edge",
            vec!["scenes/edge-balance.ron", "--controller-process", "true"],
            2,
            "balances on the corner only",
        ),
    ];
    for (what, args, code, needle) in cases {
        let started = std::time::Instant::now();
        let (got, _, err) = run_cubli(&args, &[]);
        assert_eq!(got, code, "{what}: {err}");
        assert!(err.contains(needle), "{what}: {err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("error:")).count(),
            1,
            "{what}: {err}"
        );
        assert!(
            started.elapsed().as_secs() < 10,
            "{what}: took {:?}",
            started.elapsed()
        );
    }
    // The silent peer's run kept its 40 rows, whole, under the final name only.
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 41, "header and 40 rows");
    assert!(rows.ends_with('\n'));
    assert_eq!(super::common::partials(&dir), Vec::<String>::new());
    assert_eq!(std::fs::read(&elf).unwrap(), image);
}

#[test]
fn a_missing_emulator_says_how_to_install_it() {
    let elf = env!("CARGO_BIN_EXE_cubli");
    let (code, _, err) = run_cubli(&["--pil", elf], &[("CUBLI_QEMU", "/no/such/qemu")]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("apt-get install qemu-system-arm"), "{err}");
}

#[test]
fn a_file_that_is_not_a_firmware_is_refused_before_the_emulator_starts() {
    if firmware().is_none() {
        return;
    }
    let dir = scratch("pil-not-firmware");
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p.display().to_string()
    };
    let elf = std::fs::read(firmware().unwrap()).unwrap();
    let cases = [
        (write("empty.elf", b""), "is not an ELF file (0 bytes)"),
        (write("text.elf", b"hello, board\n"), "is not an ELF file"),
        (
            env!("CARGO_BIN_EXE_cubli").to_string(),
            "is not a 32-bit little-endian ELF",
        ),
        (write("cut.elf", &elf[..600]), "(truncated?)"),
    ];
    for (file, needle) in cases {
        let (code, _, err) = run_cubli(&["--pil", &file], &[]);
        assert_eq!(code, 2, "{file}: {err}");
        assert!(
            err.contains(needle) && !err.contains("Lockup"),
            "{file}: {err}"
        );
    }
}

#[test]
fn the_serial_path_reaches_the_emulated_board_through_a_pseudo_terminal() {
    let Some(elf) = firmware() else {
        return;
    };
    let dir = scratch("pil-serial");
    let tty = dir.join("board-tty");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port();
    // socat: a pseudo-terminal on one side, on the other a TCP port the emulator connects to.
    let mut socat = std::process::Command::new("socat")
        .arg(format!("pty,raw,echo=0,link={}", tty.display()))
        .arg(format!("tcp-listen:{port},bind=127.0.0.1,reuseaddr"))
        .spawn()
        .expect("socat (Debian: apt-get install socat)");
    let started = std::time::Instant::now();
    while !tty.exists() && started.elapsed().as_secs() < 5 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let mut qemu = cubli::link::emulator(&elf, &format!("tcp:127.0.0.1:{port}"))
        .spawn()
        .unwrap();
    let f32 = shipped_for("paper-balance", true, Some(0.3));
    let f64 = shipped_for("paper-balance", false, Some(0.3));
    let (want, _) = csv_of(&f32, None, &dir, "sim");
    let remote = Remote::serial(&format!("{},115200", tty.display())).unwrap();
    let (got, report) = csv_of(&f64, Some(remote), &dir, "serial");
    let _ = (qemu.kill(), socat.kill(), qemu.wait(), socat.wait());
    assert!(report.link.unwrap().steps == 301);
    assert!(
        got == want,
        "{}",
        first_difference(&want, &got).unwrap_or_default()
    );
}

/// paper-balance with `lines` added at its top level.
fn paper_balance_with(lines: &str) -> Scene {
    let path = format!("{}/scenes/paper-balance.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let at = text.find("\n(\n").unwrap() + 3;
    let text = format!("{}{lines}{}", &text[..at], &text[at..]);
    cubli::scene::parse_with(&text, &path, Some(1.0)).unwrap()
}

/// The backstepping law on the board (law 4 of the protocol) gives the f32 simulator's numbers,
/// bit for bit: the firmware's code in process, and the firmware on the emulated chip.
#[test]
fn the_nonlinear_law_runs_the_same_on_the_board_as_in_f32() {
    let dir = scratch("pil-nonlinear");
    let run = |scene: &Scene, remote: Option<Remote>, name: &str| {
        let path = dir.join(format!("{name}.csv"));
        let request = RunRequest {
            csv: Some(path.clone()),
            remote,
            controller: Some(cubli::control::ControllerKind::Nonlinear),
            ..RunRequest::default()
        };
        experiment::run_scene(scene, &request).unwrap();
        std::fs::read_to_string(&path).unwrap()
    };
    let want = run(&shipped_for("paper-balance", true, Some(1.0)), None, "sim");
    let mut boards = vec![Remote::InProcess(Telemetry::Asked)];
    boards.extend(firmware().map(|elf| Remote::Emulated(elf, Telemetry::Asked)));
    for board in boards {
        let got = run(
            &shipped_for("paper-balance", false, Some(1.0)),
            Some(board.clone()),
            "board",
        );
        assert!(
            got == want,
            "{}: {}",
            board.describe(),
            first_difference(&want, &got).unwrap_or_default()
        );
    }
}

#[test]
fn tilt_first_saturation_runs_the_same_on_the_board_as_in_f32() {
    let dir = scratch("pil-tilt-first");
    let sim = paper_balance_with("    precision: F32,\n    saturation: TiltFirst,\n");
    let board = paper_balance_with("    saturation: TiltFirst,\n");
    let scale = paper_balance_with("    precision: F32,\n");
    let (want, _) = csv_of(&sim, None, &dir, "sim");
    let (got, _) = csv_of(
        &board,
        Some(Remote::InProcess(Telemetry::Asked)),
        &dir,
        "board",
    );
    let (other, _) = csv_of(&scale, None, &dir, "scale");
    assert!(
        got == want,
        "{}",
        first_difference(&want, &got).unwrap_or_default()
    );
    // The paper's start saturates the motors: the two rules part.
    assert!(want != other);
}

#[test]
fn a_board_that_boots_is_counted_apart_from_resent_steps() {
    let dir = scratch("pil-boot");
    // Drops the first configuration (as a board still starting its serial port does), then
    // answers every step with 0 V.
    let booting = peer(
        &dir,
        "booting",
        "first = True\nwhile True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1 and first:\n        first = False\n    elif kind == 1:\n        send(0x81, seq, bytes(7))\n    else:\n        send(0x82, seq, bytes(29))",
    );
    let (code, out, err) = run_cubli(
        &[
            "--duration",
            "0.05",
            "--plant",
            "exact",
            "--controller-process",
            &booting,
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("0 resent, 0 refused") && out.contains("the configuration sent 2 times"),
        "{out}"
    );
}

#[test]
fn an_emulator_wrapper_that_never_connects_is_ended_with_all_it_started() {
    let dir = scratch("pil-wrapper");
    let marker = format!("cubli-wrapper-child-{}", std::process::id());
    let wrapper = dir.join("qemu.sh");
    // Answers --version (the emulator check), then starts a child that outlives it and waits.
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\n[ \"$1\" = --version ] && exit 0\nsh -c 'sleep 300; : {marker}' &\nwait\n"
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    let firmware = firmware().unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_cubli")));
    if cubli::link::check_firmware(&firmware).is_err() {
        eprintln!("no firmware ELF: the wrapper test is skipped");
        return;
    }
    let (code, _, err) = run_cubli(
        &["--pil", firmware.to_str().unwrap()],
        &[("CUBLI_QEMU", wrapper.to_str().unwrap())],
    );
    assert_eq!(code, 1, "{err}");
    std::thread::sleep(std::time::Duration::from_millis(200));
    let left = std::process::Command::new("pgrep")
        .args(["-f", &marker])
        .output()
        .unwrap();
    assert!(
        left.stdout.is_empty(),
        "the wrapper's child runs on: {}",
        String::from_utf8_lossy(&left.stdout)
    );
}

/// A controller process whose child leaves its group and session (`setsid`) is ended with it.
#[test]
fn a_controller_process_is_ended_with_the_session_its_child_began() {
    let marker = format!("cubli-setsid-child-{}", std::process::id());
    let command = format!("setsid sh -c 'sleep 300; : {marker}' & exec sleep 30");
    let (code, _, err) = run_cubli(&["--controller-process", &command], &[]);
    assert_eq!(code, 1, "{err}");
    std::thread::sleep(std::time::Duration::from_millis(200));
    let left = std::process::Command::new("pgrep")
        .args(["-f", &marker])
        .output()
        .unwrap();
    assert!(
        left.stdout.is_empty(),
        "the setsid child runs on: {}",
        String::from_utf8_lossy(&left.stdout)
    );
}

/// Without telemetry (`--no-telemetry`) the board's replies leave it out: the run is the same
/// bit for bit, the records carry no telemetry, and a board reports no stack depth.
#[test]
fn a_board_without_telemetry_runs_the_same_and_sends_none() {
    use cubli::experiment::rig::{self, RigRequest};
    let dir = scratch("pil-no-telemetry");
    let scene = shipped_for("paper-balance", false, Some(0.3));
    let (with, _) = csv_of(
        &scene,
        Some(Remote::InProcess(Telemetry::Asked)),
        &dir,
        "with",
    );
    let (without, _) = csv_of(
        &scene,
        Some(Remote::InProcess(Telemetry::Off)),
        &dir,
        "without",
    );
    // The telemetry is recorded as the board's channels, after the fixed columns.
    let header = |csv: &str| csv.lines().next().unwrap_or_default().to_string();
    assert!(
        header(&with).ends_with(",kd_alpha,kd_beta,kd_gamma"),
        "{}",
        header(&with)
    );
    assert!(
        header(&without).ends_with(",contacts,Fn"),
        "{}",
        header(&without)
    );
    let (with, without) = (fixed_columns(&with), fixed_columns(&without));
    assert!(
        with == without,
        "{}",
        first_difference(&with, &without).unwrap_or_default()
    );
    for (telemetry, sent) in [(Telemetry::Asked, true), (Telemetry::Off, false)] {
        let request = RigRequest {
            remote: Some(Remote::InProcess(telemetry)),
            ..RigRequest::default()
        };
        let mut rig = rig::build(&scene, &request).unwrap();
        let mut traj = cubli::sim::Trajectory::default();
        cubli::sim::run(&mut rig, &mut [&mut traj]).unwrap();
        let carried = traj
            .records
            .iter()
            .filter(|r| r.telemetry.is_some())
            .count();
        assert_eq!(
            carried > 0,
            sent,
            "{telemetry:?}: {carried} records with telemetry"
        );
    }
    // On `run` it leaves any controller's signals out; elsewhere it is a board's only.
    let csv = dir.join("quiet.csv");
    let quiet = super::common::cubli(&[
        "run",
        "--no-telemetry",
        "--duration",
        "0.01",
        "--no-rerun",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(quiet.status.success(), "{}", super::common::text(&quiet).1);
    let header = std::fs::read_to_string(&csv).unwrap();
    assert!(header.lines().next().unwrap().ends_with(",contacts,Fn"));
    let json: serde_json::Value = serde_json::from_slice(&quiet.stdout).unwrap();
    assert_eq!(json["signals"], serde_json::json!([]));
    let bad = super::common::cubli(&["compare", "--no-telemetry", "--plant", "exact"]);
    let (_, err) = super::common::text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--no-telemetry: only with --pil or --pil-serial"),
        "{err}"
    );
    if let Some(elf) = firmware() {
        let o = super::common::cubli(&[
            "run",
            "scenes/paper-balance.ron",
            "--pil",
            elf.to_str().unwrap(),
            "--no-telemetry",
            "--duration",
            "0.2",
            "--no-rerun",
            "--json",
        ]);
        let (out, err) = super::common::text(&o);
        assert!(o.status.success(), "{err}");
        let json: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert!(json["link"]["stack_bytes"].is_null(), "{}", json["link"]);
        assert_eq!(json["link"]["telemetry_asked"], false);
        assert!(json["link"]["steps"].as_u64().unwrap() > 0);
    }
}

/// Encoders of 4e9 counts a turn pass i32 within half a turn: the board's counts wrap as a
/// 32-bit timer's and the board extends them, so its run equals the simulator's f32 still (the
/// firmware's code in process, and the firmware on the emulated chip where it is built).
#[test]
fn encoder_counts_past_i32_give_the_board_the_simulators_numbers() {
    let dir = scratch("pil-wide-counts");
    let path = format!("{}/scenes/sensing-mahony.ron", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let wide = text.replace("counts_per_rev: 2048", "counts_per_rev: 4000000000");
    assert_ne!(wide, text);
    let f32 = wide.replacen("\n(\n", "\n(\n    precision: F32,\n", 1);
    let scene = |t: &str| cubli::scene::parse_with(t, &path, Some(1.0)).unwrap();
    let (want, _) = csv_of(&scene(&f32), None, &dir, "sim");
    let mut boards = vec![Remote::InProcess(Telemetry::Asked)];
    boards.extend(firmware().map(|elf| Remote::Emulated(elf, Telemetry::Asked)));
    for board in boards {
        let (got, report) = csv_of(&scene(&wide), Some(board.clone()), &dir, "board");
        assert_eq!(report.link.unwrap().reads, cubli::link::StepInput::Counts);
        assert!(
            got == want,
            "{}: {}",
            board.describe(),
            first_difference(&want, &got).unwrap_or_default()
        );
    }
    // The wheels turn past 2^31 counts (3.37 rad) in the run: phiA, phiB, phiC.
    let widest = want
        .lines()
        .skip(1)
        .flat_map(|l| {
            l.split(',')
                .skip(11)
                .take(3)
                .map(|x| x.parse::<f64>().unwrap().abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max);
    assert!(widest > 3.4, "the wheels turned {widest} rad at most");
}

/// A board's estimate that is not finite or not a unit quaternion ends the run at its step
/// (exit 1, the rows before it kept), where it was recorded as the measured attitude before:
/// NaN in every row, or a zero quaternion read as upright. The board is a Python peer behind a
/// pseudo-terminal (a process is sent the state and estimates nothing).
#[test]
fn a_boards_estimate_that_is_not_a_unit_quaternion_ends_the_run_at_its_step() {
    let dir = scratch("pil-bad-estimate");
    let bad = peer(
        &dir,
        "estimate",
        "import struct, sys\nq = {'nan': [float('nan')] * 4, 'zero': [0.0] * 4, 'long': [2.0, 0.0, 0.0, 0.0]}[sys.argv[1]]\nn = 0\nwhile True:\n    ok, kind, seq, p = read_frame()\n    if kind == 1:\n        send(0x81, seq, bytes(7))\n    else:\n        n += 1\n        read = [1.0, 0.0, 0.0, 0.0] if n <= 20 else q\n        send(0x82, seq, struct.pack('<B6fI7f', 1, 0, 0, 0, 0, 0, 0, 0, *read, 0, 0, 0))",
    );
    for (what, needle) in [
        ("nan", "is not finite: attitude (NaN, NaN, NaN, NaN)"),
        ("zero", "is not a unit quaternion: (0, 0, 0, 0), norm 0"),
        ("long", "is not a unit quaternion: (2, 0, 0, 0), norm 2"),
    ] {
        let tty = dir.join(format!("{what}-tty"));
        let mut socat = std::process::Command::new("socat")
            .arg(format!("pty,raw,echo=0,link={}", tty.display()))
            .arg(format!("exec:{bad} {what}"))
            .spawn()
            .expect("socat (Debian: apt-get install socat)");
        let started = std::time::Instant::now();
        while !tty.exists() && started.elapsed().as_secs() < 5 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let csv = dir.join(format!("{what}.csv"));
        let serial = format!("{},115200", tty.display());
        let (code, _, err) = run_cubli(
            &[
                "scenes/sensing-mahony.ron",
                "--pil-serial",
                &serial,
                "--csv",
                csv.to_str().unwrap(),
            ],
            &[],
        );
        let _ = (socat.kill(), socat.wait());
        assert_eq!(code, 1, "{what}: {err}");
        assert!(
            err.contains("the peer's attitude estimate at step 20 ") && err.contains(needle),
            "{what}: {err}"
        );
        let rows = fixed_columns(&std::fs::read_to_string(&csv).unwrap());
        assert_eq!(rows.lines().count(), 21, "{what}: header and 20 rows");
        assert!(!rows.contains("NaN"), "{what}");
    }
}
