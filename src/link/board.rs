//! The controller outside the simulator as the loop's sensor and controller: the sensor half
//! sends each step's readings and keeps the reply; the controller half gives the reply's
//! command. Both hold the one session.

use std::sync::{Arc, Mutex};

use cubli_control::Real;
use cubli_control::counts::MAX_IMUS;
use cubli_protocol::message::{Reading, Reply, Step};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::session::{LinkStats, Session};
use crate::control::{Command, Controller, Reference, Telemetry};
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
    shared: Arc<Mutex<Shared>>,
    reference: Reference,
    control_every: u64,
    step: u64,
}

/// The controller half: the command of the last reply.
pub struct RemoteController {
    shared: Arc<Mutex<Shared>>,
    name: &'static str,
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

/// The halves for `session`: `control_every` as the rig's, `reference` the scene's, `name`
/// the controller's in reports.
pub fn pair(
    session: Session,
    host: HostSensing,
    reference: Reference,
    control_every: u64,
    name: &'static str,
) -> Halves {
    let shared = Arc::new(Mutex::new(Shared {
        session,
        reply: Reply::default(),
        failure: None,
    }));
    Halves {
        sensor: RemoteSensor {
            host,
            shared: shared.clone(),
            reference,
            control_every: control_every.max(1),
            step: 0,
        },
        controller: RemoteController {
            shared: shared.clone(),
            name,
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
        match shared.session.step(&step, self.step - 1) {
            Ok(reply) => {
                shared.reply = reply;
                match (estimated, reply.read) {
                    (true, Some(read)) => match unit_estimate(&read) {
                        Ok(q) => {
                            measured.q = q;
                            measured.omega = widen(read.rate);
                        }
                        Err(why) => {
                            shared.failure = Some(format!(
                                "the peer's attitude estimate at step {} {why}",
                                self.step - 1
                            ))
                        }
                    },
                    (true, None) => {
                        shared.failure = Some(format!(
                            "the peer estimates the attitude but its reply at step {} does not \
                             say what it read",
                            self.step - 1
                        ))
                    }
                    (false, _) => {}
                }
            }
            Err(e) => shared.failure = Some(e.to_string()),
        }
        measured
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
        let r = s.reply.telemetry.as_ref()?;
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

    fn fault(&self) -> Option<String> {
        self.shared.lock().ok().and_then(|s| s.failure.clone())
    }
}
