//! Disturbances as a scene writes them, their rules, and the one place a spec is read: checked
//! and turned into a [`Plan`] that the run resolves on its model.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{Effect, Event, RandomPushes};
use crate::model::{Model, frames};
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

/// [`horizontal_push`] of finite values with a start at or after 0 and a duration above 0, or
/// which value is wrong (named as `--push` names them: T, FORCE_N, DURATION_S, AZIMUTH_DEG).
pub fn checked_push(
    start: f64,
    force: f64,
    duration: f64,
    azimuth_deg: f64,
) -> Result<DisturbanceSpec, String> {
    let values = [start, force, duration, azimuth_deg];
    let names = ["T", "FORCE_N", "DURATION_S", "AZIMUTH_DEG"];
    if let Some((v, name)) = values.iter().zip(names).find(|(v, _)| !v.is_finite()) {
        return Err(format!(
            "{name} must be a finite number, got {}",
            crate::format::written(*v)
        ));
    }
    if start < 0.0 {
        return Err(format!(
            "T must not be negative, got {}",
            crate::format::written(start)
        ));
    }
    if duration <= 0.0 {
        return Err(format!(
            "DURATION_S must be above 0, got {}",
            crate::format::written(duration)
        ));
    }
    Ok(horizontal_push(start, force, duration, azimuth_deg))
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
pub(super) enum Plan {
    /// One event, its point as the spec names it.
    Single(Event<Point>),
    /// Pushes to draw from `start` to `end` (s; the end of the run if none).
    Random {
        start: f64,
        end: Option<f64>,
        draws: RandomPushes<Point>,
    },
}

/// A single event of `kind` over [start, end) s.
fn single(kind: &'static str, label: String, start: f64, end: f64, effect: Effect<Point>) -> Plan {
    Plan::Single(Event {
        kind,
        label,
        start,
        end,
        effect,
    })
}

/// The end of something lasting `d` s from `start`, or never.
fn until(start: f64, d: Option<f64>) -> f64 {
    d.map(|d| start + d).unwrap_or(f64::INFINITY)
}

impl DisturbanceSpec {
    /// Checks the spec against its rules, `field` naming it in messages and `duration` (s)
    /// being the run's.
    pub fn check(&self, field: &str, duration: f64) -> Result<(), Violation> {
        self.plan(field, duration).map(|_| ())
    }

    /// The one place a spec is taken apart: each variant's rules, then what it does. `run` is
    /// the run's duration, s, which every start must precede.
    pub(super) fn plan(&self, field: &str, run: f64) -> Result<Plan, Violation> {
        let f = |name: &str| format!("{field}.{name}");
        start_time(&f("start"), self.start(), run)?;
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
                let label = format!("push of {} N for {duration} s", length(&force, 3));
                let force = Vector3::from(force);
                let effect = Effect::Force {
                    force,
                    frame,
                    point: at,
                };
                Ok(single("push", label, start, start + duration, effect))
            }
            DisturbanceSpec::Impulse {
                start,
                impulse,
                frame,
                at,
            } => {
                finite3(&f("impulse"), &impulse)?;
                at.check(&f("at"))?;
                let label = format!("blow of {} N s", length(&impulse, 4));
                let impulse = Vector3::from(impulse);
                let effect = Effect::Blow {
                    impulse,
                    frame,
                    point: at,
                };
                Ok(single("impulse", label, start, start, effect))
            }
            DisturbanceSpec::Torque {
                start,
                duration,
                torque,
                frame,
            } => {
                positive(&f("duration"), duration)?;
                finite3(&f("torque"), &torque)?;
                let label = format!(
                    "torque pulse of {} N m for {duration} s",
                    length(&torque, 4)
                );
                let torque = Vector3::from(torque);
                let effect = Effect::Torque { torque, frame };
                Ok(single("torque", label, start, start + duration, effect))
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
                let draws = RandomPushes {
                    rate,
                    force,
                    azimuth_deg,
                    span,
                    point: at,
                };
                random_rules(&f, start, end, &draws)?;
                Ok(Plan::Random { start, end, draws })
            }
            DisturbanceSpec::Tilt {
                start,
                angles_deg,
                ramp,
            } => tilt(&f, start, angles_deg, ramp),
            DisturbanceSpec::Motor {
                wheel,
                start,
                duration,
                fault,
            } => motor(&f, wheel, start, duration, fault),
            DisturbanceSpec::Supply {
                start,
                duration,
                v_max,
            } => supply(&f, start, duration, v_max),
        }
    }
}

/// A floor tilt of `(x, y)` deg from `start` s, ramped in over `ramp` s.
fn tilt(
    f: &dyn Fn(&str) -> String,
    start: f64,
    (x, y): (f64, f64),
    ramp: f64,
) -> Result<Plan, Violation> {
    finite(&f("angles_deg"), x)?;
    finite(&f("angles_deg"), y)?;
    non_negative(&f("ramp"), ramp)?;
    let label = format!("floor tilt of ({x}, {y}) deg over {ramp} s");
    let angles = (frames::to_rad(x), frames::to_rad(y));
    let effect = Effect::Tilt { angles, ramp };
    Ok(single("tilt", label, start, start + ramp, effect))
}

/// A motor fault on `wheel` from `start` s, for `duration` s or to the end.
fn motor(
    f: &dyn Fn(&str) -> String,
    wheel: Wheel,
    start: f64,
    duration: Option<f64>,
    fault: MotorFault,
) -> Result<Plan, Violation> {
    if let Some(d) = duration {
        positive(&f("duration"), d)?;
    }
    fault_rules(f, fault)?;
    let label = format!("motor {} {}", wheel.name(), fault_text(&fault));
    let wheel = wheel.index();
    let effect = Effect::Motor { wheel, fault };
    Ok(single(
        "motor",
        label,
        start,
        until(start, duration),
        effect,
    ))
}

/// The supply down to `v_max` V from `start` s, for `duration` s or to the end.
fn supply(
    f: &dyn Fn(&str) -> String,
    start: f64,
    duration: Option<f64>,
    v_max: f64,
) -> Result<Plan, Violation> {
    if let Some(d) = duration {
        positive(&f("duration"), d)?;
    }
    positive(&f("v_max"), v_max)?;
    let label = format!("supply sags to {v_max} V");
    Ok(single(
        "supply",
        label,
        start,
        until(start, duration),
        Effect::Supply { v_max },
    ))
}

/// The rules of random pushes starting at `start` s: an end after the start, ordered ranges,
/// no negative force, pushes that last, a point on the cube.
fn random_rules(
    f: &dyn Fn(&str) -> String,
    start: f64,
    end: Option<f64>,
    p: &RandomPushes<Point>,
) -> Result<(), Violation> {
    positive(&f("rate"), p.rate)?;
    if let Some(e) = end {
        finite(&f("end"), e)?;
        if e <= start {
            return Err(violation(
                f("end"),
                format!(
                    "must be after the start ({} s), got {}",
                    crate::format::written(start),
                    crate::format::written(e)
                ),
            ));
        }
    }
    range(&f("force"), p.force)?;
    non_negative(&f("force"), p.force.0)?;
    range(&f("azimuth_deg"), p.azimuth_deg)?;
    range(&f("duration"), p.span)?;
    positive(&f("duration"), p.span.0)?;
    p.point.check(&f("at"))
}

/// The rules of a motor fault: factors and frictions not negative.
fn fault_rules(f: &dyn Fn(&str) -> String, fault: MotorFault) -> Result<(), Violation> {
    match fault {
        MotorFault::Derate(x) => non_negative(&f("fault"), x),
        MotorFault::Friction { viscous, coulomb } => {
            non_negative(&f("fault.viscous"), viscous)?;
            non_negative(&f("fault.coulomb"), coulomb)
        }
        MotorFault::Open | MotorFault::Short | MotorFault::Seized => Ok(()),
    }
}
