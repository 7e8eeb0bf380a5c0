//! The controller outside the simulator as the loop's sensor and controller: the sensor half
//! sends each step's readings and keeps the reply; the controller half gives the reply's
//! command. Both hold the one session.

use std::sync::{Arc, Mutex};

use cubli_control::Real;
use cubli_control::counts::MAX_IMUS;
use cubli_protocol::message::{Mode, Reading, Reply, Step};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::session::{LinkStats, Session};
use crate::control::{Command, Controller, DriveMode, Drivers, Reference, Signals, Telemetry};
use crate::model::CubeState;
use crate::sensing::{Raw, Sensing, Sensor};

/// The session and what its last exchange gave.
struct Shared {
    session: Session,
    reply: Reply,
    failure: Option<String>,
}

/// A handle on the link that outlives the run, to read its counters afterwards.
#[derive(Clone)]
pub struct LinkHandle(Arc<Mutex<Shared>>);

impl LinkHandle {
    /// What the link counted.
    pub fn stats(&self) -> LinkStats {
        self.0.lock().map(|s| s.session.stats()).unwrap_or_default()
    }

    /// Why the link failed, if it did.
    pub fn failure(&self) -> Option<String> {
        self.0.lock().ok().and_then(|s| s.failure.clone())
    }
}

/// What the host measures before the peer: the scene's sensing up to the estimator (the
/// peer estimates), or a state sensor (the peer reads the measured state).
pub enum HostSensing {
    /// IMUs and encoders; the peer runs the estimator.
    Readings(Box<Sensing>),
    /// IMUs and encoders that count; the peer runs their front end and the estimator.
    Counts(Box<Sensing>),
    /// The measured state (ideal, noisy, or estimated here).
    State(Box<dyn Sensor>),
}

/// The sensor half: sends each step's readings, returns what the peer's law reads.
pub struct RemoteSensor {
    host: HostSensing,
    has_brakes: bool,
    shared: Arc<Mutex<Shared>>,
    reference: Reference,
    control_every: u64,
    step: u64,
}

/// The controller half: the command of the last reply.
pub struct RemoteController {
    shared: Arc<Mutex<Shared>>,
    name: &'static str,
    /// The peer's channels, then the telemetry's where the replies carry it.
    channels: Vec<crate::control::Channel>,
    telemetry: bool,
    /// The scene's mechanical brake, N m: the most a peer's brake command gets.
    brake_nm: Option<f64>,
}

/// The two halves of a peer in the loop, and the handle that reads its counters.
pub struct Halves {
    /// What the loop reads through.
    pub sensor: RemoteSensor,
    /// What gives the loop its commands.
    pub controller: RemoteController,
    /// The counters.
    pub handle: LinkHandle,
}

/// The halves for `session` (configured): `control_every` as the rig's, `reference` the
/// scene's, `name` the controller's in reports, `brake_nm` the scene's brake torque, if it has
/// brakes; `telemetry`: the replies carry a board's telemetry, recorded as its channels.
pub fn pair(
    session: Session,
    host: HostSensing,
    reference: Reference,
    control_every: u64,
    name: &'static str,
    brake_nm: Option<f64>,
    telemetry: bool,
) -> Halves {
    let mut channels = session.channels().to_vec();
    if telemetry {
        channels.extend(crate::control::signals::telemetry_channels());
    }
    let shared = Arc::new(Mutex::new(Shared {
        session,
        reply: Reply::default(),
        failure: None,
    }));
    Halves {
        sensor: RemoteSensor {
            host,
            has_brakes: brake_nm.is_some(),
            shared: shared.clone(),
            reference,
            control_every: control_every.max(1),
            step: 0,
        },
        controller: RemoteController {
            shared: shared.clone(),
            name,
            channels,
            telemetry,
            brake_nm,
        },
        handle: LinkHandle(shared),
    }
}

/// `v` rounded to f32 by the cast `precision: F32` rounds with.
fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    v.cast::<f32>().into()
}

/// How far from 1 the norm of a peer's attitude estimate may be: an f32 estimator that
/// renormalises stays within a few 1e-7.
const UNIT_NORM_TOLERANCE: f64 = 1e-3;

/// A peer's estimate as the run takes it: finite, its quaternion of unit norm; else why not.
/// A bad estimate ends the run, as a non-finite command does: recorded as the measured
/// attitude, it would read as upright (a zero quaternion) or fill the rows with NaN.
fn unit_estimate(read: &cubli_protocol::message::Read) -> Result<UnitQuaternion<f64>, String> {
    let [w, i, j, k] = read.q.map(f32::to_f64);
    if !read.q.iter().chain(&read.rate).all(|x| x.is_finite()) {
        return Err(format!(
            "is not finite: attitude ({w}, {i}, {j}, {k}), rate {:?} rad/s",
            read.rate
        ));
    }
    let q = Quaternion::new(w, i, j, k);
    if (q.norm() - 1.0).abs() > UNIT_NORM_TOLERANCE {
        return Err(format!(
            "is not a unit quaternion: ({w}, {i}, {j}, {k}), norm {}",
            crate::format::num(q.norm())
        ));
    }
    Ok(UnitQuaternion::new_unchecked(q))
}

/// A reply's f32 vector, widened (exactly).
fn widen(v: [f32; 3]) -> Vector3<f64> {
    Vector3::from(v).cast()
}

/// What the peer's law read at step `at`, into `measured`: a peer that estimates must say,
/// one reading the state may (then that is recorded); else why the run cannot go on.
fn read_into(
    measured: &mut CubeState,
    reply: &Reply,
    estimated: bool,
    at: u64,
) -> Result<(), String> {
    match (estimated, reply.read) {
        (_, Some(read)) => {
            let what = if estimated { "estimate" } else { "reading" };
            let q = unit_estimate(&read)
                .map_err(|why| format!("the peer's attitude {what} at step {at} {why}"))?;
            measured.q = q;
            measured.omega = widen(read.rate);
            Ok(())
        }
        (true, None) => Err(format!(
            "the peer estimates the attitude but its reply at step {at} does not say what it read"
        )),
        (false, None) => Ok(()),
    }
}

impl RemoteSensor {
    /// Why a reply's brake command cannot be taken: it engages a brake the scene does not
    /// have, or asks a torque that is not a number.
    fn brake_fault(&self, reply: &Reply) -> Option<String> {
        let d = reply.drivers.as_ref()?;
        let wheel = d.brake.iter().position(|b| b.is_nan() || *b > 0.0)?;
        let name = ["A", "B", "C"][wheel];
        if d.brake[wheel].is_nan() {
            return Some(format!("the peer's brake torque for wheel {name} is NaN"));
        }
        (!self.has_brakes).then(|| {
            format!(
                "the peer engages wheel {name}'s brake ({} N m), but the scene has no brakes \
                 (actuator.brake)",
                crate::format::num(f64::from(d.brake[wheel]))
            )
        })
    }
}

impl Sensor for RemoteSensor {
    fn raw(&self) -> Option<Raw> {
        match &self.host {
            HostSensing::Readings(s) | HostSensing::Counts(s) => s.raw(),
            HostSensing::State(s) => s.raw(),
        }
    }

    fn measure(&mut self, truth: &CubeState) -> CubeState {
        let control = self.step.is_multiple_of(self.control_every);
        self.step += 1;
        let reference = crate::control::law::target::<f32>(&self.reference, truth.t);
        let (step, mut measured, estimated) = match &mut self.host {
            HostSensing::Readings(s) => {
                let r = s.read(truth);
                let mut m = *truth;
                m.wheel_angle = r.wheel_angle;
                m.wheel_speed = r.wheel_speed;
                let step = Step {
                    control,
                    reference: reference.into(),
                    reading: Reading::Imu {
                        gyro: f32s(&r.gyro),
                        force: r.force.as_ref().map(f32s),
                        wheel_speed: f32s(&r.wheel_speed),
                    },
                };
                (step, m, true)
            }
            HostSensing::Counts(s) => {
                let c = s.read_counts(truth);
                let mut m = *truth;
                m.wheel_angle = c.wheel_angle;
                m.wheel_speed = c.wheel_speed;
                let mut imus = [[0i16; 6]; MAX_IMUS];
                for (o, i) in imus.iter_mut().zip(&c.imus) {
                    *o = *i;
                }
                let step = Step {
                    control,
                    reference: reference.into(),
                    reading: Reading::Counts {
                        imus,
                        n: c.imus.len().min(MAX_IMUS) as u8,
                        // Modulo 2^32, as a 32-bit timer counts: the board takes differences.
                        wheels: c.wheels.map(|w| w as i32),
                    },
                };
                (step, m, true)
            }
            HostSensing::State(s) => {
                let m = s.measure(truth);
                let q = m.q.cast::<f32>();
                let step = Step {
                    control,
                    reference: reference.into(),
                    reading: Reading::State {
                        q: [q.w, q.i, q.j, q.k],
                        omega: f32s(&m.omega),
                        wheel_speed: f32s(&m.wheel_speed),
                    },
                };
                (step, m, false)
            }
        };
        let Ok(mut shared) = self.shared.lock() else {
            return measured;
        };
        if shared.failure.is_some() {
            return measured;
        }
        let at = self.step - 1;
        match shared.session.step(&step, at) {
            Ok(reply) => {
                shared.reply = reply;
                let brake = || match self.brake_fault(&reply) {
                    Some(why) => Err(format!("at step {at}, {why}")),
                    None => Ok(()),
                };
                if let Err(why) =
                    read_into(&mut measured, &reply, estimated, at).and_then(|()| brake())
                {
                    shared.failure = Some(why);
                }
            }
            Err(e) => shared.failure = Some(e.to_string()),
        }
        measured
    }
}

impl RemoteController {
    /// The telemetry a reply carries, in the simulator's layout.
    fn telemetry_of(&self, reply: &Reply) -> Option<Telemetry> {
        let r = reply.telemetry.as_ref()?;
        let mut gains = [[0.0; 3]; 3];
        for (k, g) in gains.iter_mut().enumerate() {
            *g = [0, 1, 2].map(|i| r.gains[3 * k + i].to_f64());
        }
        Some(Telemetry {
            error: widen(r.error),
            error_rate: widen(r.error_rate),
            gains,
        })
    }
}

impl Controller for RemoteController {
    fn name(&self) -> &'static str {
        self.name
    }

    fn update(&mut self, _measured: &CubeState, _dt: f64) -> Command {
        match self.shared.lock() {
            // A torque of NaN: the volts come from the recovery law, not an allocation.
            Ok(s) if s.failure.is_none() && s.reply.torque.iter().any(|t| t.is_nan()) => {
                Command::Volts(widen(s.reply.volts))
            }
            Ok(s) if s.failure.is_none() => Command::Allocated {
                volts: widen(s.reply.volts),
                torque: widen(s.reply.torque),
            },
            _ => Command::Volts(Vector3::zeros()),
        }
    }

    fn telemetry(&self) -> Option<Telemetry> {
        let s = self.shared.lock().ok()?;
        self.telemetry_of(&s.reply)
    }

    fn fault(&self) -> Option<String> {
        self.shared.lock().ok().and_then(|s| s.failure.clone())
    }

    fn channels(&self) -> Vec<crate::control::Channel> {
        self.channels.clone()
    }

    fn signals(&self) -> Signals {
        let mut out = Signals::default();
        let Ok(s) = self.shared.lock() else {
            return out;
        };
        let named = self.channels.len() - if self.telemetry { 15 } else { 0 };
        let values = s
            .reply
            .signals
            .as_ref()
            .map(|v| v.as_slice())
            .unwrap_or(&[]);
        out.extend((0..named).map(|k| values.get(k).map_or(f64::NAN, |v| f64::from(*v))));
        if self.telemetry {
            out.extend(crate::control::signals::telemetry_values(
                self.telemetry_of(&s.reply).as_ref(),
            ));
        }
        out
    }

    fn drivers(&self) -> Drivers {
        let Ok(s) = self.shared.lock() else {
            return Drivers::default();
        };
        let Some(d) = s.reply.drivers.filter(|_| s.failure.is_none()) else {
            return Drivers::default();
        };
        let cap = self.brake_nm.unwrap_or(0.0);
        Drivers {
            modes: d.modes.map(|m| match m {
                Mode::Drive => DriveMode::Drive,
                Mode::Coast => DriveMode::Coast,
                Mode::Short => DriveMode::Short,
            }),
            brake: d.brake.map(|b| f64::from(b).clamp(0.0, cap)),
        }
    }
}
