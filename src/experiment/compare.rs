//! The same scene under several controllers, measured with the same yardstick.

use std::fmt::{self, Write as _};

use crate::control::{ControllerKind, ControllerSpec};
use crate::error::Error;
use crate::experiment::rig::{self, RigRequest};
use crate::link::Remote;
use crate::model::Balance;
use crate::plant::PlantKind;
use crate::record::metrics::{MetricsObserver, RunMetrics};
use crate::scene::Scene;
use crate::sim::{self, Ending};

/// One controller's run of a scene.
pub struct Evaluation {
    /// The controller run.
    pub kind: ControllerKind,
    /// Its name in tables: the kind's, or where it ran outside the simulator.
    pub label: String,
    /// What the run balances: the corner's angles, or the edge angle theta in the first
    /// column (its size as the tilt).
    pub balance: Balance,
    /// Its measures.
    pub metrics: RunMetrics,
    /// How the run ended; a non-finite run is measured up to its last finite state.
    pub ending: Ending,
    /// Why its controller outside the simulator failed, if it did.
    pub lost: Option<crate::error::Lost>,
}

impl Evaluation {
    /// The error to end the command with when this run went non-finite, or its controller
    /// outside the simulator failed.
    pub fn non_finite(&self) -> Option<Error> {
        if let Some(why) = &self.lost {
            return Some(Error::Lost(why.clone()));
        }
        match self.ending {
            Ending::NonFinite { t, step, culprit } => Some(Error::NonFinite {
                t,
                step,
                culprit,
                kept: None,
            }),
            _ => None,
        }
    }
}

/// Runs `spec` on `plant` for the scene, stopping at floor contact, and measures it as it
/// goes (nothing of the run is kept but its measures).
pub fn evaluate(
    scene: &Scene,
    plant: PlantKind,
    spec: &ControllerSpec,
) -> Result<Evaluation, Error> {
    evaluate_on(scene, plant, spec, None)
}

/// [`evaluate`] with the controller outside the simulator where `remote` says.
pub fn evaluate_on(
    scene: &Scene,
    plant: PlantKind,
    spec: &ControllerSpec,
    remote: Option<&Remote>,
) -> Result<Evaluation, Error> {
    let mut rig = rig::build(
        scene,
        &RigRequest {
            plant: Some(plant),
            controller: Some(spec.clone()),
            remote: remote.cloned(),
            ..RigRequest::default()
        },
    )?;
    let options = rig.options;
    let mut observer = MetricsObserver::new(
        &scene.truth,
        &scene.spec.reference,
        options.steps,
        options.dt,
    )
    .on(scene.balance());
    let outcome =
        sim::run(&mut rig, &mut [&mut observer]).map_err(|source| Error::WriteOutput {
            path: "metrics".into(),
            source,
        })?;
    let fell_at = match outcome.ending {
        Ending::Fell { t } => Some(t),
        _ => None,
    };
    let label = match remote {
        None => spec.kind().name().to_string(),
        Some(r) => r.label(spec.kind()),
    };
    Ok(Evaluation {
        lost: match super::lost(&rig, outcome.ending) {
            Some(Error::Lost(l)) => Some(l),
            _ => None,
        },
        label,
        balance: scene.balance(),
        kind: spec.kind(),
        metrics: observer.metrics(fell_at),
        ending: outcome.ending,
    })
}

/// Runs each controller kind with the scene's settings for it: in the simulator, or each on
/// the board `remote` names; a controller process runs once more, beside the built-in ones.
pub fn compare(
    scene: &Scene,
    plant: PlantKind,
    kinds: &[ControllerKind],
    remote: Option<&Remote>,
) -> Result<Vec<Evaluation>, Error> {
    let (board, process) = match remote {
        Some(r @ Remote::Process(..)) => (None, Some(r)),
        r => (r, None),
    };
    let mut out: Vec<Evaluation> = kinds
        .iter()
        .map(|k| evaluate_on(scene, plant, &scene.controller_spec(Some(*k)), board))
        .collect::<Result<_, _>>()?;
    if let Some(p) = process {
        out.push(evaluate_on(
            scene,
            plant,
            &scene.controller_spec(None),
            Some(p),
        )?);
    }
    Ok(out)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "–".into())
}

/// A markdown table of one controller's measures.
pub struct Table<'a>(pub &'a Evaluation);

impl fmt::Display for Table<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.0.metrics;
        writeln!(f, "### {}\n", self.0.label)?;
        if let Some(t) = m.fell_at {
            writeln!(f, "**fell**: a vertex reached the floor at t = {t:.3} s\n")?;
        }
        if let Ending::NonFinite { t, step, culprit } = self.0.ending {
            writeln!(
                f,
                "**non-finite**: {culprit} became non-finite at t = {t:.6} s (step {step}); \
                 the measures cover the run up to there\n"
            )?;
        }
        match self.0.balance {
            Balance::Corner => writeln!(f, "| measure | alpha | beta | gamma | tilt |")?,
            Balance::Edge(w) => writeln!(
                f,
                "| measure | theta (edge {}) | – | – | abs(theta) |",
                w.name()
            )?,
            Balance::Face(w) => writeln!(
                f,
                "| measure | off face {} | – | – | off face {} |",
                w.name(),
                w.name()
            )?,
            Balance::Floor => writeln!(f, "| measure | off a face | – | – | off a face |")?,
        }
        writeln!(f, "|---|---:|---:|---:|---:|")?;
        let row = |f: &mut fmt::Formatter<'_>, name: &str, cell: &dyn Fn(usize) -> String| {
            let mut line = format!("| {name} |");
            for k in 0..4 {
                let _ = write!(line, " {} |", cell(k));
            }
            writeln!(f, "{line}")
        };
        row(f, "initial error (deg)", &|k| {
            format!("{:.3}", m.axes[k].initial_deg)
        })?;
        row(f, "2 % settling time (s)", &|k| opt(m.axes[k].settling, 3))?;
        row(f, "overshoot (%)", &|k| {
            if k == 3 {
                "–".into()
            } else {
                opt(m.axes[k].overshoot_pct, 2)
            }
        })?;
        row(f, "steady-state error (deg)", &|k| {
            format!("{:.4}", m.axes[k].steady_state_deg)
        })?;
        row(f, "IAE (deg s)", &|k| format!("{:.4}", m.axes[k].iae))?;
        row(f, "ITAE (deg s^2)", &|k| format!("{:.5}", m.axes[k].itae))?;
        row(f, "RMS error (deg)", &|k| {
            format!("{:.4}", m.axes[k].rms_deg)
        })?;
        writeln!(f)?;
        writeln!(f, "| actuators | value |")?;
        writeln!(f, "|---|---:|")?;
        let rpm = |w: f64| w * 60.0 / std::f64::consts::TAU;
        writeln!(
            f,
            "| peak wheel speed | {:.1} rad/s ({:.0} rpm) |",
            m.peak_wheel_speed,
            rpm(m.peak_wheel_speed)
        )?;
        writeln!(
            f,
            "| final wheel speed | {:.1} rad/s ({:.0} rpm) |",
            m.final_wheel_speed,
            rpm(m.final_wheel_speed)
        )?;
        writeln!(f, "| peak voltage | {:.2} V |", m.peak_volts)?;
        writeln!(
            f,
            "| time at the voltage limit | {:.3} s |",
            m.time_at_limit
        )?;
        writeln!(f, "| peak current | {:.2} A |", m.peak_current)?;
        writeln!(f, "| energy drawn | {:.3} J |", m.energy)
    }
}

/// A markdown table of the headline measures of several runs, one row per controller.
pub struct Overview<'a>(pub &'a [Evaluation]);

impl fmt::Display for Overview<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| controller | settling, all angles (s) | tilt settling (s) | max overshoot (%) | ITAE sum (deg s^2) | final tilt (deg) | peak / final wheel speed (rad/s) | peak V | at limit (s) | peak A | energy (J) |"
        )?;
        writeln!(f, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")?;
        for e in self.0 {
            let m = &e.metrics;
            let final_tilt = m.final_tilt_deg;
            let fell = match (m.fell_at, e.ending) {
                (Some(t), _) => format!(" (fell at {t:.3} s)"),
                (_, Ending::NonFinite { t, .. }) => format!(" (non-finite at {t:.6} s)"),
                (_, Ending::Lost { t, .. }) => format!(" (no command from {t:.6} s)"),
                _ => String::new(),
            };
            writeln!(
                f,
                "| {}{} | {} | {} | {} | {:.5} | {:.4} | {:.1} / {:.1} | {:.2} | {:.3} | {:.2} | {:.3} |",
                e.label,
                fell,
                opt(m.settling_all(), 3),
                opt(m.axes[3].settling, 3),
                opt(m.overshoot_all(), 2),
                m.itae_sum(),
                final_tilt,
                m.peak_wheel_speed,
                m.final_wheel_speed,
                m.peak_volts,
                m.time_at_limit,
                m.peak_current,
                m.energy
            )?;
        }
        Ok(())
    }
}
