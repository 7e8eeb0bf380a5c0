//! Validation of controller settings: PID gains, fuzzy PID scalings, LQR weights, open-loop
//! schedules, edge controllers and the jump-up.

use super::super::*;
use super::*;
use crate::control::fuzzy_table;
use crate::control::{ControllerKind, ControllerSpec, Defuzz};
use crate::model::Pose;

pub(crate) fn validate_pid(
    field: &str,
    s: &crate::control::PidGains<f64>,
) -> Result<(), Violation> {
    non_negative3(&format!("{field}.kp"), &s.kp)?;
    non_negative3(&format!("{field}.ki"), &s.ki)?;
    non_negative3(&format!("{field}.kd"), &s.kd)?;
    non_negative(&format!("{field}.tf"), s.tf)?;
    non_negative(&format!("{field}.i_limit"), s.i_limit)
}

pub(crate) fn validate_controller(field: &str, spec: &ControllerSpec) -> Result<(), Violation> {
    match spec {
        ControllerSpec::OpenLoop(s) => {
            finite3(&format!("{field}.volts"), &s.volts)?;
            let mut last = 0.0;
            for (k, seg) in s.schedule.iter().enumerate() {
                non_negative(&format!("{field}.schedule[{k}].from"), seg.from)?;
                if seg.from < last {
                    return Err(violation(
                        format!("{field}.schedule[{k}].from"),
                        "segments must be in increasing time order".into(),
                    ));
                }
                last = seg.from;
                finite3(&format!("{field}.schedule[{k}].volts"), &seg.volts)?;
            }
        }
        ControllerSpec::Pid(s) => validate_pid(field, s)?,
        ControllerSpec::FuzzyPid(s) => {
            validate_pid(&format!("{field}.base"), &s.base)?;
            non_negative3(&format!("{field}.ke"), &s.ke)?;
            non_negative3(&format!("{field}.kec"), &s.kec)?;
            non_negative3(&format!("{field}.ku_p"), &s.ku_p)?;
            non_negative3(&format!("{field}.ku_i"), &s.ku_i)?;
            non_negative3(&format!("{field}.ku_d"), &s.ku_d)?;
            if let Defuzz::Sampled(n) = s.defuzz
                && n < 2
            {
                return Err(violation(
                    format!("{field}.defuzz"),
                    format!("Sampled needs at least 2 points, got {n}"),
                ));
            }
            if let Defuzz::Table(n) = s.defuzz
                && !(1..=fuzzy_table::MAX_CELLS).contains(&n)
            {
                return Err(violation(
                    format!("{field}.defuzz"),
                    format!(
                        "Table needs 1 to {} cells per interval, got {n}",
                        fuzzy_table::MAX_CELLS
                    ),
                ));
            }
        }
        ControllerSpec::Custom(c) => {
            let (part, why) = match crate::control::registry::find(&c.name) {
                None => ("name", crate::control::registry::unknown(&c.name)),
                Some(_) => match crate::control::registry::check(&c.name, &c.settings) {
                    Ok(_) => return Ok(()),
                    Err(why) => ("settings", why),
                },
            };
            return Err(violation(format!("{field}.{part}"), why));
        }
        ControllerSpec::Lqr(s) => {
            non_negative3(&format!("{field}.q_angle"), &s.q_angle)?;
            non_negative3(&format!("{field}.q_rate"), &s.q_rate)?;
            non_negative(&format!("{field}.q_wheel"), s.q_wheel)?;
            positive(&format!("{field}.r"), s.r)?;
        }
        ControllerSpec::Nonlinear(_)
        | ControllerSpec::Fall(_)
        | ControllerSpec::Turn(_)
        | ControllerSpec::Walk(_) => validate_moves(field, spec)?,
        ControllerSpec::JumpUp(s) => {
            positive(&format!("{field}.edge_speed"), s.edge_speed)?;
            positive(&format!("{field}.corner_speed"), s.corner_speed)?;
            positive(&format!("{field}.spin_torque"), s.spin_torque)?;
            positive(&format!("{field}.catch_edge_deg"), s.catch_edge_deg)?;
            positive(&format!("{field}.catch_corner_deg"), s.catch_corner_deg)?;
            non_negative(&format!("{field}.hold_s"), s.hold_s)?;
            if let Some(m) = s.release_margin {
                non_negative(&format!("{field}.release_margin"), m)?;
            }
            if !ControllerKind::FEEDBACK.contains(&s.catch) {
                return Err(violation(
                    format!("{field}.catch"),
                    "must be a feedback controller: FuzzyPid, Pid or Lqr".into(),
                ));
            }
        }
    }
    Ok(())
}

/// The largest heading a turn is given, deg: ten full turns. Beyond it a heading is taken for a
/// mistyped one (1e308 deg would turn for longer than any run at a rate the wheels allow).
const MAX_HEADING_DEG: f64 = 3600.0;

/// The settings of the backstepping law, a fall and a turn.
fn validate_moves(field: &str, spec: &ControllerSpec) -> Result<(), Violation> {
    match spec {
        ControllerSpec::Nonlinear(s) => {
            positive(&format!("{field}.natural_hz"), s.natural_hz)?;
            positive(&format!("{field}.damping"), s.damping)?;
            positive(&format!("{field}.rate_hz"), s.rate_hz)?;
            non_negative(&format!("{field}.yaw_hz"), s.yaw_hz)?;
            if s.rate_hz <= s.natural_hz {
                return Err(violation(
                    format!("{field}.rate_hz"),
                    format!(
                        "the rate loop must be faster than the outer loop (natural_hz {}): \
                         a cascade",
                        crate::format::written(s.natural_hz)
                    ),
                ));
            }
        }
        ControllerSpec::Fall(f) => {
            non_negative(&format!("{field}.start_s"), f.start_s)?;
            positive(&format!("{field}.duration_s"), f.duration_s)?;
            positive(&format!("{field}.catch_deg"), f.catch_deg)?;
        }
        ControllerSpec::Walk(w) => {
            if w.path.is_empty() {
                return Err(violation(
                    format!("{field}.path"),
                    "a walk needs at least one step: path: [0.0] rolls once towards x_W".into(),
                ));
            }
            for (k, h) in w.path.iter().enumerate() {
                finite(&format!("{field}.path[{k}]"), *h)?;
                if h.abs() > MAX_HEADING_DEG {
                    return Err(violation(
                        format!("{field}.path[{k}]"),
                        format!(
                            "a heading is within +-{MAX_HEADING_DEG} deg, got {}",
                            crate::format::written(*h)
                        ),
                    ));
                }
            }
            non_negative(&format!("{field}.hold_s"), w.hold_s)?;
            non_negative(&format!("{field}.rest_s"), w.rest_s)?;
            positive(&format!("{field}.step_timeout_s"), w.step_timeout_s)?;
        }
        ControllerSpec::Turn(t) => {
            finite(&format!("{field}.heading_deg"), t.heading_deg)?;
            if t.heading_deg.abs() > MAX_HEADING_DEG {
                return Err(violation(
                    format!("{field}.heading_deg"),
                    format!(
                        "a turn goes at most {MAX_HEADING_DEG} deg (ten turns) either way, got {}",
                        crate::format::written(t.heading_deg)
                    ),
                ));
            }
            positive(&format!("{field}.rate_deg_s"), t.rate_deg_s)?;
            non_negative(&format!("{field}.start_s"), t.start_s)?;
            validate_controller(&format!("{field}.law"), &ControllerSpec::Lqr(t.law))?;
        }
        _ => {}
    }
    Ok(())
}

/// The scene's controller and its alternatives, each with its field.
fn named(spec: &SceneSpec) -> impl Iterator<Item = (String, &ControllerSpec)> {
    std::iter::once(("controller".to_string(), &spec.controller)).chain(
        spec.alternatives
            .iter()
            .enumerate()
            .map(|(k, c)| (format!("alternatives[{k}]"), c)),
    )
}

/// A turn: on the corner, at a peak rate the wheels can follow (the vertical momentum held,
/// each wheel at most half the motors' no-load speed v_max / Kb). A fall: from the corner on
/// the floor.
pub(crate) fn validate_turn(spec: &SceneSpec) -> Result<(), Violation> {
    let turns = named(spec);
    for (field, c) in turns {
        // A walk's fall is its edge-to-face part, on whichever edge a step stands.
        if let ControllerSpec::Fall(f) = c
            && !matches!(spec.controller, ControllerSpec::Walk(_))
        {
            use crate::control::fall::Onto;
            let from = match (f.onto, spec.initial.pose) {
                (_, Pose::Corner) => true,
                (Onto::Face(face), Pose::Edge(edge, _)) => face != edge,
                _ => false,
            };
            if !spec.support.is_floating() || !from {
                return Err(violation(
                    field,
                    "a fall starts on the floor (support: Floor(..)) \
                     balancing on the corner, or for a face on one of that face's edges \
                     (initial.pose: Edge(A, ..) for Face(B) or Face(C))"
                        .into(),
                ));
            }
            continue;
        }
        let ControllerSpec::Turn(t) = c else {
            continue;
        };
        if matches!(spec.support, crate::model::Support::Edge(_))
            || matches!(spec.initial.pose, Pose::Edge(..))
        {
            return Err(violation(
                field,
                "a turn is about the vertical on the corner; this scene balances on an edge".into(),
            ));
        }
        let p = &spec.params;
        let limit = 0.5 * p.v_max / p.kb;
        let needs = t.wheel_speed(p);
        if needs > limit {
            return Err(violation(
                format!("{field}.rate_deg_s"),
                format!(
                    "{} deg/s of turn spins each wheel at {} rad/s, over half the motors' \
                     no-load speed ({} rad/s): at most {} deg/s",
                    crate::format::written(t.rate_deg_s),
                    crate::format::num(needs),
                    crate::format::num(limit),
                    crate::format::num(t.rate_deg_s * limit / needs)
                ),
            ));
        }
    }
    Ok(())
}

/// The brake, and what a jump-up needs: the floor, a brake, a face to start from.
pub(crate) fn validate_jump(spec: &SceneSpec) -> Result<(), Violation> {
    if let Some(b) = &spec.actuator.brake {
        positive("actuator.brake.torque", b.torque)?;
        non_negative("actuator.brake.engage_s", b.engage_s)?;
    }
    for (field, c) in named(spec) {
        let ControllerSpec::JumpUp(j) = c else {
            continue;
        };
        if spec.actuator.brake.is_none() {
            return Err(violation(
                field,
                "a jump-up needs wheel brakes: give actuator.brake (torque, engage_s)".into(),
            ));
        }
        if !spec.support.is_floating() {
            return Err(violation(
                "support".into(),
                "a jump-up needs the floor: Floor(friction: .., restitution: ..)".into(),
            ));
        }
        match spec.initial.pose {
            Pose::Face(w) if w != j.edge => {}
            _ => {
                return Err(violation(
                    "initial.pose".into(),
                    format!(
                        "a jump-up onto edge {} starts lying on a face beside it: Face(B) or Face(C) for edge A, and so on",
                        j.edge.name()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A walk: on the floor with brakes, lying on a face, every heading one its sides point to
/// (within 1 deg; the sides of each face it rolls onto point the same four ways).
pub(crate) fn walk_start(
    spec: &SceneSpec,
    model: &crate::model::Model,
    initial: &crate::model::CubeState,
) -> Option<Violation> {
    use crate::model::faces;
    let walks = named(spec);
    for (field, c) in walks {
        let ControllerSpec::Walk(w) = c else {
            continue;
        };
        if !spec.support.is_floating() || spec.actuator.brake.is_none() {
            return Some(violation(
                field,
                "a walk needs the floor (support: Floor(..)) \
                 and wheel brakes (actuator.brake)"
                    .into(),
            ));
        }
        if !matches!(spec.initial.pose, Pose::Face(_)) {
            return Some(violation(
                "initial.pose".into(),
                "a walk starts lying on a face: Face(A), Face(B) or Face(C)".into(),
            ));
        }
        let sides = faces::side_headings(model, &initial.q);
        for (k, h) in w.path.iter().enumerate() {
            let off = sides
                .iter()
                .map(|s| faces::wrap(h.to_radians() - s).abs())
                .fold(f64::INFINITY, f64::min);
            if off > 1f64.to_radians() {
                let mut listed: Vec<f64> = sides
                    .iter()
                    // + 0.0: no "-0.0" in the list.
                    .map(|s| (s.to_degrees() * 1e4).round() / 1e4 + 0.0)
                    .collect();
                listed.sort_by(f64::total_cmp);
                let listed: Vec<String> =
                    listed.iter().map(|d| crate::format::written(*d)).collect();
                return Some(violation(
                    format!("{field}.path[{k}]"),
                    format!(
                        "the cube rolls only towards its sides; lying as it starts they point to \
                         {} deg (and so on every face it rolls onto), not {}",
                        listed.join(", "),
                        crate::format::written(*h)
                    ),
                ));
            }
        }
    }
    None
}
