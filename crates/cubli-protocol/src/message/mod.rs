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
        let mut r = Reader::new(data);
        let flags = r.u8()?;
        let imu = matches!(input, Input::Estimated { .. });
        if flags > CONTROL | FORCE || (!imu && flags & FORCE != 0) {
            return Err(Malformed::tag("flags", flags));
        }
        let reference = r.f32s()?;
        let reading = match input {
            Input::Estimated { .. } => Reading::Imu {
                gyro: r.f32s()?,
                force: if flags & FORCE != 0 {
                    Some(r.f32s()?)
                } else {
                    None
                },
                wheel_speed: r.f32s()?,
            },
            Input::Measured => Reading::State {
                q: r.f32s()?,
                omega: r.f32s()?,
                wheel_speed: r.f32s()?,
            },
            Input::Counted { sensors, .. } => {
                let mut imus = [[0i16; 6]; MAX_IMUS];
                for one in imus.iter_mut().take(sensors.used().len()) {
                    *one = r.i16s()?;
                }
                Reading::Counts {
                    imus,
                    n: sensors.n,
                    wheels: r.i32s()?,
                }
            }
        };
        r.end()?;
        Ok(Step {
            control: flags & CONTROL != 0,
            reference,
            reading,
        })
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

/// The reply frame: the command for the step, and what the controller used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reply {
    /// Wheel voltages, V.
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
}

const READ: u8 = 1;
const TELEMETRY: u8 = 2;

impl Reply {
    /// The payload with the command alone, bytes.
    pub const COMMAND: usize = 29;
    /// The bytes of what the law read.
    pub const READ: usize = 28;
    /// The bytes of the telemetry.
    pub const TELEMETRY: usize = 64;
    /// The largest payload, bytes (with what the law read and its telemetry).
    pub const MAX: usize = Self::COMMAND + Self::READ + Self::TELEMETRY;

    /// The payload's size with what the law read (`read`) and the telemetry, bytes.
    pub const fn size(read: bool, telemetry: bool) -> usize {
        Self::COMMAND
            + if read { Self::READ } else { 0 }
            + if telemetry { Self::TELEMETRY } else { 0 }
    }

    /// Writes the payload into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8; Self::MAX]) -> &'a [u8] {
        let mut w = Writer::new(out);
        w.u8(if self.read.is_some() { READ } else { 0 }
            | if self.telemetry.is_some() {
                TELEMETRY
            } else {
                0
            });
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
        w.finish().unwrap_or_default()
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let contents = r.u8()?;
        if contents > READ | TELEMETRY {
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
        r.end()?;
        Ok(Reply {
            volts,
            torque,
            ticks,
            read,
            telemetry,
        })
    }
}

/// The ready frame (6 bytes): the configuration was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ready {
    /// What [`Reply::ticks`] counts: 0 nothing, 1 processor clock cycles.
    pub ticks: u8,
    /// What the peer says of itself: bit 0 ([`Ready::BY_INTERRUPT`]) its replies go out by
    /// interrupt, not by waiting on the line; the other bits zero.
    pub flags: u8,
    /// The processor clock the ticks count, Hz.
    pub clock_hz: u32,
}

impl Ready {
    /// The flag of a peer that sends its replies by interrupt.
    pub const BY_INTERRUPT: u8 = 1;
    /// Payload size, bytes.
    pub const SIZE: usize = 6;

    /// The payload.
    pub fn encode(&self) -> [u8; Self::SIZE] {
        let mut out = [0u8; Self::SIZE];
        let mut w = Writer::new(&mut out);
        w.u8(self.ticks);
        w.u8(self.flags);
        w.u32(self.clock_hz);
        out
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let out = Ready {
            ticks: r.u8()?,
            flags: r.u8()?,
            clock_hz: r.u32()?,
        };
        r.end()?;
        Ok(out)
    }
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
