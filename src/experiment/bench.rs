//! What recording costs: the same scene timed without and with the Rerun recording of every
//! step (to a temporary file).

use std::fmt;
use std::time::Instant;

use crate::control::ControllerKind;
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::record::file::Naming;
use crate::record::viewer::{FileRequest, Live, RecorderOptions, RerunRecorder};
use crate::scene::Scene;
use crate::sim::{self, Ending, Observer};

/// What a benchmark measured.
pub struct BenchReport {
    /// Physics steps timed.
    pub steps: u64,
    /// Wall time without recording, s.
    pub plain: f64,
    /// Wall time recording every step to a file, s.
    pub recorded: f64,
    /// Size of the recording, bytes.
    pub file_bytes: u64,
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "| run | wall time (s) | per step (us) |")?;
        writeln!(f, "|---|---:|---:|")?;
        let per = |t: f64| 1e6 * t / self.steps as f64;
        writeln!(
            f,
            "| no recording | {:.3} | {:.1} |",
            self.plain,
            per(self.plain)
        )?;
        writeln!(
            f,
            "| every step to Rerun | {:.3} | {:.1} |",
            self.recorded,
            per(self.recorded)
        )?;
        writeln!(
            f,
            "\n{} steps; recording costs {:.2}x the plain run; file {:.1} MB",
            self.steps,
            self.recorded / self.plain,
            self.file_bytes as f64 / 1e6
        )
    }
}

fn timed_run(scene: &Scene, observers: &mut [&mut dyn Observer]) -> Result<f64, Error> {
    let mut rig = rig::build(
        scene,
        &RigRequest {
            through_floor: true,
            ..RigRequest::default()
        },
    )?;
    let start = Instant::now();
    let outcome = sim::run(&mut rig, observers).map_err(|source| Error::WriteOutput {
        path: "recording".into(),
        source,
    })?;
    // A run that went non-finite timed something other than the scene.
    if let Ending::NonFinite { t, step, culprit } = outcome.ending {
        return Err(Error::NonFinite {
            t,
            step,
            culprit,
            kept: None,
        });
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Times `scene` without and with recording.
pub fn bench(scene: &Scene) -> Result<BenchReport, Error> {
    let plain = timed_run(scene, &mut [])?;
    let path = std::env::temp_dir().join(format!("cubli-bench-{}.rrd", std::process::id()));
    let options = RecorderOptions {
        log_every: 1,
        realtime: false,
        with_controller: scene.spec.controller.kind() != ControllerKind::OpenLoop,
        floating: scene.spec.support.is_floating(),
        ..RecorderOptions::default()
    };
    let mut recorder = RerunRecorder::new(
        &scene.truth,
        scene.spec.reference,
        options,
        Some(FileRequest {
            path: &path,
            naming: Naming::Replace,
        }),
        &Live::None,
        vec![],
    )
    .map_err(Error::create_output(&path))?;
    let recorded = timed_run(scene, &mut [&mut recorder])?;
    if let Some(why) = recorder.failure {
        return Err(Error::Recording(why));
    }
    let file_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    Ok(BenchReport {
        steps: scene.steps(),
        plain,
        recorded,
        file_bytes,
    })
}
