//! The drivers between the controller and the motors: a delay of whole steps and the PWM's
//! resolution (the motor law and its faults are [`crate::model::motor::Motors`]).

use std::collections::VecDeque;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::model::brake::BrakeSpec;

/// The drivers of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Whole physics steps between a command and the volts it sets.
    pub delay_steps: u32,
    /// Levels of the PWM duty on either direction, duty 0 to N - 1 with the sign on a direction
    /// pin (256 for 8-bit PWM; at least 2); 0 V is a level. Continuous volts when absent.
    pub pwm_levels: Option<u32>,
    /// Wheel brakes, which a jump-up engages (none when absent).
    pub brake: Option<BrakeSpec>,
}

/// The command delay at run time.
pub struct Delay {
    steps: usize,
    queue: VecDeque<Vector3<f64>>,
}

impl Delay {
    pub fn new(steps: u32) -> Self {
        Self {
            steps: steps as usize,
            queue: VecDeque::with_capacity(steps as usize + 1),
        }
    }

    /// The command that reaches the motors this step: the one given `steps` steps ago (0 V
    /// before the first one arrives).
    pub fn pass(&mut self, command: Vector3<f64>) -> Vector3<f64> {
        if self.steps == 0 {
            return command;
        }
        self.queue.push_back(command);
        if self.queue.len() > self.steps {
            self.queue.pop_front().unwrap_or_default()
        } else {
            Vector3::zeros()
        }
    }

    /// The command that would reach the motors this step, without passing a new one.
    pub fn peek(&self, command: Vector3<f64>) -> Vector3<f64> {
        if self.steps == 0 {
            return command;
        }
        if self.queue.len() >= self.steps {
            self.queue.front().copied().unwrap_or_default()
        } else {
            Vector3::zeros()
        }
    }
}
