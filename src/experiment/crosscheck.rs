//! Cross-validation of the engine: the scene runs on the Rapier plant, and the exact voltage
//! sequence it received is replayed open loop into the one-body Rapier form (rapier-rigid), the
//! exact and the paper plants from the same initial state (or, with [`Drive::ClosedLoop`], each
//! plant runs the scene's controller).
//! The exact model is the reference; on the floor it is the exact plant's contact form
//! (`plant::contact`), its rigid contacts against Rapier's soft ones.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use super::simulate_to_the_end;
use crate::control::reference::wrap_angle;
use crate::control::{Reference, Replay};
use crate::error::Error;
use crate::experiment::RecordingRequest;
use crate::experiment::rig::{self, RigRequest};
use crate::model::{CubeState, Model, frames};
use crate::plant::PlantKind;
use crate::record::summary::max_or_nan;
use crate::record::viewer::{FileRequest, Ghost, GhostSource, RecorderOptions, RerunRecorder};
use crate::scene::Scene;
use crate::sim::{Ending, StepRecord, Trajectory};
use crate::sim::{Observer, Outcome};

/// How far one plant's state is from the reference at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Difference {
    /// Rotation between the two attitudes, deg.
    pub attitude_deg: f64,
    /// Largest difference of alpha, beta, gamma, deg.
    pub angles_deg: f64,
    /// Difference of tilt, deg.
    pub tilt_deg: f64,
    /// Largest difference of a body rate, rad/s.
    pub body_rates: f64,
    /// Largest difference of a wheel speed, rad/s.
    pub wheel_speeds: f64,
}

impl Difference {
    /// The differences between two states.
    pub fn between(a: &CubeState, b: &CubeState) -> Self {
        let da = a.angles() - b.angles();
        Self {
            attitude_deg: frames::to_deg(a.q.angle_to(&b.q)),
            angles_deg: frames::to_deg(da.map(wrap_angle).amax()),
            tilt_deg: frames::to_deg((a.tilt() - b.tilt()).abs()),
            body_rates: (a.omega - b.omega).amax(),
            wheel_speeds: (a.wheel_speed - b.wheel_speed).amax(),
        }
    }

    fn max(self, o: Self) -> Self {
        Self {
            attitude_deg: self.attitude_deg.max(o.attitude_deg),
            angles_deg: self.angles_deg.max(o.angles_deg),
            tilt_deg: self.tilt_deg.max(o.tilt_deg),
            body_rates: self.body_rates.max(o.body_rates),
            wheel_speeds: self.wheel_speeds.max(o.wheel_speeds),
        }
    }
}

/// Invariant drifts of one plant over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Drift {
    /// Largest |E - E0 - W|: energy not accounted for by motor work, J.
    pub energy: f64,
    /// Largest |Lz - Lz0|, N m s.
    pub vertical_momentum: f64,
}

impl Drift {
    /// The largest of each difference over a run.
    pub fn of(model: &Model, records: &[StepRecord]) -> Self {
        let Some(first) = records.first() else {
            return Self::default();
        };
        let e0 = first.state.energy(model);
        let l0 = first.state.vertical_momentum(model);
        records.iter().fold(Self::default(), |d, r| Self {
            energy: max_or_nan(d.energy, (r.state.energy(model) - e0 - r.motor_work).abs()),
            vertical_momentum: max_or_nan(
                d.vertical_momentum,
                (r.state.vertical_momentum(model) - l0).abs(),
            ),
        })
    }
}

/// The plants' trajectories and their comparison.
pub struct Crosscheck {
    /// The model the plants were built from.
    pub model: Model,
    /// The Rapier multibody run.
    pub rapier: Trajectory,
    /// The Rapier one-body run (the rotors inside it).
    pub rigid: Trajectory,
    /// The exact rigid-body run.
    pub exact: Trajectory,
    /// The paper plant's run, when the paper's model describes the scene's support (the
    /// corner only).
    pub paper: Option<Trajectory>,
    /// How the Rapier run ended (the replays run the same number of steps).
    pub ending: Ending,
    /// How each run ended (rapier, rapier-rigid, exact, paper if run): a non-finite run stops
    /// early.
    pub endings: Vec<Ending>,
    /// Times of the snapshot columns, s.
    pub times: Vec<f64>,
    /// The scene's attitude reference (for the recording).
    pub reference: Reference,
}

impl Crosscheck {
    /// Records that every plant has (all of them unless a run went non-finite).
    pub fn common_records(&self) -> usize {
        self.runs()
            .iter()
            .map(|(_, t)| t.records.len())
            .min()
            .unwrap_or(0)
    }

    /// The runs compared, by plant name: rapier, rapier-rigid, exact and the paper's if it ran.
    pub fn runs(&self) -> Vec<(&'static str, &Trajectory)> {
        let mut runs = vec![
            ("rapier", &self.rapier),
            ("rapier-rigid", &self.rigid),
            ("exact", &self.exact),
        ];
        if let Some(p) = &self.paper {
            runs.push(("paper", p));
        }
        runs
    }

    /// The error to end the command with when a run went non-finite (the first of them).
    pub fn non_finite(&self) -> Option<Error> {
        self.endings.iter().find_map(|e| match *e {
            Ending::NonFinite { t, step, culprit } => Some(Error::NonFinite {
                t,
                step,
                culprit,
                kept: None,
            }),
            _ => None,
        })
    }

    /// Largest difference of `plant` from the exact model over the whole run.
    pub fn max_difference(&self, plant: &Trajectory) -> Difference {
        self.exact
            .states()
            .zip(plant.states())
            .map(|(e, p)| Difference::between(p, e))
            .fold(Difference::default(), Difference::max)
    }

    /// Difference of `plant` from the exact model at the record nearest to `t`.
    pub fn difference_at(&self, plant: &Trajectory, t: f64) -> Difference {
        let dt = self.model_dt();
        let k = ((t / dt).round() as usize).min(self.common_records().saturating_sub(1));
        Difference::between(&plant.records[k].state, &self.exact.records[k].state)
    }

    fn model_dt(&self) -> f64 {
        let r = &self.exact.records;
        if r.len() > 1 {
            r[1].state.t - r[0].state.t
        } else {
            1.0
        }
    }

    /// How far `plant` drifted from the exact run.
    pub fn drift(&self, plant: &Trajectory) -> Drift {
        Drift::of(&self.model, &plant.records)
    }

    /// Records the Rapier run to Rerun with the other plants as ghosts and their
    /// differences as series. Returns the file and the notices for the user.
    pub fn record(&self, request: &RecordingRequest) -> Result<(PathBuf, Vec<String>), Error> {
        let create = Error::create_output(&request.save);
        let ghost = |kind, traj: &Trajectory| Ghost {
            kind: Some(kind),
            source: GhostSource::Recorded(traj.states().copied().collect()),
        };
        let options = RecorderOptions {
            log_every: request.log_every,
            realtime: false,
            with_controller: self.rapier.records.iter().any(|r| r.telemetry.is_some()),
            ..RecorderOptions::default()
        };
        let mut recorder = RerunRecorder::new(
            &self.model,
            self.reference,
            options,
            Some(FileRequest {
                path: &request.save,
                naming: request.naming,
            }),
            &request.live,
            [
                ghost(PlantKind::RapierRigid, &self.rigid),
                ghost(PlantKind::Exact, &self.exact),
            ]
            .into_iter()
            .chain(self.paper.as_ref().map(|p| ghost(PlantKind::Paper, p)))
            .collect(),
        )
        .map_err(create)?;
        let write = Error::write_output(&request.save);
        for r in &self.rapier.records {
            recorder.observe(&self.model, r).map_err(write)?;
        }
        let Some(last) = self.rapier.records.last() else {
            return Err(Error::Recording(
                "the rapier run has no finite state to record".into(),
            ));
        };
        let outcome = Outcome {
            ending: self.ending,
            steps: last.step,
            final_state: last.state,
        };
        recorder.finish(&self.model, &outcome).map_err(write)?;
        if let Some(why) = recorder.failure {
            return Err(Error::Recording(why));
        }
        let saved = recorder
            .saved
            .clone()
            .unwrap_or_else(|| request.save.clone());
        Ok((saved, recorder.notices))
    }

    /// Writes one row per step with the plants side by side (SI units).
    pub fn write_csv(&self, path: &Path) -> Result<(), Error> {
        crate::record::file::write_whole(path, |w| {
            write!(w, "t")?;
            let runs = self.runs();
            for (name, _) in &runs {
                for col in [
                    "alpha",
                    "beta",
                    "gamma",
                    "tilt",
                    "wx",
                    "wy",
                    "wz",
                    "OmA",
                    "OmB",
                    "OmC",
                    "E_minus_W",
                    "Lz",
                ] {
                    write!(w, ",{name}_{col}")?;
                }
            }
            writeln!(w)?;
            let m = &self.model;
            for k in 0..self.common_records() {
                write!(w, "{}", self.exact.records[k].state.t)?;
                for (_, traj) in &runs {
                    let r = &traj.records[k];
                    let s = &r.state;
                    let a = s.angles();
                    let vals = [
                        a.x,
                        a.y,
                        a.z,
                        s.tilt(),
                        s.omega.x,
                        s.omega.y,
                        s.omega.z,
                        s.wheel_speed.x,
                        s.wheel_speed.y,
                        s.wheel_speed.z,
                        s.energy(m) - r.motor_work,
                        s.vertical_momentum(m),
                    ];
                    for v in vals {
                        write!(w, ",{v}")?;
                    }
                }
                writeln!(w)?;
            }
            Ok(())
        })?;
        Ok(())
    }
}

/// How the analytic plants are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Drive {
    /// Replay the voltages the Rapier plant received, open loop. Exact for open-loop scenes;
    /// for a balancing scene the replay runs an unstable plant, so differences grow about
    /// e-fold every 0.13 s and only the first few tenths of a second compare the engines.
    #[default]
    Replay,
    /// Run the scene's controller on each plant: compares the closed loops.
    ClosedLoop,
}

/// Runs the cross-check of a scene (see the module documentation).
pub fn crosscheck(scene: &Scene, stop_on_floor: bool, drive: Drive) -> Result<Crosscheck, Error> {
    let request = |plant| RigRequest {
        plant: Some(plant),
        through_floor: !stop_on_floor,
        ..RigRequest::default()
    };
    let mut rig = rig::build(scene, &request(PlantKind::Rapier))?;
    let (rapier, outcome) = simulate_to_the_end(&mut rig);
    let volts: Vec<Vector3<f64>> = rapier.commanded_volts();
    let replay = |kind: PlantKind| -> Result<(Trajectory, Outcome), Error> {
        let mut rig = rig::build(scene, &request(kind))?;
        rig.options.steps = outcome.steps;
        rig.options.stop_when_fallen = false;
        if drive == Drive::Replay {
            rig.controller = Box::new(Replay::new(volts.clone()));
            // The volts replayed are the commands: they pass the same drivers again.
            rig.control_every = 1;
            rig.sensor = Box::new(crate::sim::Ideal);
        }
        Ok(simulate_to_the_end(&mut rig))
    };
    let (rigid, rigid_outcome) = replay(PlantKind::RapierRigid)?;
    let (exact, exact_outcome) = replay(PlantKind::Exact)?;
    let paper = match crate::scene::unsupported(PlantKind::Paper, &scene.spec.support) {
        None => Some(replay(PlantKind::Paper)?),
        Some(_) => None,
    };
    let end = rapier.records.last().map(|r| r.state.t).unwrap_or(0.0);
    let times = (1..=5).map(|k| end * k as f64 / 5.0).collect();
    Ok(Crosscheck {
        model: scene.truth.clone(),
        rapier,
        rigid,
        exact,
        endings: [outcome.ending, rigid_outcome.ending, exact_outcome.ending]
            .into_iter()
            .chain(paper.as_ref().map(|p| p.1.ending))
            .collect(),
        paper: paper.map(|p| p.0),
        ending: outcome.ending,
        times,
        reference: scene.spec.reference,
    })
}

impl fmt::Display for Crosscheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let common = self.common_records();
        let end = common
            .checked_sub(1)
            .map(|k| self.exact.records[k].state.t)
            .unwrap_or(0.0);
        for e in &self.endings {
            if let Ending::NonFinite { t, step, culprit } = e {
                writeln!(
                    f,
                    "**non-finite**: {culprit} became non-finite at t = {t:.6} s (step {step}); \
                     the plants are compared up to there.\n"
                )?;
            }
        }
        match self.ending {
            Ending::Fell { t } => writeln!(
                f,
                "Rapier run: a vertex reached the floor at t = {t:.4} s; compared up to there.\n"
            )?,
            _ => writeln!(
                f,
                "Rapier run: {end:.4} s, {} steps.\n",
                common.saturating_sub(1)
            )?,
        }
        if self.paper.is_none() {
            writeln!(
                f,
                "The paper's model describes the corner balance only: it is not compared here.\n"
            )?;
        }
        for (name, traj) in self.runs().into_iter().filter(|(n, _)| *n != "exact") {
            writeln!(f, "## {name} vs exact (largest absolute difference)\n")?;
            write!(f, "| quantity | whole run |")?;
            for t in &self.times {
                write!(f, " t = {t:.3} s |")?;
            }
            writeln!(f)?;
            write!(f, "|---|---:|")?;
            for _ in &self.times {
                write!(f, "---:|")?;
            }
            writeln!(f)?;
            let max = self.max_difference(traj);
            let at: Vec<Difference> = self
                .times
                .iter()
                .map(|t| self.difference_at(traj, *t))
                .collect();
            type Row = (&'static str, fn(&Difference) -> f64);
            let rows: [Row; 5] = [
                ("attitude (deg)", |d| d.attitude_deg),
                ("alpha, beta, gamma (deg)", |d| d.angles_deg),
                ("tilt (deg)", |d| d.tilt_deg),
                ("body rates (rad/s)", |d| d.body_rates),
                ("wheel speeds (rad/s)", |d| d.wheel_speeds),
            ];
            for (label, get) in rows {
                write!(f, "| {label} | {:.3e} |", get(&max))?;
                for d in &at {
                    write!(f, " {:.3e} |", get(d))?;
                }
                writeln!(f)?;
            }
            writeln!(f)?;
        }
        writeln!(f, "## invariant drifts\n")?;
        writeln!(
            f,
            "| plant | max abs(E - E0 - W) (J) | max abs(Lz - Lz0) (N m s) |"
        )?;
        writeln!(f, "|---|---:|---:|")?;
        for (name, traj) in self.runs() {
            let d = self.drift(traj);
            writeln!(
                f,
                "| {name} | {:.3e} | {:.3e} |",
                d.energy, d.vertical_momentum
            )?;
        }
        if let Some(first) = self.exact.records.first() {
            writeln!(
                f,
                "\nscale: E0 = {:.4} J (potential from the pivot), Lz0 = {:.4e} N m s",
                first.state.energy(&self.model),
                first.state.vertical_momentum(&self.model)
            )?;
        }
        if self.rapier.records.iter().any(|r| r.contact_count > 0) {
            writeln!(
                f,
                "\nOn the floor W leaves the contacts' work out: impacts and friction take energy \
                 and turn Lz, so these are what the floor did (the exact plant's balance with its \
                 floor's work is a test: docs/floor.md)."
            )?;
        }
        Ok(())
    }
}
