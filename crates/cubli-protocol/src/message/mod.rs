//! The payloads: what each kind of frame carries, field by field, with their encoding
//! (little-endian `f32`, `u8`, `u16`, `u32`, in the order of the fields below). A step's and
//! a reply's layout follow the configuration: a step carries what its input kind reads, a
//! reply what its first byte says it carries.

mod codec;
mod config;

pub use codec::{Malformed, Reader, Writer};
pub use config::{Config, Drive, Input, Law, MAX_TERMS, Rules, Sensors, Variable};

use cubli_control::counts::{ImuCounts, MAX_IMUS};

/// What a step frame carries besides the reference: what the configuration's input kind reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// With [`Input::Measured`]: the measured state.
    State {
        /// The attitude (w, x, y, z), body to world.
        q: [f32; 4],
        /// The body rate, rad/s, in B.
        omega: [f32; 3],
        /// The wheel speeds relative to the cube, rad/s.
        wheel_speed: [f32; 3],
    },
    /// With [`Input::Estimated`]: the fused IMU reading.
    Imu {
        /// The fused gyro rate, rad/s, in B.
        gyro: [f32; 3],
        /// The fused specific force of a point at rest (B, m/s^2), if the IMUs give one.
        force: Option<[f32; 3]>,
        /// The wheel speeds relative to the cube, rad/s.
        wheel_speed: [f32; 3],
    },
    /// With [`Input::Counted`]: the sensors' counts.
    Counts {
        /// Every IMU's registers, the first `n` used (in the configuration's order).
        imus: [ImuCounts; MAX_IMUS],
        /// How many IMUs (the configuration's number).
        n: u8,
        /// The wheel encoders' counts.
        wheels: [i32; 3],
    },
}

impl Default for Reading {
    fn default() -> Self {
        Reading::State {
            q: [1.0, 0.0, 0.0, 0.0],
            omega: [0.0; 3],
            wheel_speed: [0.0; 3],
        }
    }
}

/// The step frame: the readings at the start of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// Run the law this step (else only the estimator, and the last command holds).
    pub control: bool,
    /// The attitude reference (alpha, beta, gamma), rad.
    pub reference: [f32; 3],
    /// The state, the IMU reading or the counts.
    pub reading: Reading,
}

const CONTROL: u8 = 1;
const FORCE: u8 = 2;

impl Step {
    /// The payload with the measured state, bytes.
    pub const STATE: usize = 53;
    /// The payload with the IMU reading without its specific force, bytes.
    pub const IMU: usize = 37;
    /// The specific force's bytes.
    pub const FORCE: usize = 12;
    /// The payload with counts, before the IMUs' (flags, reference, encoder counts), bytes.
    pub const COUNTS: usize = 25;
    /// One IMU's counts, bytes.
    pub const IMU_COUNTS: usize = 12;
    /// The largest payload, bytes (the counts of eight IMUs).
    pub const MAX: usize = Self::COUNTS + MAX_IMUS * Self::IMU_COUNTS;

    /// The payload's size with `input` (`force`: the IMUs give a specific force), bytes.
    pub fn size(input: &Input, force: bool) -> usize {
        match input {
            Input::Measured => Self::STATE,
            Input::Estimated { .. } if force => Self::IMU + Self::FORCE,
            Input::Estimated { .. } => Self::IMU,
            Input::Counted { sensors, .. } => {
                Self::COUNTS + sensors.used().len() * Self::IMU_COUNTS
            }
        }
    }

    /// Writes the payload into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8; Self::MAX]) -> &'a [u8] {
        let mut w = Writer::new(out);
        let force = matches!(self.reading, Reading::Imu { force: Some(_), .. });
        w.u8(if self.control { CONTROL } else { 0 } | if force { FORCE } else { 0 });
        w.f32s(&self.reference);
        match &self.reading {
            Reading::State {
                q,
                omega,
                wheel_speed,
            } => {
                w.f32s(q);
                w.f32s(omega);
                w.f32s(wheel_speed);
            }
            Reading::Imu {
                gyro,
                force,
                wheel_speed,
            } => {
                w.f32s(gyro);
                if let Some(f) = force {
                    w.f32s(f);
                }
                w.f32s(wheel_speed);
            }
            Reading::Counts { imus, n, wheels } => {
                for one in imus.iter().take(usize::from(*n).min(MAX_IMUS)) {
                    w.i16s(one);
                }
                w.i32s(wheels);
            }
        }
        w.finish().unwrap_or_default()
    }

    /// Reads a payload sent under `input`.
    pub fn decode(data: &[u8], input: &Input) -> Result<Self, Malformed> {
        let mut step = Step::default();
        step.decode_into(data, input)?;
        Ok(step)
    }

    /// Reads a payload sent under `input` into this step, in place (the counts' arrays are not
    /// cleared and copied each step). On an error the step holds a part of the payload.
    pub fn decode_into(&mut self, data: &[u8], input: &Input) -> Result<(), Malformed> {
        let mut r = Reader::new(data);
        let flags = r.u8()?;
        let imu = matches!(input, Input::Estimated { .. });
        if flags > CONTROL | FORCE || (!imu && flags & FORCE != 0) {
            return Err(Malformed::tag("flags", flags));
        }
        self.control = flags & CONTROL != 0;
        self.reference = r.f32s()?;
        match input {
            Input::Estimated { .. } => {
                self.reading = Reading::Imu {
                    gyro: r.f32s()?,
                    force: if flags & FORCE != 0 {
                        Some(r.f32s()?)
                    } else {
                        None
                    },
                    wheel_speed: r.f32s()?,
                }
            }
            Input::Measured => {
                self.reading = Reading::State {
                    q: r.f32s()?,
                    omega: r.f32s()?,
                    wheel_speed: r.f32s()?,
                }
            }
            Input::Counted { sensors, .. } => {
                if !matches!(self.reading, Reading::Counts { .. }) {
                    self.reading = Reading::Counts {
                        imus: [[0; 6]; MAX_IMUS],
                        n: 0,
                        wheels: [0; 3],
                    };
                }
                let Reading::Counts { imus, n, wheels } = &mut self.reading else {
                    return Err(Malformed::tag("reading", 0));
                };
                for one in imus.iter_mut().take(sensors.used().len()) {
                    *one = r.i16s()?;
                }
                *n = sensors.n;
                *wheels = r.i32s()?;
            }
        }
        r.end()
    }
}

/// What the law read: the estimate, where the controller estimates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Read {
    /// The attitude (w, x, y, z).
    pub q: [f32; 4],
    /// The body rate, rad/s (bias-corrected).
    pub rate: [f32; 3],
}

/// What the law did, for the record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReplyTelemetry {
    /// The law's errors per axis (reference - angle), rad.
    pub error: [f32; 3],
    /// The error rates per axis, rad/s.
    pub error_rate: [f32; 3],
    /// (kp, ki, kd) of alpha, then of beta, then of gamma.
    pub gains: [f32; 9],
    /// The deepest the controller's stack has been so far, bytes (0: not measured).
    pub stack: u32,
}

/// How a driver drives its wheel over a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum Mode {
    /// The bridge applies the reply's volts.
    #[default]
    Drive = 0,
    /// The bridge is open (every switch off): no current but through its diodes, when the
    /// back-EMF exceeds the supply.
    Coast = 1,
    /// The winding is shorted (both low switches on): the back-EMF brakes the wheel.
    Short = 2,
}

impl Mode {
    /// The mode of a byte, if it names one.
    pub fn of(byte: u8) -> Option<Self> {
        [Mode::Drive, Mode::Coast, Mode::Short]
            .into_iter()
            .find(|m| *m as u8 == byte)
    }
}

/// The drivers' command beside the volts: each wheel's mode and its mechanical brake.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drivers {
    /// Wheels A, B, C.
    pub modes: [Mode; 3],
    /// The most torque each wheel's mechanical brake may hold, N m (0: released; the host
    /// caps it at the scene's brake, and refuses it where the scene has none).
    pub brake: [f32; 3],
}

/// The most channels a peer names.
pub const MAX_CHANNELS: usize = 16;
/// The longest channel name, bytes.
pub const MAX_NAME: usize = 32;
/// The longest unit, bytes.
pub const MAX_UNIT: usize = 16;

/// A signal a peer names in its ready frame and sends a value of in every reply: its name
/// (ASCII letters, digits, `_`, `.`, `-`; a CSV column and a plot's path) and unit (printable
/// ASCII without a comma; may be empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Channel {
    name: [u8; MAX_NAME],
    name_len: u8,
    unit: [u8; MAX_UNIT],
    unit_len: u8,
}

/// Why a channel's name or unit was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BadChannel {
    /// An empty name, or one over [`MAX_NAME`] bytes.
    NameLength,
    /// A byte a name may not hold.
    NameByte(u8),
    /// A unit over [`MAX_UNIT`] bytes.
    UnitLength,
    /// A byte a unit may not hold.
    UnitByte(u8),
    /// The name of an earlier channel (its index).
    Repeats(u8),
    /// More than [`MAX_CHANNELS`].
    TooMany(u8),
}

impl core::fmt::Display for BadChannel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BadChannel::NameLength => write!(f, "its name is empty or over {MAX_NAME} bytes"),
            BadChannel::NameByte(b) => write!(
                f,
                "its name holds byte 0x{b:02x}; a name is ASCII letters, digits, '_', '.' or '-'"
            ),
            BadChannel::UnitLength => write!(f, "its unit is over {MAX_UNIT} bytes"),
            BadChannel::UnitByte(b) => write!(
                f,
                "its unit holds byte 0x{b:02x}; a unit is printable ASCII without a comma"
            ),
            BadChannel::Repeats(k) => write!(f, "its name repeats channel {k}'s"),
            BadChannel::TooMany(n) => write!(f, "{n} channels named; at most {MAX_CHANNELS}"),
        }
    }
}

impl Channel {
    /// A channel named `name` in `unit`, or why not.
    pub fn new(name: &str, unit: &str) -> Result<Self, BadChannel> {
        let (n, u) = (name.as_bytes(), unit.as_bytes());
        if n.is_empty() || n.len() > MAX_NAME {
            return Err(BadChannel::NameLength);
        }
        if let Some(b) = n
            .iter()
            .find(|b| !(b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-')))
        {
            return Err(BadChannel::NameByte(*b));
        }
        if u.len() > MAX_UNIT {
            return Err(BadChannel::UnitLength);
        }
        if let Some(b) = u.iter().find(|b| !(0x20..0x7f).contains(*b) || **b == b',') {
            return Err(BadChannel::UnitByte(*b));
        }
        let mut c = Channel {
            name_len: n.len() as u8,
            unit_len: u.len() as u8,
            ..Channel::default()
        };
        c.name[..n.len()].copy_from_slice(n);
        c.unit[..u.len()].copy_from_slice(u);
        Ok(c)
    }

    /// Its name.
    pub fn name(&self) -> &str {
        core::str::from_utf8(&self.name[..usize::from(self.name_len)]).unwrap_or("")
    }

    /// Its unit ("" when none was given).
    pub fn unit(&self) -> &str {
        core::str::from_utf8(&self.unit[..usize::from(self.unit_len)]).unwrap_or("")
    }
}

/// Up to [`MAX_CHANNELS`] values, one per channel named, in their order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Values {
    values: [f32; MAX_CHANNELS],
    n: u8,
}

impl Values {
    /// The first `values.len()` (at most [`MAX_CHANNELS`]) of `values`.
    pub fn new(values: &[f32]) -> Self {
        let mut out = Values::default();
        let n = values.len().min(MAX_CHANNELS);
        out.values[..n].copy_from_slice(&values[..n]);
        out.n = n as u8;
        out
    }

    /// The values, in the channels' order.
    pub fn as_slice(&self) -> &[f32] {
        &self.values[..usize::from(self.n)]
    }
}

/// The reply frame: the command for the step, and what the controller used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reply {
    /// Wheel voltages, V (applied by the wheels whose mode is [`Mode::Drive`]).
    pub volts: [f32; 3],
    /// The body torque the law asked for, N m (NaN: the volts are the recovery law's).
    pub torque: [f32; 3],
    /// Processor ticks of the step's computation, from the ready frame's clock (0: not
    /// counted).
    pub ticks: u32,
    /// The attitude and rate the law read, where the controller estimates them (the host
    /// needs them then; it has them otherwise).
    pub read: Option<Read>,
    /// The law's telemetry, where the configuration asks for it.
    pub telemetry: Option<ReplyTelemetry>,
    /// The drivers' modes and the brakes (absent: every wheel driven, the brakes released).
    pub drivers: Option<Drivers>,
    /// The values of the channels the ready frame named (absent where it named none).
    pub signals: Option<Values>,
}

const READ: u8 = 1;
const TELEMETRY: u8 = 2;
const DRIVERS: u8 = 4;
const SIGNALS: u8 = 8;

impl Reply {
    /// The payload with the command alone, bytes.
    pub const COMMAND: usize = 29;
    /// The bytes of what the law read.
    pub const READ: usize = 28;
    /// The bytes of the telemetry.
    pub const TELEMETRY: usize = 64;
    /// The bytes of the drivers' modes and brakes.
    pub const DRIVERS: usize = 15;
    /// The largest payload, bytes (with every part, and sixteen channels).
    pub const MAX: usize =
        Self::COMMAND + Self::READ + Self::TELEMETRY + Self::DRIVERS + 4 * MAX_CHANNELS;

    /// The payload's size with what the law read (`read`) and the telemetry, bytes.
    pub const fn size(read: bool, telemetry: bool) -> usize {
        Self::COMMAND
            + if read { Self::READ } else { 0 }
            + if telemetry { Self::TELEMETRY } else { 0 }
    }

    /// Writes the payload into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8; Self::MAX]) -> &'a [u8] {
        let mut w = Writer::new(out);
        let bit = |on: bool, b: u8| if on { b } else { 0 };
        w.u8(bit(self.read.is_some(), READ)
            | bit(self.telemetry.is_some(), TELEMETRY)
            | bit(self.drivers.is_some(), DRIVERS)
            | bit(self.signals.is_some(), SIGNALS));
        w.f32s(&self.volts);
        w.f32s(&self.torque);
        w.u32(self.ticks);
        if let Some(r) = &self.read {
            w.f32s(&r.q);
            w.f32s(&r.rate);
        }
        if let Some(t) = &self.telemetry {
            w.f32s(&t.error);
            w.f32s(&t.error_rate);
            w.f32s(&t.gains);
            w.u32(t.stack);
        }
        if let Some(d) = &self.drivers {
            for m in d.modes {
                w.u8(m as u8);
            }
            w.f32s(&d.brake);
        }
        if let Some(v) = &self.signals {
            w.f32s(v.as_slice());
        }
        w.finish().unwrap_or_default()
    }

    /// Reads a payload from a peer that named `channels` channels.
    pub fn decode(data: &[u8], channels: usize) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let contents = r.u8()?;
        if contents > READ | TELEMETRY | DRIVERS | SIGNALS {
            return Err(Malformed::tag("contents", contents));
        }
        let volts = r.f32s()?;
        let torque = r.f32s()?;
        let ticks = r.u32()?;
        let read = if contents & READ != 0 {
            Some(Read {
                q: r.f32s()?,
                rate: r.f32s()?,
            })
        } else {
            None
        };
        let telemetry = if contents & TELEMETRY != 0 {
            Some(ReplyTelemetry {
                error: r.f32s()?,
                error_rate: r.f32s()?,
                gains: r.f32s()?,
                stack: r.u32()?,
            })
        } else {
            None
        };
        let drivers = if contents & DRIVERS != 0 {
            let mut modes = [Mode::Drive; 3];
            for m in modes.iter_mut() {
                let b = r.u8()?;
                *m = Mode::of(b).ok_or(Malformed::tag("mode", b))?;
            }
            Some(Drivers {
                modes,
                brake: r.f32s()?,
            })
        } else {
            None
        };
        let signals = if contents & SIGNALS != 0 {
            let mut values = [0.0f32; MAX_CHANNELS];
            for v in values.iter_mut().take(channels.min(MAX_CHANNELS)) {
                *v = r.f32s::<1>()?[0];
            }
            Some(Values::new(&values[..channels.min(MAX_CHANNELS)]))
        } else {
            None
        };
        r.end()?;
        Ok(Reply {
            volts,
            torque,
            ticks,
            read,
            telemetry,
            drivers,
            signals,
        })
    }
}

/// The ready frame (7 bytes and the channels'): the configuration was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ready {
    /// What [`Reply::ticks`] counts: 0 nothing, 1 processor clock cycles.
    pub ticks: u8,
    /// What the peer says of itself: bit 0 ([`Ready::BY_INTERRUPT`]) its replies go out by
    /// interrupt, not by waiting on the line; the other bits zero.
    pub flags: u8,
    /// The processor clock the ticks count, Hz.
    pub clock_hz: u32,
    channels: [Channel; MAX_CHANNELS],
    n: u8,
}

impl Ready {
    /// The flag of a peer that sends its replies by interrupt.
    pub const BY_INTERRUPT: u8 = 1;
    /// The payload's size without channels, bytes.
    pub const SIZE: usize = 7;
    /// The largest payload, bytes.
    pub const MAX: usize = Self::SIZE + MAX_CHANNELS * (2 + MAX_NAME + MAX_UNIT);

    /// A ready frame naming no channel.
    pub fn new(ticks: u8, flags: u8, clock_hz: u32) -> Self {
        Ready {
            ticks,
            flags,
            clock_hz,
            ..Ready::default()
        }
    }

    /// Names `channel` after those named so far; refused past [`MAX_CHANNELS`] or where its
    /// name repeats one.
    pub fn name(&mut self, channel: Channel) -> Result<(), BadChannel> {
        if let Some(k) = self
            .channels()
            .iter()
            .position(|c| c.name() == channel.name())
        {
            return Err(BadChannel::Repeats(k as u8));
        }
        let slot = self
            .channels
            .get_mut(usize::from(self.n))
            .ok_or(BadChannel::TooMany(self.n.saturating_add(1)))?;
        *slot = channel;
        self.n += 1;
        Ok(())
    }

    /// The channels named, in order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels[..usize::from(self.n)]
    }

    /// Writes the payload into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8; Self::MAX]) -> &'a [u8] {
        let mut w = Writer::new(out);
        w.u8(self.ticks);
        w.u8(self.flags);
        w.u32(self.clock_hz);
        w.u8(self.n);
        for c in self.channels() {
            for part in [c.name(), c.unit()] {
                w.u8(part.len() as u8);
                for b in part.bytes() {
                    w.u8(b);
                }
            }
        }
        w.finish().unwrap_or_default()
    }

    /// Reads a payload: `Err(Ok(..))` where it cannot be read, `Err(Err((k, why)))` where
    /// channel `k` is refused.
    pub fn decode(data: &[u8]) -> Result<Self, Result<Malformed, (u8, BadChannel)>> {
        let mut r = Reader::new(data);
        let mut out = Ready::new(r.u8().map_err(Ok)?, r.u8().map_err(Ok)?, 0);
        out.clock_hz = r.u32().map_err(Ok)?;
        let n = r.u8().map_err(Ok)?;
        if usize::from(n) > MAX_CHANNELS {
            return Err(Err((n, BadChannel::TooMany(n))));
        }
        for k in 0..n {
            let mut name = [0u8; 255];
            let mut unit = [0u8; 255];
            let name = text(&mut r, &mut name).map_err(Ok)?;
            let unit = text(&mut r, &mut unit).map_err(Ok)?;
            let refused = |e| Err((k, e));
            let name =
                core::str::from_utf8(name).map_err(|_| refused(BadChannel::NameByte(0x80)))?;
            let unit =
                core::str::from_utf8(unit).map_err(|_| refused(BadChannel::UnitByte(0x80)))?;
            let channel = Channel::new(name, unit).map_err(refused)?;
            out.name(channel).map_err(refused)?;
        }
        r.end().map_err(Ok)?;
        Ok(out)
    }
}

/// A length byte and that many bytes, into `buf`.
fn text<'b>(r: &mut Reader<'_>, buf: &'b mut [u8; 255]) -> Result<&'b [u8], Malformed> {
    let len = usize::from(r.u8()?);
    for b in buf.iter_mut().take(len) {
        *b = r.u8()?;
    }
    Ok(&buf[..len])
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RefusalCode {
    /// The CRC did not match.
    Crc = 1,
    /// Another protocol version.
    Version = 2,
    /// A length over the largest payload, or a payload of the wrong size for its kind.
    Length = 3,
    /// A kind the controller does not take.
    Kind = 4,
    /// A step before any configuration.
    NotConfigured = 5,
    /// A configuration the controller cannot run (a field out of range, an unknown law, a
    /// rule base it refuses).
    Config = 6,
    /// Anything else.
    Other = 255,
}

/// The refusal frame (4 bytes): the frame with sequence number `seq` was not acted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// Why.
    pub code: RefusalCode,
    /// The version the refusing side speaks.
    pub version: u8,
    /// The sequence number of the frame refused (as received).
    pub seq: u16,
}

impl Refusal {
    /// Payload size, bytes.
    pub const SIZE: usize = 4;

    /// The payload.
    pub fn encode(&self) -> [u8; Self::SIZE] {
        let s = self.seq.to_le_bytes();
        [self.code as u8, self.version, s[0], s[1]]
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let code = match r.u8()? {
            1 => RefusalCode::Crc,
            2 => RefusalCode::Version,
            3 => RefusalCode::Length,
            4 => RefusalCode::Kind,
            5 => RefusalCode::NotConfigured,
            6 => RefusalCode::Config,
            _ => RefusalCode::Other,
        };
        let out = Refusal {
            code,
            version: r.u8()?,
            seq: r.u16()?,
        };
        r.end()?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
