//! Disturbances: what the world does to the cube during a run, as a scene lists them (field
//! `disturbances`), and their effect at each step.
//!
//! Timing: a disturbance with a start T and a duration D acts on the physics steps that
//! start in [T, T + D); an impulse acts at the start of the first step that starts at or
//! after T. Random pushes are drawn once, when the run is built, from the scene's seed.
//!
//! spec.rs holds what a scene writes and reads it once (rules, then a plan); this file resolves
//! the plans on the run's model and says what acts at each step.

mod spec;

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::model::motor::{Motors, Wiring};
use crate::model::{Model, frames};
use crate::numerics::random::Stream;
use crate::plant::{Impulse, Wrench};
use crate::rules::Violation;
use spec::Plan;
pub use spec::{DisturbanceSpec, Frame, MotorFault, Point, Wheel, checked_push, horizontal_push};

/// What one disturbance does; `P` is where a force acts: a [`Point`] as the spec names it,
/// then the body point (m) once the run's model is known.
#[derive(Debug, Clone, PartialEq)]
enum Effect<P> {
    Force {
        force: Vector3<f64>,
        frame: Frame,
        point: P,
    },
    Blow {
        impulse: Vector3<f64>,
        frame: Frame,
        point: P,
    },
    Torque {
        torque: Vector3<f64>,
        frame: Frame,
    },
    Tilt {
        angles: (f64, f64),
        ramp: f64,
    },
    Motor {
        wheel: usize,
        fault: MotorFault,
    },
    Supply {
        v_max: f64,
    },
}

/// One disturbance of the run: its kind, its time span and what it does (at the body point
/// `P`, m, once resolved).
#[derive(Debug, Clone, PartialEq)]
pub struct Event<P = Vector3<f64>> {
    /// Short name ("push", "motor", ...).
    pub kind: &'static str,
    /// What it is, for events and summaries.
    pub label: String,
    /// Start, s.
    pub start: f64,
    /// End, s (the start for an impulse; infinite for one that lasts).
    pub end: f64,
    effect: Effect<P>,
}

impl Event<Point> {
    /// The event with its point on the cube of `model`.
    fn on(self, model: &Model) -> Event {
        let effect = match self.effect {
            Effect::Force {
                force,
                frame,
                point,
            } => Effect::Force {
                force,
                frame,
                point: point.body(model),
            },
            Effect::Blow {
                impulse,
                frame,
                point,
            } => Effect::Blow {
                impulse,
                frame,
                point: point.body(model),
            },
            Effect::Torque { torque, frame } => Effect::Torque { torque, frame },
            Effect::Tilt { angles, ramp } => Effect::Tilt { angles, ramp },
            Effect::Motor { wheel, fault } => Effect::Motor { wheel, fault },
            Effect::Supply { v_max } => Effect::Supply { v_max },
        };
        Event {
            kind: self.kind,
            label: self.label,
            start: self.start,
            end: self.end,
            effect,
        }
    }
}

impl Event {
    /// Whether the step starting at `t` (s) is under this disturbance; `dt` is the step.
    fn acts_at(&self, t: f64, dt: f64) -> bool {
        let eps = 1e-9 * dt;
        match self.effect {
            Effect::Blow { .. } => t >= self.start - eps && t < self.start - eps + dt,
            Effect::Tilt { .. } => t >= self.start - eps,
            _ => t >= self.start - eps && t < self.end - eps,
        }
    }

    /// The wheel a motor fault is on.
    pub fn failed_wheel(&self) -> Option<(usize, MotorFault)> {
        match self.effect {
            Effect::Motor { wheel, fault } => Some((wheel, fault)),
            _ => None,
        }
    }

    /// Force (world, N) and body point (m) of a push acting at attitude `q`.
    pub fn push_at(&self, q: &UnitQuaternion<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match self.effect {
            Effect::Force {
                force,
                frame,
                point,
            } => Some((in_world(force, frame, q), point)),
            _ => None,
        }
    }
}

fn in_world(v: Vector3<f64>, frame: Frame, q: &UnitQuaternion<f64>) -> Vector3<f64> {
    match frame {
        Frame::World => v,
        Frame::Body => q * v,
    }
}

/// What acts on the cube and its motors over one step.
#[derive(Debug, Clone, Copy)]
pub struct Acting {
    pub wrench: Wrench,
    pub impulse: Option<Impulse>,
    pub gravity: Vector3<f64>,
    pub motors: Motors,
    /// Bit k set while disturbance k acts (the first 64).
    pub active: u64,
}

/// The disturbances of a run.
#[derive(Debug, Clone, Default)]
pub struct Disturbances {
    /// The single events, in time order.
    pub events: Vec<Event>,
}

impl Disturbances {
    /// Resolves a scene's disturbances for `model` (the true one: points on the real cube),
    /// drawing random pushes from `seed` up to `duration` s.
    ///
    /// Each spec is checked as it is read (a scene has checked its own already), except that
    /// a start after the run is allowed: such a disturbance never acts. The first rule broken
    /// is returned, its field named `disturbances[k]...`.
    pub fn new(
        specs: &[DisturbanceSpec],
        model: &Model,
        seed: u64,
        duration: f64,
    ) -> Result<Self, Violation> {
        let mut events = Vec::new();
        for (k, spec) in specs.iter().enumerate() {
            match spec.plan(&format!("disturbances[{k}]"), f64::INFINITY)? {
                Plan::Single(event) => events.push(event.on(model)),
                Plan::Random { start, end, draws } => {
                    let end = end.unwrap_or(duration).min(duration);
                    let mut rng = Stream::new(seed, k as u64);
                    events.extend(draws.on(model).events(&mut rng, start, end));
                }
            }
        }
        Ok(Self { events })
    }

    /// Whether there is nothing to apply.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// What acts over the step that starts at `t` (s, step `dt`) with the cube at attitude `q`,
    /// on healthy `motors` and nominal `gravity`.
    pub fn at(
        &self,
        t: f64,
        dt: f64,
        q: &UnitQuaternion<f64>,
        motors: Motors,
        gravity: Vector3<f64>,
    ) -> Acting {
        let mut acting = Acting {
            wrench: Wrench::default(),
            impulse: None,
            gravity,
            motors,
            active: 0,
        };
        let mut tilt = Rotation3::identity();
        for (k, e) in self.events.iter().enumerate() {
            if !e.acts_at(t, dt) {
                continue;
            }
            if k < 64 {
                acting.active |= 1 << k;
            }
            match e.effect {
                Effect::Force {
                    force,
                    frame,
                    point,
                } => {
                    let f = in_world(force, frame, q);
                    // Several pushes at once: their torques about O add up in `torque`.
                    if acting.wrench.force == Vector3::zeros() {
                        acting.wrench.force = f;
                        acting.wrench.point = point;
                    } else {
                        acting.wrench.torque += (q * point).cross(&f);
                    }
                }
                Effect::Blow {
                    impulse,
                    frame,
                    point,
                } => {
                    acting.impulse = Some(Impulse {
                        linear: in_world(impulse, frame, q),
                        point,
                    })
                }
                Effect::Torque { torque, frame } => {
                    acting.wrench.torque += in_world(torque, frame, q);
                }
                Effect::Tilt { angles, ramp } => {
                    let f = if ramp > 0.0 {
                        ((t - e.start) / ramp).clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    tilt = tilt
                        * Rotation3::from_axis_angle(&Vector3::x_axis(), f * angles.0)
                        * Rotation3::from_axis_angle(&Vector3::y_axis(), f * angles.1);
                }
                Effect::Motor { wheel, fault } => match fault {
                    MotorFault::Open => acting.motors.wiring[wheel] = Wiring::Open,
                    MotorFault::Seized => acting.motors.seized[wheel] = true,
                    MotorFault::Short => acting.motors.wiring[wheel] = Wiring::Short,
                    MotorFault::Derate(f) => acting.motors.constant_factor[wheel] *= f,
                    MotorFault::Friction { viscous, coulomb } => {
                        acting.motors.viscous[wheel] += viscous;
                        acting.motors.coulomb[wheel] += coulomb;
                    }
                },
                Effect::Supply { v_max } => {
                    acting.motors.v_max = acting.motors.v_max.min(v_max);
                }
            }
        }
        if tilt != Rotation3::identity() {
            acting.gravity = tilt * gravity;
        }
        acting
    }
}

/// Random pushes as drawn: arrivals at `rate` per second (a Poisson process), each push's
/// force (N), azimuth (deg) and length (s) uniform within their ranges, all at one point.
struct RandomPushes<P> {
    rate: f64,
    force: (f64, f64),
    azimuth_deg: (f64, f64),
    span: (f64, f64),
    point: P,
}

impl RandomPushes<Point> {
    /// The pushes at their point on the cube of `model`.
    fn on(self, model: &Model) -> RandomPushes<Vector3<f64>> {
        RandomPushes {
            rate: self.rate,
            force: self.force,
            azimuth_deg: self.azimuth_deg,
            span: self.span,
            point: self.point.body(model),
        }
    }
}

impl RandomPushes<Vector3<f64>> {
    /// The pushes from `start` to `end`, s, drawn from `rng`.
    fn events(&self, rng: &mut Stream, start: f64, end: f64) -> Vec<Event> {
        let mut events = Vec::new();
        let mut t = start;
        loop {
            t += -(1.0 - rng.uniform()).ln() / self.rate;
            if t >= end {
                return events;
            }
            let magnitude = rng.between(self.force.0, self.force.1);
            let azimuth = rng.between(self.azimuth_deg.0, self.azimuth_deg.1);
            let length = rng.between(self.span.0, self.span.1);
            let (s, c) = frames::to_rad(azimuth).sin_cos();
            events.push(Event {
                kind: "random_push",
                label: format!(
                    "random push of {magnitude:.3} N at {azimuth:.1} deg for {length:.3} s"
                ),
                start: t,
                end: t + length,
                effect: Effect::Force {
                    force: magnitude * Vector3::new(c, s, 0.0),
                    frame: Frame::World,
                    point: self.point,
                },
            });
        }
    }
}
