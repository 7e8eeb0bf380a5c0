//! DC motor with back-EMF, the paper's eq. (8) with the inductance neglected, and
//! [`Motors`]: the motor law with its faults, the one place where volts become rotor torques
//! for every plant.

use nalgebra::Vector3;

use super::params::Params;

/// What the three motors do over a step for given commands, per wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorOutput {
    /// Voltage applied after the supply limit, V.
    pub volts: Vector3<f64>,
    /// Armature current after the driver limit, A.
    pub current: Vector3<f64>,
    /// Torque on each rotor about its axis, N m (the cube feels -tau_j a_j).
    pub torque: Vector3<f64>,
}

/// Clips commanded volts to the supply limit [-v_max, v_max].
pub fn clip_volts(params: &Params, volts: &Vector3<f64>) -> Vector3<f64> {
    volts.map(|v| v.clamp(-params.v_max, params.v_max))
}

/// Motor torques for applied volts `volts` (already clipped) and wheel speeds
/// `wheel_speed` relative to the cube (rad/s):
/// i_j = (v_j - Kb Omega_j) / Rm, clipped to the driver limit, and tau_j = Kt i_j,
/// which is eq. (8), tau_j = (Kt/Rm) v_j - (Kt Kb/Rm) Omega_j, when no limit is hit.
pub fn drive(params: &Params, volts: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> MotorOutput {
    let mut current = (volts - params.kb * wheel_speed) / params.rm;
    if let Some(i_max) = params.i_max {
        current = current.map(|i| i.clamp(-i_max, i_max));
    }
    MotorOutput {
        volts: *volts,
        current,
        torque: params.kt * current,
    }
}

/// How a motor is wired at a moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Wiring {
    /// Driven by its driver.
    #[default]
    Normal,
    /// Open circuit: no current, so no torque and no back-EMF braking.
    Open,
    /// Short circuit: the terminals joined, so the back-EMF brakes the wheel whatever the
    /// command.
    Short,
    /// The driver's bridge open (coasting): no current, but through the bridge's diodes back
    /// into the supply while the back-EMF exceeds it, i = -sign(e) (|e| - v_max) / Rm with
    /// e = Kb Omega (ideal diodes).
    Freewheel,
}

/// How a driver drives its wheel over a step, as its controller commands it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveMode {
    /// The commanded volts: i = (v - Kb Omega) / Rm.
    #[default]
    Drive,
    /// The bridge open: no current below the supply's back-EMF ([`Wiring::Freewheel`]).
    Coast,
    /// The winding shorted by the bridge: i = -Kb Omega / Rm, a torque of -Kt Kb Omega / Rm
    /// (what 0 V gives).
    Short,
}

impl DriveMode {
    /// The name in records ("drive", "coast", "short").
    pub fn name(self) -> &'static str {
        match self {
            DriveMode::Drive => "drive",
            DriveMode::Coast => "coast",
            DriveMode::Short => "short",
        }
    }
}

/// Speed below which Coulomb friction is smoothed, rad/s: a sign function would chatter
/// about zero speed under a fixed-step integrator.
pub const COULOMB_SMOOTHING: f64 = 0.01;

/// The three motors and their drivers as they are over one step: the supply limit, the PWM
/// resolution, and per wheel the wiring, a factor on the motor constant and bearing friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motors {
    /// Torque constant Kt (N m/A), back-EMF constant Kb (V s/rad), resistance (ohm).
    pub kt: f64,
    /// V s/rad
    pub kb: f64,
    /// ohm
    pub rm: f64,
    /// Supply limit, V.
    pub v_max: f64,
    /// Driver current limit, A.
    pub i_max: Option<f64>,
    /// Levels of the PWM duty on either direction (duty 0 to N - 1, the sign set by a
    /// direction pin, so that 0 V is a level); `None` for continuous volts.
    pub pwm_levels: Option<u32>,
    /// How each driver is wired to its wheel.
    pub wiring: [Wiring; 3],
    /// Factor on Kt and Kb (one physical constant), 1 when healthy.
    pub constant_factor: [f64; 3],
    /// Bearing friction on each rotor: viscous (N m s/rad) and Coulomb (N m).
    pub viscous: [f64; 3],
    /// N m
    pub coulomb: [f64; 3],
    /// Rotors seized to the cube: the plants hold their speed relative to the cube at zero
    /// (a constraint, not a torque law; see [`crate::plant::lock`]).
    pub seized: [bool; 3],
    /// The battery's internal resistance, ohm (0: a stiff supply).
    pub battery_ohm: f64,
    /// The power the drivers drew from the supply over the last step, W (negative: fed back).
    pub bus_power: f64,
}

impl Motors {
    /// Healthy motors with the parameters' constants and limits.
    pub fn healthy(params: &Params) -> Self {
        Self {
            kt: params.kt,
            kb: params.kb,
            rm: params.rm,
            v_max: params.v_max,
            i_max: params.i_max,
            pwm_levels: None,
            wiring: [Wiring::Normal; 3],
            constant_factor: [1.0; 3],
            viscous: [params.viscous; 3],
            coulomb: [params.coulomb; 3],
            seized: [false; 3],
            battery_ohm: params.r_battery,
            bus_power: 0.0,
        }
    }

    /// These motors with their drivers in `modes`: a wheel in [`DriveMode::Coast`] or
    /// [`DriveMode::Short`] is wired so, unless a fault already wires it otherwise.
    pub fn in_modes(mut self, modes: &[DriveMode; 3]) -> Self {
        for (w, m) in self.wiring.iter_mut().zip(modes) {
            if *w == Wiring::Normal {
                *w = match m {
                    DriveMode::Drive => Wiring::Normal,
                    DriveMode::Coast => Wiring::Freewheel,
                    DriveMode::Short => Wiring::Short,
                };
            }
        }
        self
    }

    /// True when no motor has a fault (the plain motor law of eq. 8 applies).
    #[inline(always)]
    pub fn is_healthy(&self) -> bool {
        self.wiring == [Wiring::Normal; 3]
            && self.constant_factor == [1.0; 3]
            && self.viscous == [0.0; 3]
            && self.coulomb == [0.0; 3]
    }

    /// The volts the drivers apply for commanded volts: clipped to the supply limit, then
    /// rounded to the PWM's duty, v_max / (N - 1) a step on either side of 0 V (as a driver
    /// with a direction pin sets them: 8-bit PWM is N = 256, 511 levels from -v_max to v_max);
    /// a duty of the nominal supply, applied to the bus as it sags ([`Motors::bus_volts`]).
    pub fn apply(&self, commanded: &Vector3<f64>) -> Vector3<f64> {
        let clipped = commanded.map(|v| v.clamp(-self.v_max, self.v_max));
        let duty = match self.pwm_levels {
            Some(n) if n >= 2 => {
                let step = self.v_max / f64::from(n - 1);
                // Rounded half away from zero: the duty is the magnitude's, the sign the pin's.
                clipped.map(|v| (v / step).round() * step)
            }
            _ => clipped,
        };
        if self.battery_ohm > 0.0 {
            duty * (self.bus_volts() / self.v_max)
        } else {
            duty
        }
    }

    /// The supply's terminal voltage, V: V = v_max - R I with the drivers' current
    /// I = P / V for the power P they drew over the last step, so
    /// V = (v_max + sqrt(v_max^2 - 4 R P)) / 2 (at most v_max / 2 volts short, where the
    /// battery gives its most power; above v_max while the wheels feed power back).
    pub fn bus_volts(&self) -> f64 {
        let disc = self.v_max * self.v_max - 4.0 * self.battery_ohm * self.bus_power;
        0.5 * (self.v_max + disc.max(0.0).sqrt())
    }

    /// What the motors do for applied volts `volts` at wheel speeds `wheel_speed` (rad/s): the
    /// rotor torque includes the bearing friction, the current is the armature's.
    #[inline(always)]
    pub fn drive(&self, volts: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> MotorOutput {
        if self.is_healthy() {
            let mut current = (volts - self.kb * wheel_speed) / self.rm;
            if let Some(i_max) = self.i_max {
                current = current.map(|i| i.clamp(-i_max, i_max));
            }
            return MotorOutput {
                volts: *volts,
                current,
                torque: self.kt * current,
            };
        }
        self.drive_with_faults(volts, wheel_speed)
    }

    /// [`Motors::drive`] for motors with faults, wheel by wheel.
    #[inline(never)]
    fn drive_with_faults(&self, volts: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> MotorOutput {
        let mut out = MotorOutput::default();
        for j in 0..3 {
            let (kt, kb) = if self.constant_factor[j] == 1.0 {
                (self.kt, self.kb)
            } else {
                (
                    self.kt * self.constant_factor[j],
                    self.kb * self.constant_factor[j],
                )
            };
            let w = wheel_speed[j];
            let (v, mut i) = match self.wiring[j] {
                Wiring::Normal => (volts[j], (volts[j] - kb * w) / self.rm),
                Wiring::Open => (0.0, 0.0),
                Wiring::Short => (0.0, -kb * w / self.rm),
                Wiring::Freewheel => {
                    let e = kb * w;
                    if e.abs() > self.v_max {
                        (
                            e.signum() * self.v_max,
                            -e.signum() * (e.abs() - self.v_max) / self.rm,
                        )
                    } else {
                        (0.0, 0.0)
                    }
                }
            };
            if let Some(i_max) = self.i_max
                && self.wiring[j] == Wiring::Normal
            {
                i = i.clamp(-i_max, i_max);
            }
            let mut tau = kt * i;
            if self.viscous[j] != 0.0 || self.coulomb[j] != 0.0 {
                tau -= self.viscous[j] * w + self.coulomb[j] * (w / COULOMB_SMOOTHING).tanh();
            }
            out.volts[j] = v;
            out.current[j] = i;
            out.torque[j] = tau;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq8_without_limits() {
        let p = Params::default();
        let v = Vector3::new(12.0, -3.0, 0.5);
        let w = Vector3::new(100.0, 20.0, -300.0);
        let out = drive(&p, &v, &w);
        for j in 0..3 {
            let expected = p.kt / p.rm * v[j] - p.kt * p.kb / p.rm * w[j];
            assert!((out.torque[j] - expected).abs() < 1e-15);
        }
    }

    #[test]
    fn healthy_motors_are_eq8_bit_for_bit() {
        let p = Params {
            i_max: Some(5.0),
            ..Params::default()
        };
        let m = Motors::healthy(&p);
        let v = Vector3::new(30.0, -3.0, 0.5);
        let w = Vector3::new(100.0, 20.0, -300.0);
        let applied = m.apply(&v);
        assert_eq!(applied, clip_volts(&p, &v));
        assert_eq!(m.drive(&applied, &w), drive(&p, &applied, &w));
    }

    #[test]
    fn open_carries_no_current_and_short_brakes() {
        let p = Params::default();
        let mut m = Motors::healthy(&p);
        m.wiring = [Wiring::Open, Wiring::Short, Wiring::Normal];
        let out = m.drive(
            &Vector3::new(10.0, 10.0, 0.0),
            &Vector3::new(50.0, 50.0, 0.0),
        );
        assert_eq!((out.current[0], out.torque[0]), (0.0, 0.0));
        assert_eq!(out.volts[1], 0.0);
        assert!((out.torque[1] + p.kt * p.kb / p.rm * 50.0).abs() < 1e-15);
    }

    #[test]
    fn a_coasting_wheel_carries_current_only_above_the_supply() {
        let p = Params::default();
        let modes = [DriveMode::Coast, DriveMode::Short, DriveMode::Drive];
        let m = Motors::healthy(&p).in_modes(&modes);
        let v = Vector3::new(10.0, 10.0, 10.0);
        let below = 0.9 * p.v_max / p.kb;
        let out = m.drive(&v, &Vector3::new(below, below, below));
        assert_eq!(
            (out.volts[0], out.current[0], out.torque[0]),
            (0.0, 0.0, 0.0)
        );
        assert!((out.torque[1] + p.kt * p.kb / p.rm * below).abs() < 1e-12);
        assert!((out.torque[2] - p.kt * (10.0 - p.kb * below) / p.rm).abs() < 1e-12);
        // Above the supply's back-EMF the diodes return current to it, braking the wheel.
        let above = -1.5 * p.v_max / p.kb;
        let out = m.drive(&v, &Vector3::new(above, 0.0, 0.0));
        assert_eq!(out.volts[0], -p.v_max);
        assert!((out.current[0] - 0.5 * p.v_max / p.rm).abs() < 1e-12);
        // A fault's wiring is not undone by a mode.
        let mut faulty = Motors::healthy(&p);
        faulty.wiring[0] = Wiring::Open;
        assert_eq!(
            faulty.in_modes(&[DriveMode::Short; 3]).wiring[0],
            Wiring::Open
        );
    }

    #[test]
    fn pwm_rounds_to_its_duty_on_either_side_of_zero() {
        let mut m = Motors::healthy(&Params::default());
        // Duty 0 to 4 of 24 V: steps of 6 V on each side.
        m.pwm_levels = Some(5);
        assert_eq!(
            m.apply(&Vector3::new(13.0, -5.0, 100.0)),
            Vector3::new(12.0, -6.0, 24.0)
        );
        // 0 V is 0 V at every count, and the full supply is a level of each.
        for n in [2, 3, 4, 5, 9, 16, 255, 256, 1024, 65536] {
            m.pwm_levels = Some(n);
            let v = m.apply(&Vector3::new(0.0, -0.0, 24.0));
            assert_eq!(v.x, 0.0, "{n} levels");
            assert_eq!(v.y, 0.0, "{n} levels");
            assert_eq!(v.z, 24.0, "{n} levels");
            let smallest = m.apply(&Vector3::new(24.0 / f64::from(n - 1), 0.0, 0.0));
            assert!((smallest.x - 24.0 / f64::from(n - 1)).abs() < 1e-12);
        }
    }

    #[test]
    fn limits_clip_volts_and_current() {
        let p = Params {
            i_max: Some(5.0),
            ..Params::default()
        };
        let v = clip_volts(&p, &Vector3::new(100.0, -100.0, 1.0));
        assert_eq!(v, Vector3::new(24.0, -24.0, 1.0));
        let out = drive(&p, &v, &Vector3::zeros());
        assert_eq!(out.current, Vector3::new(5.0, -5.0, 1.0 / p.rm));
    }
}

/// A DC motor's constants from its datasheet figures at one supply `volts` (V): any two of
/// the no-load speed (rad/s), the stall torque (N m) and the stall current (A). With
/// inductance and friction neglected, as in eq. (8):
///
/// - no load, no current: volts = Kb w0, so Kb = volts / w0;
/// - at stall, no back-EMF: the current is volts / Rm and the torque Kt volts / Rm;
/// - in SI units Kt = Kb (one constant: the power in is the power out).
///
/// Three figures over-determine the motor: then Kt from the stall torque over the stall
/// current, Kb from the no-load speed, and their ratio says how far the datasheet is from one
/// ideal motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datasheet {
    /// The supply the figures are given at, V.
    pub volts: f64,
    /// No-load speed, rad/s.
    pub no_load: Option<f64>,
    /// Stall torque, N m.
    pub stall_torque: Option<f64>,
    /// Stall current, A.
    pub stall_current: Option<f64>,
}

/// A motor's constants: torque constant (N m/A), back-EMF constant (V s/rad), resistance (ohm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constants {
    /// N m/A
    pub kt: f64,
    /// V s/rad
    pub kb: f64,
    /// ohm
    pub rm: f64,
}

impl Datasheet {
    /// The constants, or which figures are missing.
    pub fn constants(&self) -> Result<Constants, String> {
        let v = self.volts;
        match (self.no_load, self.stall_torque, self.stall_current) {
            (Some(w0), Some(t), i) => {
                let kb = v / w0;
                match i {
                    // All three: Kt from the stall, Kb from no load; Rm from the current.
                    Some(i) => Ok(Constants {
                        kt: t / i,
                        kb,
                        rm: v / i,
                    }),
                    None => Ok(Constants {
                        kt: kb,
                        kb,
                        rm: kb * v / t,
                    }),
                }
            }
            (Some(w0), None, Some(i)) => {
                let kb = v / w0;
                Ok(Constants {
                    kt: kb,
                    kb,
                    rm: v / i,
                })
            }
            (None, Some(t), Some(i)) => {
                let kt = t / i;
                Ok(Constants {
                    kt,
                    kb: kt,
                    rm: v / i,
                })
            }
            _ => {
                Err("needs two of the no-load speed, the stall torque and the stall current".into())
            }
        }
    }
}

#[cfg(test)]
mod datasheet_tests {
    use super::*;

    /// The paper's motor at 24 V: no load at 24 / 0.0251 rad/s, stall at 24 / 0.464 A and
    /// 0.0251 x that N m. Every pair of the three figures gives its constants back.
    #[test]
    fn any_two_figures_give_the_constants_back() {
        let p = Params::default();
        let (w0, i) = (24.0 / p.kb, 24.0 / p.rm);
        let t = p.kt * i;
        for (no_load, stall_torque, stall_current) in [
            (Some(w0), Some(t), None),
            (Some(w0), None, Some(i)),
            (None, Some(t), Some(i)),
            (Some(w0), Some(t), Some(i)),
        ] {
            let c = Datasheet {
                volts: 24.0,
                no_load,
                stall_torque,
                stall_current,
            }
            .constants()
            .unwrap();
            for (got, want) in [(c.kt, p.kt), (c.kb, p.kb), (c.rm, p.rm)] {
                assert!((got - want).abs() < 1e-12 * want, "{c:?}");
            }
        }
        let one = Datasheet {
            volts: 24.0,
            no_load: Some(w0),
            stall_torque: None,
            stall_current: None,
        };
        assert!(one.constants().is_err());
    }
}
