//! A start held, then let go (`initial: (held_s: 1.0)`). For `held_s` the body stays at its
//! initial attitude and place, as a hand holds it, while the sensors, the controller and the
//! wheels run (a firmware calibrating its gyro sees the body still). With the body fixed a
//! rotor's speed relative to it is its speed in space, so each wheel follows the motor law
//! alone: Iw Omega' = tau (the torque includes the bearing's friction; the hand takes the
//! reaction). Then the plant starts from that state: the held attitude at rest, the wheels
//! as they turn. The motor work of the hold is counted, so that E - E0 - W stays a check.
//! Brakes, pushes and seized rotors act only after the release.

use nalgebra::Vector3;

use super::{BuildError, Contact, Plant, PlantConfig, PlantInput, PlantKind, build};
use crate::model::{CubeState, Model, MotorOutput};

/// A plant held until a time, then built and let go.
pub struct Held {
    kind: PlantKind,
    config: PlantConfig,
    /// When it is let go, s.
    until_s: f64,
    /// The held state (the body as at the start, the wheels turning).
    state: CubeState,
    /// Motor work on the rotors while held, J.
    held_work: f64,
    /// The plant, once let go.
    free: Option<Box<dyn Plant>>,
}

impl Held {
    /// `kind` on `config`, held until `until_s` (s). The plant is built once now, so that a
    /// configuration it refuses is refused before the run.
    pub fn new(kind: PlantKind, config: PlantConfig, until_s: f64) -> Result<Self, BuildError> {
        build(kind, &config)?;
        Ok(Self {
            kind,
            state: CubeState {
                omega: Vector3::zeros(),
                velocity: Vector3::zeros(),
                ..config.initial
            },
            config,
            until_s,
            held_work: 0.0,
            free: None,
        })
    }

    /// Lets it go when its time has come (a half step early, against rounding in t).
    fn release(&mut self) -> Result<(), BuildError> {
        if self.free.is_none() && self.state.t >= self.until_s - 0.5 * self.config.dt {
            let config = PlantConfig {
                initial: self.state,
                ..self.config.clone()
            };
            self.free = Some(build(self.kind, &config)?);
        }
        Ok(())
    }
}

impl Plant for Held {
    fn kind(&self) -> PlantKind {
        self.kind
    }

    fn model(&self) -> &Model {
        &self.config.model
    }

    fn state(&self) -> CubeState {
        self.free.as_ref().map_or(self.state, |p| p.state())
    }

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        // Built once already on this configuration: a failure here is not expected, and the
        // cube is then held on.
        let _ = self.release();
        if let Some(p) = self.free.as_mut() {
            return p.step(input);
        }
        let out = input.motors.drive(&input.volts, &self.state.wheel_speed);
        let (dt, iw) = (self.config.dt, self.config.model.params.iw);
        let before = self.state.wheel_speed;
        let after = before + out.torque * (dt / iw);
        let mean = (before + after) * 0.5;
        self.held_work += out.torque.dot(&mean) * dt;
        self.state.wheel_speed = after;
        self.state.wheel_angle += mean * dt;
        self.state.t += dt;
        out
    }

    fn motor_work(&self) -> f64 {
        self.held_work + self.free.as_ref().map_or(0.0, |p| p.motor_work())
    }

    fn external_work(&self) -> f64 {
        self.free.as_ref().map_or(0.0, |p| p.external_work())
    }

    fn contacts(&self) -> &[Contact] {
        self.free.as_ref().map_or(&[], |p| p.contacts())
    }
}
