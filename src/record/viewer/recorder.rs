//! The recorder itself: rows buffered into columns, events, the file and the live view.

use super::limits::LimitWatch;
use super::stream::{Buffers, CHUNK_ROWS, CUBE, Layout, Message, rotor_quat};

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};

use super::layout::{self, SeriesSpec, Shows, f32x3, quat};
use super::{FileRequest, Ghost, Live, RecorderOptions, sinks};
use crate::control::Reference;
use crate::model::{Model, frames};
use crate::record::track::Moved;
use crate::sim::{Ending, Observer, Outcome, StepRecord};

/// Steps between the points of the drawn track.
const TRACK_EVERY: u64 = 20;

/// The Rerun observer of a run.
pub struct RerunRecorder {
    reference: Reference,
    options: RecorderOptions,
    file: Option<sinks::FileOut>,
    live: Option<sinks::LiveOut>,
    ghosts: Vec<Ghost>,
    layout: Arc<Layout>,
    buffers: Buffers,
    records_seen: usize,
    energy0: Option<f64>,
    limits: LimitWatch,
    /// The supervisory stage at the last record.
    phase: Option<crate::control::Phase>,
    /// Disturbances acting at the last record (bits).
    active: u64,
    /// The centre's way over the floor, and the points of it drawn.
    track: crate::record::track::Track,
    track_points: Vec<[f32; 3]>,
    /// Whether the held start's release has been logged.
    released: bool,
    started: Instant,
    /// Things the user should be told once (viewer missing, viewer gone).
    pub notices: Vec<String>,
    /// The finished file, after [`Observer::finish`].
    pub saved: Option<PathBuf>,
    /// Why the file could not be finished (it was removed), after [`Observer::finish`]. The
    /// run itself is not failed by this, so its other results are still reported.
    pub failure: Option<String>,
}

impl RerunRecorder {
    /// A recorder writing to `file` (if any) and streaming to `live` (if any). Fails only when
    /// the file cannot be created; a missing viewer becomes a notice.
    pub fn new(
        model: &Model,
        reference: Reference,
        options: RecorderOptions,
        file: Option<FileRequest>,
        live: &Live,
        ghosts: Vec<Ghost>,
    ) -> Result<Self, std::io::Error> {
        let recording_id = format!(
            "cubli-{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0)
        );
        let mut specs = layout::series(options.with_controller, options.measured, options.raw);
        let signals = layout::signal_series(&options.channels);
        let own_signals = signals.iter().any(|s| s.path.starts_with("plots/signals"));
        specs.extend(signals);
        for (k, g) in ghosts.iter().enumerate() {
            specs.push(SeriesSpec::new(
                g.difference_path(),
                vec![
                    format!("attitude vs {} (deg)", g.name()),
                    format!("tilt vs {} (deg)", g.name()),
                    format!("wheel speed vs {} (rad/s)", g.name()),
                ],
                vec![0xC0_40_40_FF, 0x40_40_C0_FF, 0x40_A0_40_FF],
                Shows::Ghost(k),
            ));
        }
        let mut extra: Vec<(&str, &str)> = if ghosts.is_empty() {
            vec![]
        } else {
            vec![("difference from the ghosts", "plots/difference")]
        };
        extra.extend(options.raw.then_some(("raw IMU", "plots/sensors")));
        extra.extend(own_signals.then_some(("controller's signals", "plots/signals")));
        let labels: Vec<&str> = ghosts
            .iter()
            .map(|g| match g.kind {
                Some(_) => "analytic model",
                None => "estimate",
            })
            .collect();
        let blueprint = || layout::blueprint(&labels, &extra);
        let file = match file {
            Some(f) => Some(sinks::open_file(
                f.path,
                f.naming,
                &recording_id,
                blueprint(),
            )?),
            None => None,
        };
        let mut notices = Vec::new();
        let live = match sinks::open_live(live, &recording_id, blueprint) {
            Ok(l) => l,
            Err(why) => {
                notices.push(format!("live view off: {why}; the run is still recorded"));
                None
            }
        };
        let layout = Arc::new(Layout {
            model: model.clone(),
            ghost_roots: ghosts.iter().map(Ghost::root).collect(),
            specs,
            pushes: options
                .disturbances
                .iter()
                .any(|e| e.push_at(&UnitQuaternion::identity()).is_some()),
            floating: options.floating,
            properties: options.properties.clone(),
        });
        let buffers = Buffers::new(&layout);
        let mut recorder = Self {
            reference,
            options,
            file,
            live,
            ghosts,
            layout,
            buffers,
            records_seen: 0,
            energy0: None,
            limits: LimitWatch::default(),
            phase: None,
            track: Default::default(),
            track_points: Vec::new(),
            released: false,
            active: 0,
            started: Instant::now(),
            notices,
            saved: None,
            failure: None,
        };
        recorder.emit(Message::Static);
        Ok(recorder)
    }

    /// Logs `message` to the file here and queues it for the live viewer.
    fn emit(&mut self, message: Message) {
        let message = Arc::new(message);
        if let Some(f) = &self.file
            && let Err(e) = self.layout.send(&f.stream, &message)
        {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "warning: recording: {e}");
        }
        if let Some(live) = &mut self.live {
            let layout = self.layout.clone();
            let m = message.clone();
            if let Some(notice) = live.send(Box::new(move |rec| layout.send(rec, &m))) {
                self.notices.push(notice);
            }
        }
    }

    fn event(&mut self, step: u64, t: f64, level: &'static str, text: String) {
        self.emit(Message::Event {
            step,
            t,
            level,
            text,
        });
    }

    fn push_row(&mut self, r: &StepRecord) {
        let s = &r.state;
        let m = &r.motor;
        let model = &self.layout.model;
        let energy = s.energy(model);
        let e0 = *self.energy0.get_or_insert(energy);
        let rpm = 60.0 / std::f64::consts::TAU;
        let deg = frames::to_deg;
        let angles = s.angles().map(deg);
        let reference = self.reference.at(s.t).map(deg);
        let v_max = model.params.v_max;
        let k = self.records_seen;
        let telemetry = r.telemetry.unwrap_or_default();
        let raw = r.raw.unwrap_or_default();
        let v3 = |v: Vector3<f64>| [v.x, v.y, v.z];
        for (spec, buffer) in self.layout.specs.iter().zip(self.buffers.values.iter_mut()) {
            let values = match spec.shows {
                Shows::Attitude => v3(angles),
                Shows::Reference => v3(reference),
                Shows::Tilt => [deg(s.tilt()), 0.0, 0.0],
                Shows::BodyRate => v3(s.omega),
                Shows::WheelSpeed => v3(s.wheel_speed * rpm),
                Shows::Volts => v3(m.volts),
                Shows::VoltLimit => [v_max, -v_max, 0.0],
                Shows::Current => v3(m.current),
                Shows::Torque => v3(m.torque),
                Shows::Energy => [energy, e0 + r.motor_work, 0.0],
                Shows::VerticalMomentum => [s.vertical_momentum(model), 0.0, 0.0],
                Shows::Error => v3(telemetry.error.map(deg)),
                Shows::ErrorRate => v3(telemetry.error_rate.map(deg)),
                Shows::Gain(g) => std::array::from_fn(|axis| telemetry.gains[axis][g]),
                Shows::Measured => v3(r.measured.angles().map(deg)),
                Shows::Gyro => v3(raw.gyro),
                Shows::Accel => v3(raw.accel),
                Shows::Signal(c) => {
                    let v = r.signals.get(c);
                    let angle = self.options.channels.get(c).is_some_and(|c| c.is_angle());
                    [if angle { deg(v) } else { v }, 0.0, 0.0]
                }
                Shows::Ghost(g) => {
                    let gs = self.ghosts[g].state(r, k).unwrap_or(*s);
                    [
                        deg(s.q.angle_to(&gs.q)),
                        deg((s.tilt() - gs.tilt()).abs()),
                        (s.wheel_speed - gs.wheel_speed).amax(),
                    ]
                }
            };
            buffer.extend_from_slice(&values[..spec.shows.width()]);
        }
        let b = &mut self.buffers;
        b.steps.push(r.step as i64);
        b.secs.push(s.t);
        b.cube.push(quat(&s.q));
        for j in 0..3 {
            b.rotors[j].push(rotor_quat(s.wheel_angle[j]));
            let felt = -m.torque[j] * model.a.column(j) * layout::TORQUE_ARROW_SCALE;
            b.torque_vectors.push(f32x3(&felt));
        }
        b.gravity_origins.push(f32x3(&s.com_position(model)));
        if self.layout.floating {
            b.cube_translation.push(f32x3(&s.position));
            for c in r.contacts() {
                b.contact_points.push(f32x3(&c.point));
                b.contact_forces
                    .push(f32x3(&(c.force * layout::CONTACT_ARROW_SCALE)));
            }
            b.contact_counts.push(r.contact_count);
        }
        if self.layout.pushes {
            let (origin, vector) = match r.external.push {
                Some((force, point)) => (
                    point,
                    s.q.inverse_transform_vector(&force) * layout::PUSH_ARROW_SCALE,
                ),
                None => (Vector3::zeros(), Vector3::zeros()),
            };
            b.push_origins.push(f32x3(&origin));
            b.push_vectors.push(f32x3(&vector));
        }
        for (g, gb) in self.ghosts.iter().zip(b.ghosts.iter_mut()) {
            let gs = g.state(r, k).unwrap_or(*s);
            gb.0.push(quat(&gs.q));
            for j in 0..3 {
                gb.1[j].push(rotor_quat(gs.wheel_angle[j]));
            }
        }
    }

    /// Sends the buffered rows to every stream and empties the buffers.
    fn flush(&mut self) {
        if self.buffers.steps.is_empty() {
            return;
        }
        let fresh = Buffers::new(&self.layout);
        let rows = std::mem::replace(&mut self.buffers, fresh);
        self.emit(Message::Rows(Box::new(rows)));
    }

    /// An event each time a supervisory controller enters a new stage.
    fn watch_phase(&mut self, r: &StepRecord) {
        if r.phase != self.phase {
            self.phase = r.phase;
            if let Some(p) = r.phase {
                let text = format!("t = {:.3} s: {p}", r.state.t);
                self.event(r.step, r.state.t, "INFO", text);
            }
        }
    }

    /// An event where a held start is let go.
    fn watch_release(&mut self, r: &StepRecord) {
        let Some(at) = self.options.released_at_s else {
            return;
        };
        if !self.released && r.state.t >= at - 1e-9 {
            self.released = true;
            let text = format!(
                "t = {:.3} s: let go (held still since the start)",
                r.state.t
            );
            self.event(r.step, r.state.t, "INFO", text);
        }
    }

    /// On the floor: the centre's track, drawn on the floor, and an event per walked step.
    fn watch_track(&mut self, r: &StepRecord) {
        if !self.layout.floating {
            return;
        }
        let moved = self.track.observe(&self.layout.model, &r.state);
        let [x, y] = self.track.last_xy;
        if r.step.is_multiple_of(TRACK_EVERY) || moved == Moved::Step {
            self.track_points.push([x as f32, y as f32, 0.0]);
        }
        if moved == Moved::Step {
            let text = format!(
                "t = {:.3} s: step {} done, the centre at ({:.1}, {:.1}) mm",
                r.state.t,
                self.track.steps_at_s.len(),
                1e3 * x,
                1e3 * y
            );
            self.event(r.step, r.state.t, "INFO", text);
            self.emit_track(r.step, r.state.t);
        }
    }

    /// Draws the track so far.
    fn emit_track(&mut self, step: u64, t: f64) {
        if self.track_points.len() > 1 {
            self.emit(Message::Track {
                step,
                t,
                points: self.track_points.clone(),
            });
        }
    }

    fn watch_disturbances(&mut self, r: &StepRecord) {
        let now = r.external.active;
        let changed = now ^ self.active;
        if changed == 0 {
            return;
        }
        let events = self.options.disturbances.clone();
        for (k, e) in events.iter().enumerate().take(64) {
            if changed & (1 << k) == 0 {
                continue;
            }
            let starting = now & (1 << k) != 0;
            if e.kind == "impulse" && !starting {
                continue;
            }
            let text = format!(
                "t = {:.3} s: {} {}",
                r.state.t,
                e.label,
                if starting { "starts" } else { "ends" }
            );
            self.event(r.step, r.state.t, "WARN", text);
            if let Some((wheel, _)) = e.failed_wheel() {
                let name = ["A", "B", "C"][wheel];
                self.emit(Message::Mark {
                    step: r.step,
                    t: r.state.t,
                    path: format!("{CUBE}/wheel_{name}/fault"),
                    label: starting.then(|| e.label.clone()),
                });
            }
        }
        self.active = now;
    }

    /// One event per span of time a motor spends at a limit (see [`LimitWatch`]).
    fn watch_saturation(&mut self, r: &StepRecord) {
        let p = &self.layout.model.params;
        let at_volts = r.motor.volts.amax() >= p.v_max * (1.0 - 1e-9);
        let at_current = p
            .i_max
            .is_some_and(|i| r.motor.current.amax() >= i * (1.0 - 1e-9));
        if let Some(span) = self
            .limits
            .step(r.step, r.state.t, at_volts || at_current, at_current)
        {
            self.event(span.step, span.t, "WARN", span.text());
        }
    }
}

impl Observer for RerunRecorder {
    fn observe(&mut self, _model: &Model, r: &StepRecord) -> std::io::Result<()> {
        if r.step.is_multiple_of(self.options.log_every.max(1)) {
            self.push_row(r);
        }
        self.watch_saturation(r);
        self.watch_disturbances(r);
        self.watch_phase(r);
        self.watch_track(r);
        self.watch_release(r);
        self.records_seen += 1;
        if self.buffers.steps.len() >= CHUNK_ROWS {
            self.flush();
        }
        if self.options.realtime {
            let ahead = r.state.t - self.started.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
        Ok(())
    }

    fn finish(&mut self, model: &Model, outcome: &Outcome) -> std::io::Result<()> {
        if let Some(span) = self.limits.finish() {
            self.event(span.step, span.t, "WARN", span.text());
        }
        self.flush();
        self.emit_track(outcome.steps, outcome.final_state.t);
        let (level, text) = match outcome.ending {
            Ending::Completed => (
                "INFO",
                format!("run completed at t = {:.3} s", outcome.final_state.t),
            ),
            Ending::Fell { t } => (
                "WARN",
                format!(
                    "fell at t = {t:.3} s (lowest vertex {:.1} mm below the corner's plane): \
                     run stopped",
                    -1e3 * outcome.final_state.lowest_vertex_height(model)
                ),
            ),
            Ending::AtRest { t } => (
                "INFO",
                format!(
                    "at rest since t = {t:.3} s: run stopped at {:.3} s",
                    outcome.final_state.t
                ),
            ),
            Ending::NonFinite { t, step, culprit } => (
                "ERROR",
                format!("{culprit} became non-finite at t = {t:.6} s (step {step}): run stopped"),
            ),
            Ending::Lost { t, step } => (
                "ERROR",
                format!(
                    "the controller gave no command at t = {t:.6} s (step {step}): run stopped"
                ),
            ),
        };
        self.event(outcome.steps, outcome.final_state.t, level, text);
        if let Some(live) = self.live.take()
            && live.is_on()
            && !live.close()
        {
            self.notices.push(
                "the viewer did not take the last data in time; the recording file is not \
                 affected"
                    .into(),
            );
        }
        if let Some(file) = self.file.take() {
            let path = file.path().to_path_buf();
            match file.finish() {
                Ok(p) => self.saved = Some(p),
                Err(e) => {
                    self.failure = Some(format!(
                        "the recording {} could not be completed ({e}); no file was left \
                         under that name",
                        path.display()
                    ));
                }
            }
        }
        Ok(())
    }
}
