//! The controller's side of the protocol: a configuration frame builds the control crate's
//! estimator, law and allocation in f32; each step frame runs them and gives the reply. The
//! firmware's main loop finds frames with [`crate::front`] and feeds them to [`Onboard::handle`];
//! the simulator runs the same code in-process to check its link without a board.
//!
//! A step computes exactly what the simulator computes with `precision: F32`: the estimator
//! on the fused reading, the attitude angles from the quaternion, the law, and the
//! allocation on the measured wheel speeds, each in single precision.

use cubli_control::allocation::{self, Drive, Saturation};
use cubli_control::counts::Counts;
use cubli_control::estimator::Estimator;
use cubli_control::fuzzy::{Defuzz, Engine, FuzzyError, Inference, RuleTable, Variable};
use cubli_control::fuzzy_pid::FuzzyPid;
use cubli_control::lqr::Lqr;
use cubli_control::nonlinear::{Nonlinear, NonlinearGains, NonlinearModel};
use cubli_control::pid::Pid;
use cubli_control::recovery::Recovery;
use cubli_control::{Law as _, Measured, Telemetry};
use nalgebra::{Matrix3, Quaternion, SMatrix, UnitQuaternion, Vector3};

use crate::frame::{
    FrameError, HEADER, Kind, MAX_FRAME, MAX_PAYLOAD, Received, VERSION, encode, seal,
};
use crate::message::{
    self, Config, Input, Law, Read, Reading, Ready, Refusal, RefusalCode, Reply, ReplyTelemetry,
    Step,
};

/// A law, built.
#[allow(clippy::large_enum_variant)]
enum Running {
    Pid(Pid<f32>),
    FuzzyPid(FuzzyPid<f32, Inference<f32>>),
    Lqr(Lqr<f32>),
    Nonlinear(Nonlinear<f32>),
}

impl Running {
    fn update(&mut self, m: &Measured<f32>, r: &Vector3<f32>) -> (Vector3<f32>, Telemetry<f32>) {
        match self {
            Running::Pid(c) => (c.update(m, r), *c.telemetry()),
            Running::FuzzyPid(c) => (c.update(m, r), *c.telemetry()),
            Running::Lqr(c) => (c.update(m, r), *c.telemetry()),
            Running::Nonlinear(c) => (c.update(m, r), *c.telemetry()),
        }
    }
}

/// Everything a configuration builds.
struct Configured {
    drive: Drive<f32>,
    failed: Option<usize>,
    saturation: Saturation,
    /// Whether the replies carry the telemetry.
    telemetry: bool,
    /// What the steps carry.
    input: Input,
    dt: f32,
    control_dt: f32,
    estimator: Option<Estimator<f32>>,
    /// The sensors' front end, with a counted input.
    counts: Option<Counts<f32>>,
    wheels: Extended,
    law: Running,
    recovery: Option<Recovery<f32>>,
}

fn vector(x: [f32; 3]) -> Vector3<f32> {
    Vector3::new(x[0], x[1], x[2])
}

fn quaternion(q: [f32; 4]) -> UnitQuaternion<f32> {
    UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn wxyz(q: &UnitQuaternion<f32>) -> [f32; 4] {
    [q.w, q.i, q.j, q.k]
}

fn variable(v: &message::Variable) -> Result<Variable<f32>, FuzzyError> {
    Variable::from_shapes(v.min, v.max, v.shapes())
}

fn engine(rules: &message::Rules) -> Result<Engine<f32>, FuzzyError> {
    let v = &rules.variables;
    let out = |k: usize| -> Result<(Variable<f32>, RuleTable), FuzzyError> {
        Ok((variable(&v[2 + k])?, rules.rules[k]))
    };
    Engine::new(
        variable(&v[0])?,
        variable(&v[1])?,
        [out(0)?, out(1)?, out(2)?],
    )
}

/// Why a configuration cannot run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BadConfig;

/// The law a configuration names, built; a law whose numbers cannot run is refused.
fn running(law: &Law) -> Result<Running, BadConfig> {
    Ok(match law {
        Law::Pid(g) => Running::Pid(Pid::new(*g)),
        Law::FuzzyPid {
            gains,
            defuzz,
            rules,
        } => {
            if matches!(defuzz, Defuzz::Sampled(n) if *n < 2) {
                return Err(BadConfig);
            }
            let engine = engine(rules).map_err(|_| BadConfig)?;
            Running::FuzzyPid(FuzzyPid::new(
                *gains,
                Inference {
                    engine,
                    defuzz: *defuzz,
                },
            ))
        }
        Law::Lqr { k, a } => Running::Lqr(Lqr::new(
            SMatrix::from_row_slice(k),
            Matrix3::from_column_slice(a),
        )),
        Law::Nonlinear { body, j, a, gains } => {
            let [m, l, g, iw] = *body;
            let [ga, kappa, lambda, yaw] = *gains;
            // a and lambda divide and scale: a law without them cannot run.
            if !(ga > 0.0 && lambda > 0.0) || gains.iter().chain(body).any(|x| !x.is_finite()) {
                return Err(BadConfig);
            }
            Running::Nonlinear(Nonlinear::new(
                NonlinearModel {
                    m,
                    l,
                    g,
                    j: Matrix3::from_column_slice(j),
                    iw,
                    axes: Matrix3::from_column_slice(a),
                },
                NonlinearGains {
                    a: ga,
                    kappa,
                    lambda,
                    yaw,
                },
            ))
        }
    })
}

impl Configured {
    fn new(c: &Config) -> Result<Self, BadConfig> {
        let d = &c.drive;
        let numbers = [d.rm, d.kt, d.kb, d.v_max, c.dt, c.control_dt];
        if numbers.iter().any(|x| !(x.is_finite() && *x > 0.0)) || d.i_max.is_nan() {
            return Err(BadConfig);
        }
        let failed = d.failed_wheel.map(usize::from);
        let law = running(&c.law)?;
        let estimator = match c.input {
            Input::Measured => None,
            Input::Estimated { kp, ki, q0 } | Input::Counted { kp, ki, q0, .. } => {
                Some(Estimator::new(kp, ki, quaternion(q0)))
            }
        };
        let counts = match &c.input {
            Input::Counted { sensors, .. } => Some(
                Counts::new(
                    sensors.used(),
                    sensors.fusion,
                    sensors.count_angle,
                    usize::from(sensors.window),
                    c.dt,
                )
                .map_err(|_| BadConfig)?,
            ),
            _ => None,
        };
        let drive = Drive {
            a: Matrix3::from_column_slice(&d.a),
            rm: d.rm,
            kt: d.kt,
            kb: d.kb,
            v_max: d.v_max,
            i_max: d.i_max.is_finite().then_some(d.i_max),
        };
        let recovery = match c.recovery {
            None => None,
            Some(g) => {
                let ok = [g.lambda, g.engage, g.release, g.capture]
                    .iter()
                    .all(|x| x.is_finite() && *x > 0.0)
                    && g.release < g.engage
                    && (0.0..=1.0).contains(&g.band)
                    && g.yaw_budget >= 0.0;
                if !ok {
                    return Err(BadConfig);
                }
                Some(Recovery::new(g, drive))
            }
        };
        Ok(Self {
            drive,
            recovery,
            failed,
            saturation: d.saturation,
            telemetry: c.telemetry,
            input: c.input,
            dt: c.dt,
            control_dt: c.control_dt,
            estimator,
            counts,
            wheels: Extended::default(),
            law,
        })
    }
}

/// The encoders' counts, which come modulo 2^32, extended to i64 by their step-to-step
/// differences, as a firmware extends a wrapping 32-bit timer (a step moves a wheel far less
/// than 2^31 counts).
#[derive(Default)]
struct Extended {
    last: Option<([i32; 3], [i64; 3])>,
}

impl Extended {
    fn extend(&mut self, raw: [i32; 3]) -> [i64; 3] {
        let wide = match self.last {
            None => raw.map(i64::from),
            Some((was, wide)) => {
                core::array::from_fn(|j| wide[j] + i64::from(raw[j].wrapping_sub(was[j])))
            }
        };
        self.last = Some((raw, wide));
        wide
    }
}

/// The controller behind the protocol: unconfigured until a configuration frame comes.
#[derive(Default)]
pub struct Onboard {
    configured: Option<Configured>,
    /// The sequence number of the last step answered, whose reply `reply` is.
    last: Option<u16>,
    /// The last reply: the command held until the next, and the answer to its step asked
    /// again. Steps update it in place (no copy of it a step).
    reply: Reply,
    /// The step being answered, decoded in place.
    step: Step,
    ready: Ready,
    stack: u32,
    /// Telemetry left out whatever the configuration asks.
    lean: bool,
    out: OutFrame,
}

/// Room for the one frame a handled frame answers with.
struct OutFrame([u8; MAX_FRAME]);

impl Default for OutFrame {
    fn default() -> Self {
        Self([0; MAX_FRAME])
    }
}

impl Onboard {
    /// A controller whose replies count `ready.ticks` at `ready.clock_hz`.
    pub fn new(ready: Ready) -> Self {
        Self {
            ready,
            ..Self::default()
        }
    }

    /// A controller that leaves the telemetry out of its replies even when the configuration
    /// asks for it: the shortest replies, for the fastest lockstep on a serial line.
    pub fn without_telemetry(mut self) -> Self {
        self.lean = true;
        self
    }

    /// Notes the deepest the stack has been, bytes: the replies' telemetry reports it.
    pub fn note_stack(&mut self, bytes: u32) {
        self.stack = bytes;
    }

    /// Whether a configuration has been taken.
    pub fn is_configured(&self) -> bool {
        self.configured.is_some()
    }

    /// The answer to a received frame (or to a frame the decoder refused): the bytes to
    /// send. `ticks` runs the step's computation and returns the ticks it took (the firmware
    /// reads its cycle counter around it; pass `|f| { f(); 0 }` where nothing counts).
    pub fn handle(
        &mut self,
        frame: Result<Received<'_>, FrameError>,
        ticks: impl FnOnce(&mut dyn FnMut()) -> u32,
    ) -> &[u8] {
        let f = match frame {
            Ok(f) => f,
            Err(e) => {
                let code = match e {
                    FrameError::Crc { .. } => RefusalCode::Crc,
                    FrameError::Version { .. } => RefusalCode::Version,
                    FrameError::Length { .. } => RefusalCode::Length,
                    FrameError::Kind { .. } => RefusalCode::Kind,
                };
                return self.refuse(code, e.seq());
            }
        };
        match f.kind {
            Kind::Config => {
                // A tag with no meaning is a configuration this peer cannot run; a payload
                // that ends early or runs on is of the wrong length.
                let config = match Config::decode(f.payload) {
                    Ok(c) => c,
                    Err(message::Malformed::Tag { .. }) => {
                        return self.refuse(RefusalCode::Config, f.seq);
                    }
                    Err(_) => return self.refuse(RefusalCode::Length, f.seq),
                };
                match Configured::new(&config) {
                    Ok(mut c) => {
                        c.telemetry &= !self.lean;
                        self.configured = Some(c);
                        self.last = None;
                        self.reply = Reply::default();
                        let mut payload = [0u8; Ready::MAX];
                        let n = self.ready.encode(&mut payload).len();
                        self.send(Kind::Ready, f.seq, &payload[..n])
                    }
                    Err(BadConfig) => self.refuse(RefusalCode::Config, f.seq),
                }
            }
            Kind::Step => {
                let stack = self.stack;
                let Some(c) = self.configured.as_mut() else {
                    return self.refuse(RefusalCode::NotConfigured, f.seq);
                };
                if self.step.decode_into(f.payload, &c.input).is_err() {
                    return self.refuse(RefusalCode::Length, f.seq);
                }
                if self.last != Some(f.seq) {
                    let (step, reply) = (&self.step, &mut self.reply);
                    let n = ticks(&mut || c.step(step, reply, stack));
                    self.reply.ticks = n;
                    self.last = Some(f.seq);
                }
                // Encoded straight into the outgoing frame.
                let room: &mut [u8; Reply::MAX] = (&mut self.out.0[HEADER..HEADER + Reply::MAX])
                    .try_into()
                    .expect("a frame has room for the largest reply");
                let n = self.reply.encode(room).len();
                let n = seal(Kind::Reply, f.seq, n, &mut self.out.0).unwrap_or(0);
                &self.out.0[..n]
            }
            Kind::Ready | Kind::Reply | Kind::Refused => self.refuse(RefusalCode::Kind, f.seq),
        }
    }

    fn refuse(&mut self, code: RefusalCode, seq: u16) -> &[u8] {
        let payload = Refusal {
            code,
            version: VERSION,
            seq,
        }
        .encode();
        self.send(Kind::Refused, seq, &payload)
    }

    fn send(&mut self, kind: Kind, seq: u16, payload: &[u8]) -> &[u8] {
        debug_assert!(payload.len() <= MAX_PAYLOAD);
        let n = encode(kind, seq, payload, &mut self.out.0).unwrap_or(0);
        &self.out.0[..n]
    }
}

impl Configured {
    /// One step, into the last reply: the estimator (if any) every step, the law and the
    /// allocation when the step asks for them (else the reply's command stays).
    fn step(&mut self, s: &Step, reply: &mut Reply, stack: u32) {
        let (q, rate, wheel) = match (&mut self.estimator, &s.reading) {
            (
                Some(e),
                Reading::Imu {
                    gyro,
                    force,
                    wheel_speed,
                },
            ) => {
                let force = force.map(vector);
                let (q, rate) = e.update(&vector(*gyro), force.as_ref(), self.dt);
                (q, rate, vector(*wheel_speed))
            }
            (Some(e), Reading::Counts { imus, wheels, .. }) => {
                let (gyro, force, speed) = match self.counts.as_mut() {
                    Some(c) => c.reading(&imus[..c.imus()], self.wheels.extend(*wheels)),
                    None => (Vector3::zeros(), None, Vector3::zeros()),
                };
                let (q, rate) = e.update(&gyro, force.as_ref(), self.dt);
                (q, rate, speed)
            }
            (
                _,
                Reading::State {
                    q,
                    omega,
                    wheel_speed,
                },
            ) => (quaternion(*q), vector(*omega), vector(*wheel_speed)),
            // A step decodes as its configuration's input says: a reading to estimate from
            // comes with an estimator.
            (None, _) => (
                UnitQuaternion::identity(),
                Vector3::zeros(),
                Vector3::zeros(),
            ),
        };
        if self.estimator.is_some() {
            reply.read = Some(Read {
                q: wxyz(&q),
                rate: rate.into(),
            });
        }
        if !s.control {
            return;
        }
        let m = Measured::from_attitude(&q, rate, wheel, self.control_dt);
        let (torque, t) = self.law.update(&m, &vector(s.reference));
        let volts = allocation::volts_saturating(
            &self.drive,
            &torque,
            &wheel,
            self.failed,
            self.saturation,
        );
        // The law runs every step so that its filters follow the state it takes over.
        match self.recovery.as_mut().and_then(|r| r.update(&m)) {
            Some(v) => {
                reply.volts = v.into();
                reply.torque = [f32::NAN; 3];
            }
            None => {
                reply.volts = volts.into();
                reply.torque = torque.into();
            }
        }
        if self.telemetry {
            let mut gains = [0.0; 9];
            for (k, g) in t.gains.iter().enumerate() {
                gains[3 * k..3 * k + 3].copy_from_slice(g);
            }
            reply.telemetry = Some(ReplyTelemetry {
                error: t.error.into(),
                error_rate: t.error_rate.into(),
                gains,
                stack,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Decoder;

    #[test]
    fn encoder_counts_past_i32_are_extended_across_the_wrap() {
        let mut e = Extended::default();
        let mut wide = [i64::from(i32::MAX) - 5, -7, 3];
        for _ in 0..40 {
            assert_eq!(e.extend(wide.map(|w| w as i32)), wide);
            wide = [wide[0] + 1_000_003, wide[1] - 2_000_000_011, wide[2] + 3];
        }
        assert!(wide[0] > i64::from(i32::MAX) && wide[1] < 40 * -2_000_000_000);
    }

    /// The frames `bytes` decode to, as (kind, seq, payload).
    fn answers(
        board: &mut Onboard,
        kind: Kind,
        seq: u16,
        payload: &[u8],
    ) -> (Kind, u16, std::vec::Vec<u8>) {
        let mut frame = [0u8; MAX_FRAME];
        let n = encode(kind, seq, payload, &mut frame).unwrap();
        let mut d = Decoder::new();
        let mut got = None;
        for &b in &frame[..n] {
            if let Some(f) = d.push(b) {
                let out = board.handle(f, |f| {
                    f();
                    7
                });
                let mut back = Decoder::new();
                for &c in out {
                    if let Some(Ok(r)) = back.push(c) {
                        got = Some((r.kind, r.seq, r.payload.to_vec()));
                    }
                }
            }
        }
        got.expect("one answer")
    }

    #[test]
    fn steps_before_the_configuration_are_refused_and_a_repeated_step_is_not_recomputed() {
        let mut board = Onboard::new(Ready::default());
        let step = Step {
            control: true,
            reading: Reading::State {
                q: [0.9999, 0.01, 0.0, 0.0],
                omega: [0.0; 3],
                wheel_speed: [0.0; 3],
            },
            ..Step::default()
        };
        let mut step_buf = [0u8; Step::MAX];
        let step = step.encode(&mut step_buf).to_vec();
        let (kind, seq, p) = answers(&mut board, Kind::Step, 1, &step);
        assert_eq!((kind, seq), (Kind::Refused, 1));
        assert_eq!(
            Refusal::decode(&p).unwrap().code,
            RefusalCode::NotConfigured
        );
        let mut buf = [0u8; MAX_PAYLOAD];
        let mut bad = Config::sample();
        bad.drive.failed_wheel = Some(3);
        let (kind, _, p) = answers(&mut board, Kind::Config, 2, bad.encode(&mut buf).unwrap());
        assert_eq!(kind, Kind::Refused);
        assert_eq!(Refusal::decode(&p).unwrap().code, RefusalCode::Config);
        let (kind, _, _) = answers(
            &mut board,
            Kind::Config,
            3,
            Config::sample().encode(&mut buf).unwrap(),
        );
        assert_eq!(kind, Kind::Ready);
        // The integral moves the command from step to step; the same sequence number again
        // gets the same reply, the next one a new one.
        let first = answers(&mut board, Kind::Step, 4, &step);
        let again = answers(&mut board, Kind::Step, 4, &step);
        let next = answers(&mut board, Kind::Step, 5, &step);
        assert_eq!(first, again);
        let volts = |p: &[u8]| Reply::decode(p, 0).unwrap().volts;
        assert_ne!(volts(&first.2), volts(&next.2));
        let reply = Reply::decode(&first.2, 0).unwrap();
        assert_eq!(reply.ticks, 7);
        assert_eq!(reply.read, None, "the host has the state it sent");
        assert!(reply.telemetry.is_some(), "asked for");
    }

    #[test]
    fn telemetry_is_sent_as_asked_and_never_by_a_board_without_it() {
        let mut buf = [0u8; MAX_PAYLOAD];
        let step = Step {
            control: true,
            ..Step::default()
        };
        let mut step_buf = [0u8; Step::MAX];
        let step = step.encode(&mut step_buf).to_vec();
        for (asked, lean, sent) in [
            (true, false, true),
            (false, false, false),
            (true, true, false),
        ] {
            let mut board = Onboard::new(Ready::default());
            if lean {
                board = board.without_telemetry();
            }
            let c = Config {
                telemetry: asked,
                ..Config::sample()
            };
            answers(&mut board, Kind::Config, 1, c.encode(&mut buf).unwrap());
            let (kind, _, p) = answers(&mut board, Kind::Step, 2, &step);
            assert_eq!(kind, Kind::Reply);
            let reply = Reply::decode(&p, 0).unwrap();
            assert_eq!(
                reply.telemetry.is_some(),
                sent,
                "asked {asked}, lean {lean}"
            );
            assert_eq!(p.len(), Reply::size(false, sent));
        }
    }

    #[test]
    fn an_unknown_tag_is_a_configuration_refused_and_a_cut_payload_a_wrong_length() {
        let mut board = Onboard::new(Ready::default());
        let mut buf = [0u8; MAX_PAYLOAD];
        let bytes = Config::sample().encode(&mut buf).unwrap().to_vec();
        // The failed wheel at 56, the saturation at 57, the telemetry at 58; with the measured
        // state as input, the law's tag follows the input's at 67.
        assert_eq!(bytes[56..59], [255, 0, 1]);
        assert_eq!((bytes[67], bytes[68]), (0, 1));
        let code = |board: &mut Onboard, payload: &[u8], seq: u16| {
            let (kind, s, p) = answers(board, Kind::Config, seq, payload);
            assert_eq!(
                (kind, s),
                (Kind::Refused, seq),
                "a refusal carries the frame's number"
            );
            let r = Refusal::decode(&p).unwrap();
            assert_eq!(r.seq, seq);
            r.code
        };
        for (at, tag) in [(56, 3), (57, 2), (58, 2), (67, 7), (68, 9)] {
            let mut unknown = bytes.clone();
            unknown[at] = tag;
            assert_eq!(code(&mut board, &unknown, 10), RefusalCode::Config);
        }
        assert_eq!(
            code(&mut board, &bytes[..bytes.len() - 1], 11),
            RefusalCode::Length
        );
        let mut longer = bytes.clone();
        longer.extend([1, 0]);
        assert_eq!(code(&mut board, &longer, 12), RefusalCode::Length);
        let (kind, seq, _) = answers(&mut board, Kind::Config, 13, &bytes);
        assert_eq!(
            (kind, seq),
            (Kind::Ready, 13),
            "ready carries the configuration's number"
        );
    }
}
