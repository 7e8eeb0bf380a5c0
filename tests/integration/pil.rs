//! Controllers outside the simulator through the step protocol: the firmware's code behind a
//! socket in this process, the firmware on the emulated STM32F405 (`CUBLI_FIRMWARE` names its
//! ELF; .ci/run builds it), a Python client over stdin and stdout; each against the simulator
//! running the same controller in f32 (`precision: F32`), column by column of the CSV.

use std::path::{Path, PathBuf};

use cubli::experiment::{self, RunRequest};
use cubli::link::Remote;
use cubli::scene::Scene;

use super::common::{scratch, shipped_for};

/// The scenes of the equality check, with the duration each runs (push-recovery's first push
/// comes at 1 s and its second at 4 s, so it runs 4.5 s).
const SCENES: [(&str, f64); 3] = [
    ("paper-balance", 1.0),
    ("push-recovery", 4.5),
    ("sensing-mahony", 1.0),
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
        let step_resends = link.resent - (link.config_sent - 1);
        assert_eq!((step_resends, link.refused), (0, 0), "{name}: {link}");
        assert!(
            got == want,
            "{name} through {tag}: {}",
            first_difference(&want, &got).unwrap_or_default()
        );
    }
}

#[test]
fn the_firmware_code_in_process_equals_the_f32_simulation() {
    assert_equal_to_f32(Remote::InProcess, "in-process");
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
        assert_equal_to_f32(Remote::Emulated(elf), "emulated");
    }
}
