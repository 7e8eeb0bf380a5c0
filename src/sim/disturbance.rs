//! Disturbances: what the world does to the cube during a run, as a scene lists them (field
//! `disturbances`), and their effect at each step.
//!
//! Timing: a disturbance with a start T and a duration D acts on the physics steps that
//! start in [T, T + D); an impulse acts at the start of the first step that starts at or
//! after T. Random pushes are drawn once, when the run is built, from the scene's seed.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::motor::{Motors, Wiring};
use crate::model::{Model, frames};
use crate::numerics::random::Stream;
use crate::plant::{Impulse, Wrench};
use crate::rules::{
    Violation, finite, finite3, non_negative, positive, range, start_time, violation,
};

/// The frame a force or torque is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Frame {
    /// Fixed in the world.
    #[default]
    World,
    /// Turning with the cube (body frame B).
    Body,
}

/// A point of the cube.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Point {
    /// The vertex opposite the pivot, body point (0, 0, 2 l).
    #[default]
    Top,
    /// Vertex k (0 to 7; 0 is the pivot, 7 the top): centre + (s/2) sum of +-a_j, bit j of k
    /// giving the sign of a_j.
    Vertex(usize),
    /// Centre of face k (0 to 5): the centre + (s/2) a_j for k = 2 j, - (s/2) a_j for 2 j + 1.
    FaceCentre(usize),
    /// A body-frame point, m.
    Body([f64; 3]),
}

impl Point {
    /// Checks that the point is on the cube: a vertex 0 to 7, a face 0 to 5, a finite point.
    fn check(&self, field: &str) -> Result<(), Violation> {
        match *self {
            Point::Vertex(k) if k > 7 => Err(violation(
                field.into(),
                format!("a cube has vertices 0 to 7, got {k}"),
            )),
            Point::FaceCentre(k) if k > 5 => Err(violation(
                field.into(),
                format!("a cube has faces 0 to 5, got {k}"),
            )),
            Point::Body(b) => finite3(field, &b),
            _ => Ok(()),
        }
    }

    /// The point in B, m.
    pub fn body(&self, model: &Model) -> Vector3<f64> {
        match *self {
            Point::Top => model.vertices_body()[7],
            Point::Vertex(k) => model.vertices_body()[k.min(7)],
            Point::FaceCentre(k) => {
                let j = (k / 2).min(2);
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                model.r_c + sign * model.side / 2.0 * model.a.column(j)
            }
            Point::Body(p) => Vector3::from(p),
        }
    }
}

pub use crate::model::Wheel;

/// What goes wrong with a motor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MotorFault {
    /// Open circuit: no torque and no back-EMF braking.
    Open,
    /// Short circuit: braked through its back-EMF, whatever the command.
    Short,
    /// Torque (and back-EMF) constant multiplied by this factor.
    Derate(f64),
    /// Bearing friction: viscous (N m s/rad) and Coulomb (N m).
    Friction {
        /// N m s/rad
        viscous: f64,
        /// N m
        coulomb: f64,
    },
    /// The bearing seizes: the rotor stops against the cube at once (its momentum passes to
    /// the cube) and turns with it from then on.
    Seized,
}

/// One disturbance as a scene writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DisturbanceSpec {
    /// A force held over [start, start + duration).
    Push {
        /// s
        start: f64,
        /// s
        duration: f64,
        /// N, in `frame`
        force: [f64; 3],
        #[serde(default)]
        /// The frame of `force`.
        frame: Frame,
        #[serde(default)]
        /// Where it acts.
        at: Point,
    },
    /// A blow: an impulse at the start of the step at `start`.
    Impulse {
        /// s
        start: f64,
        /// N s, in `frame`
        impulse: [f64; 3],
        #[serde(default)]
        /// The frame of `impulse`.
        frame: Frame,
        #[serde(default)]
        /// Where it acts.
        at: Point,
    },
    /// A pure torque held over [start, start + duration).
    Torque {
        /// s
        start: f64,
        /// s
        duration: f64,
        /// N m, in `frame`
        torque: [f64; 3],
        #[serde(default)]
        /// The frame of `torque`.
        frame: Frame,
    },
    /// Horizontal pushes at Poisson arrivals, `rate` per second from `start` to `end` (the
    /// end of the run if absent), each with a magnitude, a world azimuth and a duration drawn
    /// uniformly from its range.
    RandomPushes {
        /// s
        start: f64,
        #[serde(default)]
        /// s
        end: Option<f64>,
        /// arrivals per s
        rate: f64,
        /// (min, max), N
        force: (f64, f64),
        /// (min, max), deg from world x towards world y
        #[serde(default = "full_circle")]
        azimuth_deg: (f64, f64),
        /// (min, max), s
        duration: (f64, f64),
        #[serde(default)]
        /// Where the pushes act.
        at: Point,
    },
    /// The floor tilts: gravity turns by `angles_deg` (about world x, then world y), ramped
    /// in over `ramp` seconds from `start`.
    Tilt {
        /// s
        start: f64,
        /// About world x, then world y, deg.
        angles_deg: (f64, f64),
        #[serde(default)]
        /// s
        ramp: f64,
    },
    /// A motor fault from `start`, for `duration` or to the end.
    Motor {
        /// The wheel whose motor fails.
        wheel: Wheel,
        /// s
        start: f64,
        #[serde(default)]
        /// s; none for to the end.
        duration: Option<f64>,
        /// What fails.
        fault: MotorFault,
    },
    /// The supply sags: the voltage limit drops to `v_max` from `start`.
    Supply {
        /// s
        start: f64,
        #[serde(default)]
        /// s; none for to the end.
        duration: Option<f64>,
        /// The lowered supply, V.
        v_max: f64,
    },
}

fn full_circle() -> (f64, f64) {
    (0.0, 360.0)
}

impl DisturbanceSpec {
    /// Short name, as in summaries.
    pub fn kind(&self) -> &'static str {
        match self {
            DisturbanceSpec::Push { .. } => "push",
            DisturbanceSpec::Impulse { .. } => "impulse",
            DisturbanceSpec::Torque { .. } => "torque",
            DisturbanceSpec::RandomPushes { .. } => "random_pushes",
            DisturbanceSpec::Tilt { .. } => "tilt",
            DisturbanceSpec::Motor { .. } => "motor",
            DisturbanceSpec::Supply { .. } => "supply",
        }
    }

    /// When it starts, s.
    pub fn start(&self) -> f64 {
        match self {
            DisturbanceSpec::Push { start, .. }
            | DisturbanceSpec::Impulse { start, .. }
            | DisturbanceSpec::Torque { start, .. }
            | DisturbanceSpec::RandomPushes { start, .. }
            | DisturbanceSpec::Tilt { start, .. }
            | DisturbanceSpec::Motor { start, .. }
            | DisturbanceSpec::Supply { start, .. } => *start,
        }
    }
}

/// A horizontal push as `cubli run --push T,FORCE_N,DURATION_S[,AZIMUTH_DEG]` gives it: at the
/// top vertex, fixed in the world at the azimuth from world x towards world y.
pub fn horizontal_push(start: f64, force: f64, duration: f64, azimuth_deg: f64) -> DisturbanceSpec {
    let (s, c) = frames::to_rad(azimuth_deg).sin_cos();
    DisturbanceSpec::Push {
        start,
        duration,
        force: [force * c, force * s, 0.0],
        frame: Frame::World,
        at: Point::Top,
    }
}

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

fn fault_text(fault: &MotorFault) -> String {
    match fault {
        MotorFault::Open => "open circuit".into(),
        MotorFault::Seized => "seized".into(),
        MotorFault::Short => "short circuit".into(),
        MotorFault::Derate(f) => format!("constant derated to {f}"),
        MotorFault::Friction { viscous, coulomb } => {
            format!("bearing friction {viscous} N m s/rad + {coulomb} N m")
        }
    }
}

/// A vector's length for a label, to `digits` decimals (without overflow on the way).
fn length(v: &[f64; 3], digits: usize) -> String {
    crate::format::fixed(crate::format::norm3(v), digits)
}

/// A disturbance read from its spec and checked, before the run's model and seed are known.
enum Plan {
    /// One event, its point as the spec names it.
    Single(Event<Point>),
    /// Pushes to draw from `start` to `end` (s; the end of the run if none).
    Random {
        start: f64,
        end: Option<f64>,
        draws: RandomPushes<Point>,
    },
}

impl DisturbanceSpec {
    /// Checks the spec against its rules, `field` naming it in messages and `duration` (s)
    /// being the run's.
    pub fn check(&self, field: &str, duration: f64) -> Result<(), Violation> {
        self.plan(field, duration).map(|_| ())
    }

    /// The one place a spec is taken apart: each variant's rules, then what it does.
    fn plan(&self, field: &str, run: f64) -> Result<Plan, Violation> {
        let f = |name: &str| format!("{field}.{name}");
        start_time(&f("start"), self.start(), run)?;
        let single = |kind, label, start, end, effect| {
            Ok(Plan::Single(Event {
                kind,
                label,
                start,
                end,
                effect,
            }))
        };
        let until = |start: f64, d: Option<f64>| d.map(|d| start + d).unwrap_or(f64::INFINITY);
        match *self {
            DisturbanceSpec::Push {
                start,
                duration,
                force,
                frame,
                at,
            } => {
                positive(&f("duration"), duration)?;
                finite3(&f("force"), &force)?;
                at.check(&f("at"))?;
                single(
                    "push",
                    format!("push of {} N for {duration} s", length(&force, 3)),
                    start,
                    start + duration,
                    Effect::Force {
                        force: Vector3::from(force),
                        frame,
                        point: at,
                    },
                )
            }
            DisturbanceSpec::Impulse {
                start,
                impulse,
                frame,
                at,
            } => {
                finite3(&f("impulse"), &impulse)?;
                at.check(&f("at"))?;
                single(
                    "impulse",
                    format!("blow of {} N s", length(&impulse, 4)),
                    start,
                    start,
                    Effect::Blow {
                        impulse: Vector3::from(impulse),
                        frame,
                        point: at,
                    },
                )
            }
            DisturbanceSpec::Torque {
                start,
                duration,
                torque,
                frame,
            } => {
                positive(&f("duration"), duration)?;
                finite3(&f("torque"), &torque)?;
                single(
                    "torque",
                    format!(
                        "torque pulse of {} N m for {duration} s",
                        length(&torque, 4)
                    ),
                    start,
                    start + duration,
                    Effect::Torque {
                        torque: Vector3::from(torque),
                        frame,
                    },
                )
            }
            DisturbanceSpec::RandomPushes {
                start,
                end,
                rate,
                force,
                azimuth_deg,
                duration: span,
                at,
            } => {
                positive(&f("rate"), rate)?;
                if let Some(e) = end {
                    finite(&f("end"), e)?;
                    if e <= start {
                        return Err(violation(
                            f("end"),
                            format!("must be after the start ({start} s), got {e}"),
                        ));
                    }
                }
                range(&f("force"), force)?;
                non_negative(&f("force"), force.0)?;
                range(&f("azimuth_deg"), azimuth_deg)?;
                range(&f("duration"), span)?;
                positive(&f("duration"), span.0)?;
                at.check(&f("at"))?;
                Ok(Plan::Random {
                    start,
                    end,
                    draws: RandomPushes {
                        rate,
                        force,
                        azimuth_deg,
                        span,
                        point: at,
                    },
                })
            }
            DisturbanceSpec::Tilt {
                start,
                angles_deg,
                ramp,
            } => {
                finite(&f("angles_deg"), angles_deg.0)?;
                finite(&f("angles_deg"), angles_deg.1)?;
                non_negative(&f("ramp"), ramp)?;
                single(
                    "tilt",
                    format!(
                        "floor tilt of ({}, {}) deg over {ramp} s",
                        angles_deg.0, angles_deg.1
                    ),
                    start,
                    start + ramp,
                    Effect::Tilt {
                        angles: (frames::to_rad(angles_deg.0), frames::to_rad(angles_deg.1)),
                        ramp,
                    },
                )
            }
            DisturbanceSpec::Motor {
                wheel,
                start,
                duration,
                fault,
            } => {
                if let Some(d) = duration {
                    positive(&f("duration"), d)?;
                }
                match fault {
                    MotorFault::Derate(x) => non_negative(&f("fault"), x)?,
                    MotorFault::Friction { viscous, coulomb } => {
                        non_negative(&f("fault.viscous"), viscous)?;
                        non_negative(&f("fault.coulomb"), coulomb)?;
                    }
                    MotorFault::Open | MotorFault::Short | MotorFault::Seized => {}
                }
                single(
                    "motor",
                    format!("motor {} {}", wheel.name(), fault_text(&fault)),
                    start,
                    until(start, duration),
                    Effect::Motor {
                        wheel: wheel.index(),
                        fault,
                    },
                )
            }
            DisturbanceSpec::Supply {
                start,
                duration,
                v_max,
            } => {
                if let Some(d) = duration {
                    positive(&f("duration"), d)?;
                }
                positive(&f("v_max"), v_max)?;
                single(
                    "supply",
                    format!("supply sags to {v_max} V"),
                    start,
                    until(start, duration),
                    Effect::Supply { v_max },
                )
            }
        }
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
