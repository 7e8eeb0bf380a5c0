//! Open-loop voltage commands: a piecewise-constant schedule, and the replay of a recorded
//! voltage sequence (used to drive the analytic plants with what another plant received).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{Command, Controller};
use crate::model::CubeState;

/// From time `from` (s) on, apply `volts` (V) until the next segment starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoltageSegment {
    /// Start of the segment, s.
    pub from: f64,
    /// Volts on wheels A, B, C.
    pub volts: [f64; 3],
}

/// `volts` (V) from the start, then each segment of `schedule` from its start time on.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OpenLoopSettings {
    /// Volts on wheels A, B, C before the first segment.
    pub volts: [f64; 3],
    /// Later segments, in time order.
    pub schedule: Vec<VoltageSegment>,
}

impl OpenLoopSettings {
    /// The volts in force at time `t`, s.
    pub fn volts_at(&self, t: f64) -> Vector3<f64> {
        let mut v = self.volts;
        for seg in &self.schedule {
            // Half a microsecond of slack so that a segment starting on a step boundary is
            // not missed by rounding of the accumulated time.
            if t + 5e-7 >= seg.from {
                v = seg.volts;
            }
        }
        Vector3::from(v)
    }
}

/// Applies the scheduled volts, whatever the state.
pub struct OpenLoop {
    settings: OpenLoopSettings,
}

impl OpenLoop {
    /// A controller playing these settings.
    pub fn new(settings: OpenLoopSettings) -> Self {
        Self { settings }
    }
}

impl Controller for OpenLoop {
    fn name(&self) -> &'static str {
        "open-loop"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        Command::Volts(self.settings.volts_at(measured.t))
    }
}

/// Plays back one recorded voltage per step, then holds the last one.
pub struct Replay {
    volts: Vec<Vector3<f64>>,
    next: usize,
}

impl Replay {
    /// A replay of one voltage vector per step, V.
    pub fn new(volts: Vec<Vector3<f64>>) -> Self {
        Self { volts, next: 0 }
    }
}

impl Controller for Replay {
    fn name(&self) -> &'static str {
        "replay"
    }

    fn update(&mut self, _measured: &CubeState, _dt: f64) -> Command {
        let v = self
            .volts
            .get(self.next)
            .or(self.volts.last())
            .copied()
            .unwrap_or_else(Vector3::zeros);
        self.next += 1;
        Command::Volts(v)
    }
}

/// One controller from `from` until `until` (s), another before and after: a catch found
/// offline (`cubli limit`'s witnesses) replayed, the balance controller around it.
pub struct Handover {
    first: Box<dyn Controller>,
    from: f64,
    until: f64,
    then: Box<dyn Controller>,
}

impl Handover {
    /// `first` over [`from`, `until`) s, `then` outside it.
    pub fn new(
        first: Box<dyn Controller>,
        from: f64,
        until: f64,
        then: Box<dyn Controller>,
    ) -> Self {
        Self {
            first,
            from,
            until,
            then,
        }
    }
}

impl Controller for Handover {
    fn name(&self) -> &'static str {
        self.then.name()
    }

    fn update(&mut self, measured: &CubeState, dt: f64) -> Command {
        // The same half microsecond of slack as a schedule's own segments.
        let t = measured.t + 5e-7;
        if t >= self.from && t < self.until {
            self.first.update(measured, dt)
        } else {
            self.then.update(measured, dt)
        }
    }
}
