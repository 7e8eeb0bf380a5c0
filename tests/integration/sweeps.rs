//! Sweeps as a user and a batch scheduler meet them: results equal whatever the jobs and
//! shards, resumable, mergeable only when whole, and bad sweep files named precisely.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{assert_bad_input, assert_rejected, cubli, scratch, text, write_scene};

/// A small sweep over a grid and a random axis, with a push that not every trial survives
/// and one combination that makes the scene invalid.
fn small_sweep(dir: &Path) -> String {
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/push-once.ron"))
            .unwrap()
            .replace("plant: Rapier,", "plant: Exact,");
    write_scene(dir, "base.ron", &base);
    write_scene(
        dir,
        "small.ron",
        "(\n  scene: \"base.ron\",\n  controllers: [Pid, Lqr],\n  duration: Some(1.5),\n  seed: 3,\n  samples: 2,\n  axes: [\n    (path: \"disturbances[0].force.magnitude\", values: List([2.0, 14.0])),\n    (path: \"disturbances[0].force.azimuth_deg\", values: Range(from: 0.0, to: 90.0, count: 3)),\n    (path: \"initial.attitude_deg.0\", values: Uniform(min: -1.0, max: 1.0)),\n  ],\n)",
    )
}

fn sweep(args: &[&str]) -> (String, String) {
    let o = cubli(args);
    let t = text(&o);
    assert!(o.status.success(), "{args:?}: {t:?}");
    t
}

fn rows(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("trials.csv")).unwrap()
}

#[test]
fn results_are_the_same_whatever_the_jobs_and_the_shards() {
    let dir = scratch("sweep-same");
    let file = small_sweep(&dir);
    let out = |name: &str| dir.join(name).display().to_string();
    sweep(&["sweep", &file, "--jobs", "1", "--out", &out("one")]);
    sweep(&["sweep", &file, "--jobs", "2", "--out", &out("two")]);
    for i in 0..3 {
        sweep(&[
            "sweep",
            &file,
            "--jobs",
            "2",
            "--shard",
            &format!("{i}/3"),
            "--out",
            &out(&format!("s{i}")),
        ]);
    }
    let (summary, _) = sweep(&[
        "merge",
        &out("s0"),
        &out("s1"),
        &out("s2"),
        "--out",
        &out("merged"),
    ]);
    let one = rows(&dir.join("one"));
    assert_eq!(one.lines().count(), 1 + 2 * 3 * 2 * 2);
    assert_eq!(one, rows(&dir.join("two")));
    assert_eq!(one, rows(&dir.join("merged")));
    // Any shard count merges to the same rows, more shards than cases included (some empty).
    for n in [2, 5, 13] {
        let mut merge: Vec<String> = vec!["merge".into()];
        for i in 0..n {
            let name = out(&format!("n{n}-{i}"));
            sweep(&[
                "sweep",
                &file,
                "--shard",
                &format!("{i}/{n}"),
                "--out",
                &name,
            ]);
            merge.push(name);
        }
        merge.extend(["--out".into(), out(&format!("n{n}"))]);
        let args: Vec<&str> = merge.iter().map(String::as_str).collect();
        sweep(&args);
        assert_eq!(one, rows(&dir.join(format!("n{n}"))), "{n} shards");
    }
    assert!(
        summary.contains("| pid |") && summary.contains("95 % interval"),
        "{summary}"
    );
    // The grid's strong push is fatal, the weak one is not.
    assert!(
        one.contains(",true,true,completed,") && one.contains(",false,false,fell,"),
        "{one}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("merged/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["trials"], 24);
    assert_eq!(s["controllers"].as_array().unwrap().len(), 2);
    // The pictures: PNGs, the same whatever the jobs, inlined in a report that needs nothing
    // else.
    for png in [
        "survival-0.png",
        "survival-1.png",
        "map.png",
        "envelope.png",
    ] {
        let a = std::fs::read(dir.join("one").join(png)).unwrap();
        assert!(a.starts_with(b"\x89PNG\r\n\x1a\n"), "{png}");
        assert_eq!(
            a,
            std::fs::read(dir.join("merged").join(png)).unwrap(),
            "{png}"
        );
    }
    let report = std::fs::read_to_string(dir.join("merged/report.html")).unwrap();
    assert_eq!(report.matches("data:image/png;base64,").count(), 4);
    assert!(!report.contains("http://") && !report.contains("https://"));
    assert!(report.contains("disturbances[0].force.magnitude"));
}

#[test]
fn an_interrupted_sweep_resumes_to_the_same_rows_and_refuses_another_sweeps_results() {
    let dir = scratch("sweep-resume");
    let file = small_sweep(&dir);
    let whole = dir.join("whole").display().to_string();
    sweep(&["sweep", &file, "--out", &whole]);
    // Cut the results after five rows and half a sixth, as a kill would.
    let cut = dir.join("cut");
    std::fs::create_dir(&cut).unwrap();
    std::fs::copy(dir.join("whole/sweep.json"), cut.join("sweep.json")).unwrap();
    let all = rows(&dir.join("whole"));
    let keep: String = all.split_inclusive('\n').take(6).collect();
    let sixth = all.split_inclusive('\n').nth(6).unwrap();
    std::fs::write(
        cut.join("trials.csv"),
        format!("{keep}{}", &sixth[..sixth.len() / 2]),
    )
    .unwrap();
    let cut_s = cut.display().to_string();
    // Without --resume the folder's results are not touched.
    assert_bad_input(&cubli(&["sweep", &file, "--out", &cut_s]), &["--resume"]);
    let (_, err) = sweep(&["sweep", &file, "--out", &cut_s, "--resume"]);
    assert!(err.contains("19 trials"), "{err}");
    assert_eq!(rows(&cut), all);
    // Another sweep's folder is refused.
    let other = write_scene(
        &dir,
        "other.ron",
        &std::fs::read_to_string(&file)
            .unwrap()
            .replace("seed: 3", "seed: 4"),
    );
    assert_bad_input(
        &cubli(&["sweep", &other, "--out", &cut_s, "--resume"]),
        &["another sweep"],
    );
    assert_eq!(rows(&cut), all);
}

#[test]
fn merge_refuses_missing_and_doubled_trials() {
    let dir = scratch("sweep-merge");
    let file = small_sweep(&dir);
    let out = |name: &str| dir.join(name).display().to_string();
    sweep(&["sweep", &file, "--shard", "0/2", "--out", &out("a")]);
    sweep(&["sweep", &file, "--shard", "1/2", "--out", &out("b")]);
    assert_bad_input(
        &cubli(&["merge", &out("a"), "--out", &out("m1")]),
        &["missing"],
    );
    assert_bad_input(
        &cubli(&[
            "merge",
            &out("a"),
            &out("a"),
            &out("b"),
            "--out",
            &out("m2"),
        ]),
        &["both"],
    );
    assert!(!dir.join("m1/trials.csv").exists() && !dir.join("m2/trials.csv").exists());
}

#[test]
fn the_slurm_script_shards_by_the_array_index() {
    let dir = scratch("sweep-slurm");
    let file = small_sweep(&dir);
    let results = dir.join("results");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/slurm/sweep.sbatch");
    // One array task of the script, with these array variables.
    let task = |vars: &[(&str, &str)]| {
        Command::new("bash")
            .arg(&script)
            .arg(&file)
            .arg(&results)
            .env("CUBLI", env!("CARGO_BIN_EXE_cubli"))
            .envs(vars.iter().copied())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap()
    };
    for id in ["3", "4", "5"] {
        let o = task(&[
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "5"),
            ("SLURM_CPUS_PER_TASK", "1"),
        ]);
        assert!(o.status.success(), "task {id}: {:?}", text(&o));
    }
    let shards: Vec<PathBuf> = (0..3).map(|i| results.join(format!("shard-{i}"))).collect();
    let mut args: Vec<String> = vec!["merge".into()];
    args.extend(shards.iter().map(|p| p.display().to_string()));
    args.extend(["--out".into(), results.join("all").display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    sweep(&args);
    let whole = dir.join("whole");
    sweep(&["sweep", &file, "--out", whole.to_str().unwrap()]);
    assert_eq!(rows(&results.join("all")), rows(&whole));
    // A task run again resumes (nothing left to do) rather than starting over.
    let before = rows(&shards[1]);
    let o = task(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_MIN", "3"),
        ("SLURM_ARRAY_TASK_MAX", "5"),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(rows(&shards[1]), before);
    // Submitted again alone (an array of one, index 4): the recorded array keeps it shard 1.
    let o = task(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_MIN", "4"),
        ("SLURM_ARRAY_TASK_MAX", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "1"),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(text(&o).1.contains("shard 1/3"), "{:?}", text(&o));
    assert_eq!(rows(&shards[1]), before);
    // An index outside the recorded array is refused.
    let o = task(&[
        ("SLURM_ARRAY_TASK_ID", "9"),
        ("SLURM_ARRAY_TASK_MIN", "9"),
        ("SLURM_ARRAY_TASK_MAX", "9"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(
        text(&o).1.contains("not in the array recorded"),
        "{:?}",
        text(&o)
    );
}

#[test]
fn bad_sweeps_and_shards_are_named_with_file_line_and_field() {
    let dir = scratch("sweep-bad");
    let file = small_sweep(&dir);
    let x = dir.join("x").display().to_string();
    let cases = [
        (
            "path.ron",
            "(\n  scene: \"base.ron\",\n  axes: [\n    (path: \"params.mass\", values: List([1.0])),\n  ],\n)",
            vec!["path.ron:4", "axes[0].path", "mass"],
        ),
        (
            "range.ron",
            "(\n  scene: \"base.ron\",\n  axes: [\n    (path: \"params.m\",\n     values: Range(from: 1.0, to: 2.0, count: 0)),\n  ],\n)",
            vec!["range.ron:5", "axes[0].values", "empty"],
        ),
        (
            "value.ron",
            "(\n  scene: \"base.ron\",\n  axes: [\n    (path: \"params.m\", values: List([-1.0])),\n  ],\n)",
            vec!["value.ron:4", "axes[0].values", "positive"],
        ),
        (
            "scene.ron",
            "(\n  scene: \"nowhere.ron\",\n)",
            vec!["scene.ron:2", "`scene`", "nowhere.ron"],
        ),
        (
            "syntax.ron",
            "(\n  scene: \"base.ron\"\n  axes: [],\n)",
            vec!["syntax.ron:3"],
        ),
    ];
    assert_rejected(&dir, &["sweep", "FILE", "--out", &x], &cases);
    for shard in ["0/0", "9/8", "-1/4", "a/b", "3"] {
        assert_bad_input(&cubli(&["sweep", &file, "--shard", shard]), &["--shard"]);
    }
    assert!(!dir.join("x").exists(), "nothing written");
}

#[test]
fn a_trial_that_cannot_run_is_recorded_with_its_reason_and_fails_the_sweep_at_its_end() {
    let dir = scratch("sweep-failed");
    small_sweep(&dir);
    // Each value alone is valid; together they make the centre of mass too far out.
    let f = write_scene(
        &dir,
        "combined.ron",
        "(\n  scene: \"base.ron\",\n  controllers: [Pid],\n  duration: Some(1.2),\n  axes: [\n    (path: \"params.m\", values: List([1.4, 1.8])),\n    (path: \"params.l\", values: List([0.135, 0.14])),\n  ],\n)",
    );
    let out = dir.join("out");
    // It goes on to the end and then says so: exit 1, the count and the first reason.
    let o = cubli(&["sweep", &f, "--out", out.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("1 trials could not run") && err.contains("m l^2"),
        "{err}"
    );
    let body = rows(&out);
    assert_eq!(body.lines().count(), 5);
    let failed: Vec<&str> = body.lines().filter(|l| l.contains(",failed,")).collect();
    assert_eq!(failed.len(), 1, "{body}");
    assert!(failed[0].contains("m l^2"), "{}", failed[0]);
}

#[test]
fn record_failures_saves_each_fallen_trial_to_watch() {
    let dir = scratch("sweep-record");
    let file = small_sweep(&dir);
    let out = dir.join("out");
    sweep(&[
        "sweep",
        &file,
        "--record-failures",
        "--out",
        out.to_str().unwrap(),
    ]);
    let fell: Vec<String> = rows(&out)
        .lines()
        .skip(1)
        .filter(|l| l.contains(",fell,"))
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    assert!(!fell.is_empty());
    let mut saved: Vec<String> = std::fs::read_dir(out.join("failures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    saved.sort();
    let mut expected: Vec<String> = fell
        .iter()
        .flat_map(|i| [format!("trial-{i}.csv"), format!("trial-{i}.rrd")])
        .collect();
    expected.sort();
    assert_eq!(saved, expected);
    let first = out
        .join("failures")
        .join(expected.iter().find(|n| n.ends_with(".rrd")).unwrap());
    assert!(cubli::record::viewer::verify_rrd(&first).unwrap() > 10);
}

#[test]
fn plot_draws_the_papers_figures_from_run_csvs() {
    let dir = scratch("plot-runs");
    let mut csvs = Vec::new();
    for c in ["fuzzy-pid", "pid"] {
        let csv = dir.join(format!("{c}.csv"));
        let o = cubli(&[
            "run",
            "--plant",
            "exact",
            "--duration",
            "0.3",
            "--controller",
            c,
            "--no-rerun",
            "--csv",
            csv.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        csvs.push(csv.display().to_string());
    }
    let figs = dir.join("figs").display().to_string();
    let (out, _) = sweep(&["plot", &csvs[0], &csvs[1], "--out", &figs]);
    for name in [
        "fuzzy-pid-attitude.png",
        "fuzzy-pid-wheels.png",
        "pid-attitude.png",
        "tilt.png",
    ] {
        let png = std::fs::read(dir.join("figs").join(name)).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{name}");
        assert!(out.contains(name), "{out}");
    }
    // A run on the pivot has no floor track; a walk's has, the centre's with its scene.
    assert!(!dir.join("figs").join("fuzzy-pid-floor.png").exists());
    let walk = dir.join("walk.csv").display().to_string();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/walk.ron");
    let o = cubli(&[
        "run",
        scene,
        "--duration",
        "2.5",
        "--no-rerun",
        "--csv",
        &walk,
    ]);
    assert!(o.status.success());
    let (out, _) = sweep(&["plot", &walk, "--out", &figs, "--scene", scene]);
    assert!(out.contains("walk-floor.png"), "{out}");
    let png = std::fs::read(dir.join("figs").join("walk-floor.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    let bad = write_scene(&dir, "bad.csv", "a,b\n1,2\n");
    assert_bad_input(
        &cubli(&["plot", &bad, "--out", &figs]),
        &["bad.csv", "no column `t`"],
    );
    assert_bad_input(
        &cubli(&["plot", &walk, "--out", &figs, "--scene", &bad]),
        &["bad.csv"],
    );
}

#[test]
fn a_limit_search_finds_the_largest_push_survived_to_its_tolerance() {
    use cubli::experiment::sweep::{self, Sweep};
    use cubli::experiment::{RunRequest, run_scene};
    let dir = scratch("sweep-limit");
    small_sweep(&dir);
    let file = write_scene(
        &dir,
        "limit.ron",
        "(\n  scene: \"base.ron\",\n  controllers: [Pid, Lqr],\n  duration: Some(1.5),\n  limit: (path: \"disturbances[0].force.magnitude\", low: 1.0, high: 30.0, tolerance: 0.25),\n  axes: [\n    (path: \"disturbances[0].force.azimuth_deg\", values: List([0.0, 45.0])),\n  ],\n)",
    );
    let sweep_ = Sweep::load(Path::new(&file)).unwrap();
    let survives = |trial: &cubli::experiment::sweep::Trial, v: f64| {
        let scene = sweep_.scene_with(trial, Some(v)).unwrap();
        let report = run_scene(
            &scene,
            &RunRequest {
                controller: Some(trial.controller),
                ..RunRequest::default()
            },
        )
        .unwrap();
        matches!(
            report.summary.outcome.unwrap().ending,
            cubli::sim::Ending::Completed
        )
    };
    for index in 0..sweep_.trials() {
        let trial = sweep_.trial(index);
        let found = sweep::run_search(&sweep_, &trial).unwrap();
        let limit = found.limit.unwrap();
        assert!(!found.beyond && found.runs > 5, "{found:?}");
        assert!(survives(&trial, limit), "trial {index}: {limit} N");
        assert!(
            !survives(&trial, limit + 0.25),
            "trial {index}: {limit} + 0.25 N"
        );
    }
    // On the command line: rows, summary and the envelope, the same through shards.
    let out = |name: &str| dir.join(name).display().to_string();
    sweep(&["sweep", &file, "--out", &out("whole")]);
    sweep(&["sweep", &file, "--shard", "0/2", "--out", &out("a")]);
    sweep(&["sweep", &file, "--shard", "1/2", "--out", &out("b")]);
    let (summary, _) = sweep(&["merge", &out("a"), &out("b"), "--out", &out("m")]);
    assert_eq!(rows(&dir.join("whole")), rows(&dir.join("m")));
    assert!(summary.contains("limit searches"), "{summary}");
    assert!(dir.join("m/envelope.png").exists() && dir.join("m/report.html").exists());
}

/// The shards of a sweep run by a controller process merge like a simulator sweep's (their
/// manifest says what ran them); a process shard and a simulator shard are refused together.
#[test]
fn a_process_sweeps_shards_merge_and_not_with_a_simulators() {
    let dir = scratch("sweep-process-merge");
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper-balance.ron"),
    )
    .unwrap();
    write_scene(&dir, "base.ron", &base);
    let file = write_scene(
        &dir,
        "process.ron",
        "(\n  scene: \"base.ron\",\n  controllers: [Pid, Lqr],\n  duration: Some(0.2),\n  axes: [\n    (path: \"initial.attitude_deg.0\", values: List([1.0, 2.0, 3.0])),\n  ],\n)",
    );
    let client = format!(
        "python3 {}/crates/cubli-protocol/clients/pd_client.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = |name: &str| dir.join(name).display().to_string();
    for i in 0..2 {
        let shard = format!("{i}/2");
        let name = out(&format!("p{i}"));
        sweep(&[
            "sweep",
            &file,
            "--controller-process",
            &client,
            "--shard",
            &shard,
            "--out",
            &name,
        ]);
    }
    sweep(&[
        "sweep",
        &file,
        "--controller-process",
        &client,
        "--out",
        &out("whole"),
    ]);
    sweep(&["merge", &out("p0"), &out("p1"), "--out", &out("merged")]);
    let whole = rows(&dir.join("whole"));
    assert_eq!(
        whole.lines().count(),
        1 + 3,
        "one controller: the process's own law"
    );
    assert_eq!(whole, rows(&dir.join("merged")));
    sweep(&["sweep", &file, "--shard", "1/2", "--out", &out("s1")]);
    let mixed = cubli(&["merge", &out("p0"), &out("s1"), "--out", &out("mixed")]);
    assert_bad_input(
        &mixed,
        &[
            "ran its trials with the simulator's controllers, the first folder with the controller process",
            "refusing to merge the results of different controllers",
        ],
    );
    assert!(!dir.join("mixed").exists());
}
