//! The configuration frame: the drive train, the periods, what the steps carry and the law,
//! as the control crate's own types, each tag's byte mapped to its meaning here only.

use cubli_control::allocation::Saturation;
use cubli_control::counts::{CountedImu, Fusion, MAX_IMUS};
use cubli_control::fuzzy::{Defuzz, RuleTable, Shape};
use cubli_control::fuzzy_pid::FuzzyPidGains;
use cubli_control::pid::PidGains;
use cubli_control::recovery::RecoveryGains;

use super::codec::{Malformed, Reader, Writer};

/// Most terms of a fuzzy variable (the control crate's `MAX_TERMS`).
pub const MAX_TERMS: usize = cubli_control::fuzzy::MAX_TERMS;

/// The wire's byte for "no failed wheel".
const NO_WHEEL: u8 = 255;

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
    /// The wheel that failed (0, 1 or 2), whose torque the allocation gives to the other two.
    pub failed_wheel: Option<u8>,
    /// What the allocation gives up first when the torque does not fit.
    pub saturation: Saturation,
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
            failed_wheel: None,
            saturation: Saturation::Scale,
        }
    }
}

#[cfg(test)]
impl Config {
    /// The sample drive, the measured state, a PID, telemetry asked for, 1 ms steps: a
    /// configuration for tests (the one PROTOCOL.md writes out).
    pub(crate) fn sample() -> Self {
        Config {
            drive: Drive::sample(),
            telemetry: true,
            dt: 1e-3,
            control_dt: 1e-3,
            input: Input::Measured,
            law: Law::Pid(PidGains {
                kp: [10.0, 10.0, 5.0],
                ki: [50.0, 50.0, 20.0],
                kd: [1.0, 1.0, 0.5],
                tf: 0.0,
                i_limit: 1.0,
            }),
            recovery: None,
        }
    }
}

/// What the host sends each step, and what the controller does before its law.
// Plain data of a fixed size, as `Law`.
#[allow(clippy::large_enum_variant)]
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
    /// The sensors' counts: every IMU's registers and the encoders' counts; the controller
    /// runs their front end (`cubli_control::counts`), then Mahony's filter as with
    /// [`Input::Estimated`].
    Counted {
        /// 1/s
        kp: f32,
        /// 1/s^2
        ki: f32,
        /// The starting attitude, (w, x, y, z).
        q0: [f32; 4],
        /// The sensors.
        sensors: Sensors,
    },
}

impl Input {
    /// Whether the controller estimates the attitude (and so sends what it read).
    pub fn estimates(&self) -> bool {
        !matches!(self, Input::Measured)
    }
}

/// The sensors a counted input carries, as their front end needs them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// The IMUs, the first `n` used.
    pub imus: [CountedImu<f32>; MAX_IMUS],
    /// How many IMUs.
    pub n: u8,
    /// How they are fused.
    pub fusion: Fusion<f32>,
    /// One encoder count, rad.
    pub count_angle: f32,
    /// The encoders' window, physics steps.
    pub window: u8,
}

/// An IMU slot past the configuration's number, as a decoder leaves it.
const UNUSED_IMU: CountedImu<f32> = CountedImu {
    gyro_lsb: 0.0,
    accel_lsb: 0.0,
    to_body: None,
};

impl Sensors {
    /// The sensors of `imus` (1 to [`MAX_IMUS`] of them, else `None`), fused by `fusion`, one
    /// encoder count `count_angle` rad, the wheel speeds over `window` steps.
    pub fn new(
        imus: &[CountedImu<f32>],
        fusion: Fusion<f32>,
        count_angle: f32,
        window: u8,
    ) -> Option<Self> {
        if imus.is_empty() || imus.len() > MAX_IMUS {
            return None;
        }
        let mut all = [UNUSED_IMU; MAX_IMUS];
        all[..imus.len()].copy_from_slice(imus);
        Some(Sensors {
            imus: all,
            n: imus.len() as u8,
            fusion,
            count_angle,
            window,
        })
    }

    /// The IMUs used.
    pub fn used(&self) -> &[CountedImu<f32>] {
        &self.imus[..usize::from(self.n).min(MAX_IMUS)]
    }
}

/// A fuzzy variable: its universe and its terms' shapes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// The universe's lower end.
    pub min: f32,
    /// The universe's upper end.
    pub max: f32,
    /// How many terms are used (at most [`MAX_TERMS`]).
    pub n: u8,
    /// The terms, the first `n` used.
    pub terms: [Shape<f32>; MAX_TERMS],
}

impl Variable {
    /// The terms used.
    pub fn shapes(&self) -> &[Shape<f32>] {
        &self.terms[..usize::from(self.n).min(MAX_TERMS)]
    }
}

/// A fuzzy rule base: inputs e and ec, outputs dkp, dki, dkd, and a rule table per output
/// (`rules[o][i][j]`: the output term for e term i and ec term j).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// e, ec, dkp, dki, dkd.
    pub variables: [Variable; 5],
    /// The three rule tables.
    pub rules: [RuleTable; 3],
}

/// The control law and its gains.
// Plain data of a fixed size: without an allocator there is no box to put the rule base in.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// The PID per axis.
    Pid(PidGains<f32>),
    /// The fuzzy self-tuning PID.
    FuzzyPid {
        /// Base gains and scales.
        gains: FuzzyPidGains<f32>,
        /// How the aggregated sets become numbers.
        defuzz: Defuzz,
        /// The rule base.
        rules: Rules,
    },
    /// u = -K x.
    Lqr {
        /// K (3 x 8), row by row, for x = (attitude error, body rate, wheel speeds A and B).
        k: [f32; 24],
        /// The wheel axes A, column by column.
        a: [f32; 9],
    },
    /// The backstepping law (`cubli_control::nonlinear`): the cube as it models it, then its
    /// gains.
    Nonlinear {
        /// m (kg), l (m), g (m/s^2), Iw (kg m^2).
        body: [f32; 4],
        /// The locked inertia about the pivot J, column by column, kg m^2.
        j: [f32; 9],
        /// The wheel axes A, column by column.
        a: [f32; 9],
        /// a (kg m^2), kappa (s), lambda (1/s), k_yaw (1/s).
        gains: [f32; 4],
    },
}

/// The configuration frame: everything the controller needs before the first step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// The drive train (first, at fixed offsets, so a simple client reads it easily).
    pub drive: Drive,
    /// Whether the replies carry the law's telemetry (errors, rates, gains, stack).
    pub telemetry: bool,
    /// The physics step, s (the estimator's).
    pub dt: f32,
    /// The control period, s (the law's: the physics step times the steps per update).
    pub control_dt: f32,
    /// What the steps carry.
    pub input: Input,
    /// The law.
    pub law: Law,
    /// The recovery law in front of it, if any: a block after the law, absent when `None`.
    pub recovery: Option<RecoveryGains<f32>>,
}

impl Config {
    /// Writes the payload into `out`; `None` if it does not fit (or a sampled centroid has
    /// more samples than a u16 holds).
    pub fn encode<'a>(&self, out: &'a mut [u8]) -> Option<&'a [u8]> {
        let mut w = Writer::new(out);
        let d = &self.drive;
        w.f32s(&d.a);
        w.f32s(&[d.rm, d.kt, d.kb, d.v_max, d.i_max]);
        w.u8(d.failed_wheel.unwrap_or(NO_WHEEL));
        w.u8(match d.saturation {
            Saturation::Scale => 0,
            Saturation::TiltFirst => 1,
        });
        w.u8(u8::from(self.telemetry));
        w.f32s(&[self.dt, self.control_dt]);
        match self.input {
            Input::Measured => w.u8(0),
            Input::Estimated { kp, ki, q0 } => {
                w.u8(1);
                w.f32s(&[kp, ki]);
                w.f32s(&q0);
            }
            Input::Counted {
                kp,
                ki,
                q0,
                sensors,
            } => {
                w.u8(2);
                w.f32s(&[kp, ki]);
                w.f32s(&q0);
                write_sensors(&mut w, &sensors);
            }
        }
        match &self.law {
            Law::Pid(g) => {
                w.u8(1);
                pid(&mut w, g);
            }
            Law::FuzzyPid {
                gains,
                defuzz,
                rules,
            } => {
                w.u8(2);
                fuzzy_pid(&mut w, gains, defuzz, rules)?;
            }
            Law::Lqr { k, a } => {
                w.u8(3);
                w.f32s(k);
                w.f32s(a);
            }
            Law::Nonlinear { body, j, a, gains } => {
                w.u8(4);
                w.f32s(body);
                w.f32s(j);
                w.f32s(a);
                w.f32s(gains);
            }
        }
        if let Some(r) = &self.recovery {
            w.u8(1);
            w.f32s(&[
                r.lambda,
                r.engage,
                r.release,
                r.band,
                r.yaw_budget,
                r.capture,
            ]);
        }
        w.finish()
    }

    /// Reads a payload.
    pub fn decode(data: &[u8]) -> Result<Self, Malformed> {
        let mut r = Reader::new(data);
        let a = r.f32s::<9>()?;
        let [rm, kt, kb, v_max, i_max] = r.f32s::<5>()?;
        let failed_wheel = match r.u8()? {
            NO_WHEEL => None,
            w @ 0..=2 => Some(w),
            w => return Err(Malformed::tag("failed wheel", w)),
        };
        let saturation = match r.u8()? {
            0 => Saturation::Scale,
            1 => Saturation::TiltFirst,
            s => return Err(Malformed::tag("saturation", s)),
        };
        let telemetry = match r.u8()? {
            t @ 0..=1 => t == 1,
            t => return Err(Malformed::tag("telemetry", t)),
        };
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
            2 => {
                let [kp, ki] = r.f32s::<2>()?;
                Input::Counted {
                    kp,
                    ki,
                    q0: r.f32s::<4>()?,
                    sensors: read_sensors(&mut r)?,
                }
            }
            value => return Err(Malformed::tag("input", value)),
        };
        let law = match r.u8()? {
            1 => Law::Pid(read_pid(&mut r)?),
            2 => read_fuzzy_pid(&mut r)?,
            3 => Law::Lqr {
                k: r.f32s::<24>()?,
                a: r.f32s::<9>()?,
            },
            4 => Law::Nonlinear {
                body: r.f32s::<4>()?,
                j: r.f32s::<9>()?,
                a: r.f32s::<9>()?,
                gains: r.f32s::<4>()?,
            },
            value => return Err(Malformed::tag("law", value)),
        };
        let recovery = if r.at_end() {
            None
        } else {
            match r.u8()? {
                1 => {
                    let [lambda, engage, release, band, yaw_budget, capture] = r.f32s::<6>()?;
                    Some(RecoveryGains {
                        lambda,
                        engage,
                        release,
                        band,
                        yaw_budget,
                        capture,
                    })
                }
                value => return Err(Malformed::tag("recovery", value)),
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
            telemetry,
            dt,
            control_dt,
            input,
            law,
            recovery,
        })
    }
}

/// The PID's gains: `kp[3], ki[3], kd[3], tf, i_limit`.
fn pid(w: &mut Writer<'_>, g: &PidGains<f32>) {
    w.f32s(&g.kp);
    w.f32s(&g.ki);
    w.f32s(&g.kd);
    w.f32s(&[g.tf, g.i_limit]);
}

fn read_pid(r: &mut Reader<'_>) -> Result<PidGains<f32>, Malformed> {
    let (kp, ki, kd) = (r.f32s()?, r.f32s()?, r.f32s()?);
    let [tf, i_limit] = r.f32s()?;
    Ok(PidGains {
        kp,
        ki,
        kd,
        tf,
        i_limit,
    })
}

/// The fuzzy PID after its tag: the PID's gains, `ke[3], kec[3], ku_p[3], ku_i[3], ku_d[3]`,
/// the defuzzifier (u8 and u16 samples), the five variables, the three rule tables.
fn fuzzy_pid(
    w: &mut Writer<'_>,
    g: &FuzzyPidGains<f32>,
    defuzz: &Defuzz,
    rules: &Rules,
) -> Option<()> {
    pid(w, &g.base);
    for x in [g.ke, g.kec, g.ku_p, g.ku_i, g.ku_d] {
        w.f32s(&x);
    }
    let (tag, samples) = match *defuzz {
        Defuzz::Centroid => (0, 0),
        Defuzz::Sampled(n) => (1, u16::try_from(n).ok()?),
        Defuzz::WeightedAverage => (2, 0),
    };
    w.u8(tag);
    w.u16(samples);
    for v in &rules.variables {
        w.f32s(&[v.min, v.max]);
        w.u8(v.n);
        for shape in v.shapes() {
            let (tag, corners) = match *shape {
                Shape::Triangle(a, b, c) => (0, [a, b, c, 0.0]),
                Shape::Trapezoid(a, b, c, d) => (1, [a, b, c, d]),
                Shape::LeftShoulder(c, d) => (2, [c, d, 0.0, 0.0]),
                Shape::RightShoulder(a, b) => (3, [a, b, 0.0, 0.0]),
            };
            w.u8(tag);
            w.f32s(&corners);
        }
    }
    for x in rules.rules.iter().flatten().flatten() {
        w.u8(*x);
    }
    Some(())
}

fn read_fuzzy_pid(r: &mut Reader<'_>) -> Result<Law, Malformed> {
    let base = read_pid(r)?;
    let gains = FuzzyPidGains {
        base,
        ke: r.f32s()?,
        kec: r.f32s()?,
        ku_p: r.f32s()?,
        ku_i: r.f32s()?,
        ku_d: r.f32s()?,
    };
    let tag = r.u8()?;
    let samples = r.u16()?;
    let defuzz = match tag {
        0 => Defuzz::Centroid,
        1 => Defuzz::Sampled(usize::from(samples)),
        2 => Defuzz::WeightedAverage,
        t => return Err(Malformed::tag("defuzzifier", t)),
    };
    let mut variables = [Variable {
        min: 0.0,
        max: 0.0,
        n: 0,
        terms: [Shape::Triangle(0.0, 0.0, 0.0); MAX_TERMS],
    }; 5];
    for v in variables.iter_mut() {
        [v.min, v.max] = r.f32s::<2>()?;
        v.n = r.u8()?;
        if usize::from(v.n) > MAX_TERMS {
            return Err(Malformed::tag("terms", v.n));
        }
        for t in v.terms.iter_mut().take(usize::from(v.n)) {
            let tag = r.u8()?;
            let [a, b, c, d] = r.f32s::<4>()?;
            *t = match tag {
                0 => Shape::Triangle(a, b, c),
                1 => Shape::Trapezoid(a, b, c, d),
                2 => Shape::LeftShoulder(a, b),
                3 => Shape::RightShoulder(a, b),
                t => return Err(Malformed::tag("shape", t)),
            };
        }
    }
    let mut rules = [[[0u8; MAX_TERMS]; MAX_TERMS]; 3];
    for x in rules.iter_mut().flatten().flatten() {
        *x = r.u8()?;
    }
    Ok(Law::FuzzyPid {
        gains,
        defuzz,
        rules: Rules { variables, rules },
    })
}

/// The counted input's sensors: u8 n, u8 fusion (0 the first accelerometer, 1 the intercept
/// of all, 2 none), per IMU f32 gyro count (rad/s), f32 accelerometer count (m/s^2), u8 axes
/// (0 along B, 1 turned: 9 f32 of the matrix into B, column by column follow) and, with fusion
/// 1, f32 its weight; then f32 one encoder count (rad) and u8 the window (steps).
fn write_sensors(w: &mut Writer<'_>, s: &Sensors) {
    w.u8(s.n);
    w.u8(match s.fusion {
        Fusion::First => 0,
        Fusion::Intercept(_) => 1,
        Fusion::GyroOnly => 2,
    });
    for (k, imu) in s.used().iter().enumerate() {
        w.f32s(&[imu.gyro_lsb, imu.accel_lsb]);
        match &imu.to_body {
            None => w.u8(0),
            Some(m) => {
                w.u8(1);
                w.f32s(m.as_slice());
            }
        }
        if let Fusion::Intercept(weights) = &s.fusion {
            w.f32s(&[weights[k]]);
        }
    }
    w.f32s(&[s.count_angle]);
    w.u8(s.window);
}

fn read_sensors(r: &mut Reader<'_>) -> Result<Sensors, Malformed> {
    let n = r.u8()?;
    if n == 0 || usize::from(n) > MAX_IMUS {
        return Err(Malformed::tag("IMUs", n));
    }
    let tag = r.u8()?;
    if tag > 2 {
        return Err(Malformed::tag("fusion", tag));
    }
    let mut weights = [0.0; MAX_IMUS];
    let mut imus = [UNUSED_IMU; MAX_IMUS];
    for (k, imu) in imus.iter_mut().enumerate().take(usize::from(n)) {
        let [gyro_lsb, accel_lsb] = r.f32s::<2>()?;
        let to_body = match r.u8()? {
            0 => None,
            1 => Some(nalgebra::Matrix3::from_column_slice(&r.f32s::<9>()?)),
            a => return Err(Malformed::tag("axes", a)),
        };
        *imu = CountedImu {
            gyro_lsb,
            accel_lsb,
            to_body,
        };
        if tag == 1 {
            [weights[k]] = r.f32s::<1>()?;
        }
    }
    let fusion = match tag {
        0 => Fusion::First,
        1 => Fusion::Intercept(weights),
        _ => Fusion::GyroOnly,
    };
    let [count_angle] = r.f32s::<1>()?;
    let window = r.u8()?;
    Ok(Sensors {
        imus,
        n,
        fusion,
        count_angle,
        window,
    })
}
