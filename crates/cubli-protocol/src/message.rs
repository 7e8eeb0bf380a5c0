//! The payloads: what each kind of frame carries, field by field, with their encoding
//! (little-endian `f32`, `u8`, `u16`, `u32`, in the order of the fields below).

/// Most terms of a fuzzy variable (the control crate's `MAX_TERMS`).
pub const MAX_TERMS: usize = 9;

/// Why a payload could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// It ended before its last field.
    Short,
    /// Bytes were left after its last field.
    Trailing,
    /// A tag or count with no meaning: the field, and the value it had.
    Tag {
        /// The field ("input", "law", "terms", "recovery", "flags").
        field: &'static str,
        /// Its value.
        value: u8,
    },
}

/// Writes fields into a payload buffer.
pub struct Writer<'a> {
    out: &'a mut [u8],
    len: usize,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `out`.
    pub fn new(out: &'a mut [u8]) -> Self {
        Self { out, len: 0 }
    }

    /// The bytes written (`None` if they did not fit).
    pub fn finish(self) -> Option<&'a [u8]> {
        (self.len <= self.out.len()).then(|| &self.out[..self.len])
    }

    fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.out.get_mut(self.len..self.len + b.len()) {
            dst.copy_from_slice(b);
        }
        self.len += b.len();
    }

    /// One byte.
    pub fn u8(&mut self, x: u8) {
        self.bytes(&[x]);
    }
    /// A u16.
    pub fn u16(&mut self, x: u16) {
        self.bytes(&x.to_le_bytes());
    }
    /// A u32.
    pub fn u32(&mut self, x: u32) {
        self.bytes(&x.to_le_bytes());
    }
    /// f32 values.
    pub fn f32s(&mut self, xs: &[f32]) {
        for x in xs {
            self.bytes(&x.to_le_bytes());
        }
    }
}

/// Reads fields from a payload.
pub struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, at: 0 }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], Malformed> {
        let b = self
            .data
            .get(self.at..self.at + N)
            .ok_or(Malformed::Short)?;
        self.at += N;
        let mut out = [0; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    /// One byte.
    pub fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take::<1>()?[0])
    }
    /// A u16.
    pub fn u16(&mut self) -> Result<u16, Malformed> {
        Ok(u16::from_le_bytes(self.take()?))
    }
    /// A u32.
    pub fn u32(&mut self) -> Result<u32, Malformed> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    /// `N` f32 values.
    pub fn f32s<const N: usize>(&mut self) -> Result<[f32; N], Malformed> {
        let mut out = [0.0; N];
        for x in out.iter_mut() {
            *x = f32::from_le_bytes(self.take()?);
        }
        Ok(out)
    }

    /// Whether every byte has been read.
    pub fn at_end(&self) -> bool {
        self.at == self.data.len()
    }

    /// Refuses bytes left over.
    pub fn end(self) -> Result<(), Malformed> {
        if self.at == self.data.len() {
            Ok(())
        } else {
            Err(Malformed::Trailing)
        }
    }
}

/// The drive train the allocation inverts: the wheel axes and the motors (eq. 8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// The wheel axes in B, column j the axis of wheel j (9 values, column by column).
    pub a: [f32; 9],
    /// Winding resistance, ohm.
    pub rm: f32,
    /// Torque constant, N m/A.
    pub kt: f32,
    /// Back-EMF constant, V s/rad.
    pub kb: f32,
    /// Supply voltage, V.
    pub v_max: f32,
    /// The driver's current limit, A (infinite: none).
    pub i_max: f32,
    /// The wheel that failed (0, 1, 2), 255 for none.
    pub failed_wheel: u8,
    /// What the allocation gives up first when the torque does not fit: 0 the whole torque
    /// scaled, 1 yaw before tilt.
    pub saturation: u8,
}

#[cfg(test)]
impl Drive {
    /// Wheel axes along B, the paper's motors, 24 V, no current limit, no failed wheel, the
    /// whole torque scaled: a drive for tests.
    pub(crate) fn sample() -> Self {
        Drive {
            a: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            rm: 1.9,
            kt: 0.0335,
            kb: 0.0335,
            v_max: 24.0,
            i_max: f32::INFINITY,
            failed_wheel: 255,
            saturation: 0,
        }
    }
}

/// What the host sends each step, and what the controller does before its law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// The measured state (attitude quaternion, body rate, wheel speeds).
    Measured,
    /// The fused IMU reading (gyro rate, specific force) and the wheel speeds: the controller
    /// runs Mahony's filter with gains `kp` (1/s) and `ki` (1/s^2) from the attitude `q0`
    /// (w, x, y, z).
    Estimated {
        /// 1/s
        kp: f32,
        /// 1/s^2
        ki: f32,
        /// The starting attitude, (w, x, y, z).
        q0: [f32; 4],
    },
}

/// A fuzzy variable: universe and terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// The universe's ends.
    pub min: f32,
    /// The universe's ends.
    pub max: f32,
    /// How many terms are used.
    pub n: u8,
    /// Each term: its shape (0 triangle a b c, 1 trapezoid a b c d, 2 left shoulder c d,
    /// 3 right shoulder a b) and its corners (unused ones zero).
    pub terms: [(u8, [f32; 4]); MAX_TERMS],
}

/// A fuzzy rule base: inputs e and ec, outputs dkp, dki, dkd, and a rule table per output
/// (`rules[o][i][j]`: the output term for e term i and ec term j).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// e, ec, dkp, dki, dkd.
    pub variables: [Variable; 5],
    /// The three rule tables.
    pub rules: [[[u8; MAX_TERMS]; MAX_TERMS]; 3],
}

/// The control law and its gains.
// Plain data of a fixed size: without an allocator there is no box to put the rule base in.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// The PID per axis: `kp[3], ki[3], kd[3], tf, i_limit`.
    Pid([f32; 11]),
    /// The fuzzy self-tuning PID: the PID's 11 base gains, then `ke[3], kec[3], ku_p[3],
    /// ku_i[3], ku_d[3]`; the defuzzifier (0 exact centroid, 1 sampled at `samples` points, 2
    /// weighted average); the rule base.
    FuzzyPid {
        /// Base gains and scales, 26 values.
        gains: [f32; 26],
        /// 0 centroid, 1 sampled, 2 weighted average.
        defuzz: u8,
        /// Samples of the sampled centroid.
        samples: u16,
        /// The rule base.
        rules: Rules,
    },
    /// u = -K x: K (3 x 8, row by row) and the wheel axes A (column by column).
    Lqr {
        /// 24 values, row by row.
        k: [f32; 24],
        /// 9 values, column by column.
        a: [f32; 9],
    },
}

/// The configuration frame: everything the controller needs before the first step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// The drive train (first, at fixed offsets, so a simple client reads it easily).
    pub drive: Drive,
    /// The physics step, s (the estimator's).
    pub dt: f32,
    /// The control period, s (the law's: the physics step times the steps per update).
    pub control_dt: f32,
    /// What the steps carry.
    pub input: Input,
    /// The law.
    pub law: Law,
    /// The recovery law in front of it (lambda 1/s, engage rad/s, release rad/s, band,
    /// yaw budget rad/s with infinity for none, capture bound rad/s), if any: a block after the law, absent when
    /// `None`, so that a configuration without one is what it was before recovery existed.
    pub recovery: Option<[f32; 6]>,
}

fn law_tag(law: &Law) -> u8 {
    match law {
        Law::Pid(_) => 1,
        Law::FuzzyPid { .. } => 2,
        Law::Lqr { .. } => 3,
    }
}

impl Config {
    /// Writes the payload into `out`; `None` if it does not fit.
    pub fn encode<'a>(&self, out: &'a mut [u8]) -> Option<&'a [u8]> {
        let mut w = Writer::new(out);
        let d = &self.drive;
        w.f32s(&d.a);
        w.f32s(&[d.rm, d.kt, d.kb, d.v_max, d.i_max]);
        w.u8(d.failed_wheel);
        w.u8(d.saturation);
        w.f32s(&[self.dt, self.control_dt]);
        match self.input {
            Input::Measured => w.u8(0),
            Input::Estimated { kp, ki, q0 } => {
                w.u8(1);
                w.f32s(&[kp, ki]);
                w.f32s(&q0);
            }
        }
        w.u8(law_tag(&self.law));
        match &self.law {
            Law::Pid(g) => w.f32s(g),
            Law::FuzzyPid {
                gains,
                defuzz,
                samples,
                rules,
            } => {
                w.f32s(gains);
                w.u8(*defuzz);
                w.u16(*samples);
                for v in &rules.variables {
                    w.f32s(&[v.min, v.max]);
                    w.u8(v.n);
                    for (shape, corners) in v.terms.iter().take(usize::from(v.n)) {
                        w.u8(*shape);
                        w.f32s(corners);
                    }
                }
                for table in &rules.rules {
                    for row in table {
                        for r in row {
                            w.u8(*r);
                        }
                    }
                }
            }
            Law::Lqr { k, a } => {
                w.f32s(k);
                w.f32s(a);
            }
        }
        if let Some(r) = &self.recovery {
            w.u8(1);
            w.f32s(r);
        }
        w.finish()
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let a = r.f32s::<9>()?;
        let [rm, kt, kb, v_max, i_max] = r.f32s::<5>()?;
        let failed_wheel = r.u8()?;
        let saturation = r.u8()?;
        let [dt, control_dt] = r.f32s::<2>()?;
        let input = match r.u8()? {
            0 => Input::Measured,
            1 => {
                let [kp, ki] = r.f32s::<2>()?;
                Input::Estimated {
                    kp,
                    ki,
                    q0: r.f32s::<4>()?,
                }
            }
            value => {
                return Err(Malformed::Tag {
                    field: "input",
                    value,
                });
            }
        };
        let law = match r.u8()? {
            1 => Law::Pid(r.f32s::<11>()?),
            2 => fuzzy_pid(&mut r)?,
            3 => Law::Lqr {
                k: r.f32s::<24>()?,
                a: r.f32s::<9>()?,
            },
            value => {
                return Err(Malformed::Tag {
                    field: "law",
                    value,
                });
            }
        };
        let recovery = if r.at_end() {
            None
        } else {
            match r.u8()? {
                1 => Some(r.f32s::<6>()?),
                value => {
                    return Err(Malformed::Tag {
                        field: "recovery",
                        value,
                    });
                }
            }
        };
        r.end()?;
        Ok(Config {
            drive: Drive {
                a,
                rm,
                kt,
                kb,
                v_max,
                i_max,
                failed_wheel,
                saturation,
            },
            dt,
            control_dt,
            input,
            law,
            recovery,
        })
    }
}

/// The fuzzy PID's part of a configuration, after its tag.
fn fuzzy_pid(r: &mut Reader<'_>) -> Result<Law, Malformed> {
    let gains = r.f32s::<26>()?;
    let defuzz = r.u8()?;
    let samples = r.u16()?;
    let mut variables = [Variable {
        min: 0.0,
        max: 0.0,
        n: 0,
        terms: [(0, [0.0; 4]); MAX_TERMS],
    }; 5];
    for v in variables.iter_mut() {
        [v.min, v.max] = r.f32s::<2>()?;
        v.n = r.u8()?;
        if usize::from(v.n) > MAX_TERMS {
            return Err(Malformed::Tag {
                field: "terms",
                value: v.n,
            });
        }
        for t in v.terms.iter_mut().take(usize::from(v.n)) {
            *t = (r.u8()?, r.f32s::<4>()?);
        }
    }
    let mut rules = [[[0u8; MAX_TERMS]; MAX_TERMS]; 3];
    for x in rules.iter_mut().flatten().flatten() {
        *x = r.u8()?;
    }
    Ok(Law::FuzzyPid {
        gains,
        defuzz,
        samples,
        rules: Rules { variables, rules },
    })
}

/// The step frame (65 bytes): the readings at the start of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// Run the law this step (else only the estimator, and the last command holds).
    pub control: bool,
    /// The attitude reference (alpha, beta, gamma), rad.
    pub reference: [f32; 3],
    /// With [`Input::Measured`]: the attitude (w, x, y, z); else unused (zero).
    pub q: [f32; 4],
    /// With [`Input::Measured`]: the body rate (rad/s); else the fused gyro rate (rad/s).
    pub omega: [f32; 3],
    /// The fused specific force of a point at rest (B, m/s^2), if the IMUs give one.
    pub force: Option<[f32; 3]>,
    /// The wheel speeds relative to the cube, rad/s.
    pub wheel_speed: [f32; 3],
}

impl Step {
    /// Payload size, bytes.
    pub const SIZE: usize = 65;

    /// The payload.
    pub fn encode(&self) -> [u8; Self::SIZE] {
        let mut out = [0u8; Self::SIZE];
        let mut w = Writer::new(&mut out);
        w.u8(u8::from(self.control) | (u8::from(self.force.is_some()) << 1));
        w.f32s(&self.reference);
        w.f32s(&self.q);
        w.f32s(&self.omega);
        w.f32s(&self.force.unwrap_or([0.0; 3]));
        w.f32s(&self.wheel_speed);
        out
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let flags = r.u8()?;
        if flags > 3 {
            return Err(Malformed::Tag {
                field: "flags",
                value: flags,
            });
        }
        let reference = r.f32s()?;
        let q = r.f32s()?;
        let omega = r.f32s()?;
        let force = r.f32s()?;
        let wheel_speed = r.f32s()?;
        r.end()?;
        Ok(Step {
            control: flags & 1 != 0,
            reference,
            q,
            omega,
            force: (flags & 2 != 0).then_some(force),
            wheel_speed,
        })
    }
}

/// The reply frame (128 bytes): the command for the step, and what the controller used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reply {
    /// Wheel voltages, V.
    pub volts: [f32; 3],
    /// The body torque the law asked for, N m.
    pub torque: [f32; 3],
    /// Brake torques held, N m (zero: no brakes engaged).
    pub brake: [f32; 3],
    /// The attitude the law read (w, x, y, z): the estimate, or the measured one.
    pub q: [f32; 4],
    /// The body rate the law read, rad/s (bias-corrected with an estimator).
    pub rate: [f32; 3],
    /// The law's errors per axis, rad.
    pub error: [f32; 3],
    /// The law's error rates per axis, rad/s.
    pub error_rate: [f32; 3],
    /// (kp, ki, kd) per axis in force.
    pub gains: [f32; 9],
    /// Processor ticks of the step's computation, from the ready frame's clock (0: not
    /// counted).
    pub ticks: u32,
}

impl Reply {
    /// Payload size, bytes.
    pub const SIZE: usize = 128;

    /// The payload.
    pub fn encode(&self) -> [u8; Self::SIZE] {
        let mut out = [0u8; Self::SIZE];
        let mut w = Writer::new(&mut out);
        w.f32s(&self.volts);
        w.f32s(&self.torque);
        w.f32s(&self.brake);
        w.f32s(&self.q);
        w.f32s(&self.rate);
        w.f32s(&self.error);
        w.f32s(&self.error_rate);
        w.f32s(&self.gains);
        w.u32(self.ticks);
        out
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let out = Reply {
            volts: r.f32s()?,
            torque: r.f32s()?,
            brake: r.f32s()?,
            q: r.f32s()?,
            rate: r.f32s()?,
            error: r.f32s()?,
            error_rate: r.f32s()?,
            gains: r.f32s()?,
            ticks: r.u32()?,
        };
        r.end()?;
        Ok(out)
    }
}

/// The ready frame (6 bytes): the configuration was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ready {
    /// What [`Reply::ticks`] counts: 0 nothing, 1 processor clock cycles.
    pub ticks: u8,
    /// Reserved, zero.
    pub reserved: u8,
    /// The processor clock the ticks count, Hz.
    pub clock_hz: u32,
}

impl Ready {
    /// Payload size, bytes.
    pub const SIZE: usize = 6;

    /// The payload.
    pub fn encode(&self) -> [u8; Self::SIZE] {
        let mut out = [0u8; Self::SIZE];
        let mut w = Writer::new(&mut out);
        w.u8(self.ticks);
        w.u8(self.reserved);
        w.u32(self.clock_hz);
        out
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let out = Ready {
            ticks: r.u8()?,
            reserved: r.u8()?,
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
