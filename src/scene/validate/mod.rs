//! Validation of a scene spec: each rule names the field it breaks. Rules for a family of
//! types (disturbances, sensing, controllers) live in their own files beside this one.

pub(crate) mod controller;
mod sensing;

use crate::control::ControllerKind;
use crate::model::{CubeState, Model, Params, Pose, Support};
use crate::plant::PlantKind;
use crate::sim::DisturbanceSpec;
use controller::{validate_controller, validate_jump, validate_turn};
use sensing::{validate_sensing, validate_sensor};

use super::*;
pub use crate::rules::Violation;
pub(crate) use crate::rules::{finite, finite3, non_negative, non_negative3, positive, violation};

/// Checks the physical and numerical rules; returns the offending field and the rule.
pub fn validate(spec: &SceneSpec) -> Result<(), Violation> {
    positive("dt", spec.dt)?;
    positive("duration", spec.duration)?;
    if spec.duration < spec.dt {
        return Err(violation(
            "duration".into(),
            format!(
                "must be at least one step (dt = {} s)",
                crate::format::written(spec.dt)
            ),
        ));
    }
    if spec.duration / spec.dt > 1e9 {
        return Err(violation(
            "duration".into(),
            "more than 1e9 steps of dt; shorten the run or enlarge dt".into(),
        ));
    }
    if !(1..=1000).contains(&spec.substeps) {
        return Err(violation(
            "substeps".into(),
            format!("must be between 1 and 1000, got {}", spec.substeps),
        ));
    }
    validate_params(&spec.params)?;
    let init = &spec.initial;
    validate_support(spec)?;
    finite3("initial.attitude_deg", &init.attitude_deg)?;
    finite("initial.yaw_deg", init.yaw_deg)?;
    non_negative("initial.held_s", init.held_s)?;
    finite3("initial.body_rates", &init.body_rates)?;
    finite3("initial.wheel_speeds", &init.wheel_speeds)?;
    validate_controller("controller", &spec.controller)?;
    validate_jump(spec)?;
    validate_turn(spec)?;
    validate_recovery(spec)?;
    for (k, c) in spec.alternatives.iter().enumerate() {
        validate_controller(&format!("alternatives[{k}]"), c)?;
        if spec.alternatives[..k].iter().any(|o| o.kind() == c.kind()) {
            return Err(violation(
                format!("alternatives[{k}]"),
                format!("a second {} entry; give each kind once", c.kind().name()),
            ));
        }
    }
    if spec.control_every == 0 {
        return Err(violation(
            "control_every".into(),
            "must be at least 1 step".into(),
        ));
    }
    validate_sensor(&spec.sensor)?;
    if let Some(sensing) = &spec.sensors {
        if !spec.sensor.is_ideal() {
            return Err(violation(
                "sensors".into(),
                "give either `sensor` (noise on the state) or `sensors` (IMUs and an estimator), not both".into(),
            ));
        }
        validate_sensing(sensing, &spec.params, spec.dt)?;
    }
    if let Some(n) = spec.actuator.pwm_levels
        && n < 2
    {
        return Err(violation(
            "actuator.pwm_levels".into(),
            format!("needs at least 2 levels, got {n}"),
        ));
    }
    for (k, d) in spec.disturbances.iter().enumerate() {
        d.check(&format!("disturbances[{k}]"), spec.duration)?;
    }
    for (name, signal) in spec.reference.signals() {
        for (field, v) in signal.numbers() {
            finite(&format!("reference.{name}.{field}"), v)?;
        }
        if let Some(period) = signal.period() {
            positive(&format!("reference.{name}.period"), period)?;
        }
        if let crate::control::Signal::Smooth { duration_s, .. } = signal {
            positive(&format!("reference.{name}.duration_s"), *duration_s)?;
        }
    }
    Ok(())
}

/// The support, the initial pose and position, and the plant that must model them.
pub(crate) fn validate_support(spec: &SceneSpec) -> Result<(), Violation> {
    let init = &spec.initial;
    finite3("initial.position", &init.position)?;
    finite3("initial.velocity", &init.velocity)?;
    if let Pose::Edge(_, deg) = init.pose {
        finite("initial.pose", deg)?;
    }
    match spec.support {
        Support::Floor(f) => {
            finite("support.friction", f.friction)?;
            if f.friction < 0.0 {
                return Err(violation(
                    "support.friction".into(),
                    format!(
                        "must not be negative, got {}",
                        crate::format::written(f.friction)
                    ),
                ));
            }
            finite("support.restitution", f.restitution)?;
            if !(0.0..=1.0).contains(&f.restitution) {
                return Err(violation(
                    "support.restitution".into(),
                    format!(
                        "must be between 0 and 1, got {}",
                        crate::format::written(f.restitution)
                    ),
                ));
            }
        }
        other => {
            if init.position != [0.0; 3] || init.velocity != [0.0; 3] {
                let field = if init.position != [0.0; 3] {
                    "initial.position"
                } else {
                    "initial.velocity"
                };
                return Err(violation(
                    field.into(),
                    format!(
                        "the corner O is held on the {} support; only the floor moves it",
                        other.name()
                    ),
                ));
            }
            if let Support::Edge(w) = other
                && !matches!(init.pose, Pose::Edge(p, _) if p == w)
            {
                return Err(violation(
                    "initial.pose".into(),
                    format!(
                        "the edge support along {} needs the pose Edge({}, deg)",
                        w.name(),
                        w.name()
                    ),
                ));
            }
        }
    }
    if let Some(why) = unsupported(spec.plant, &spec.support) {
        return Err(violation("support".into(), why));
    }
    if let Some(e) = spec.goal.final_error_deg {
        positive("goal.final_error_deg", e)?;
    }
    Ok(())
}

/// Why `plant` cannot model `support`, if it cannot.
pub fn unsupported(plant: PlantKind, support: &Support) -> Option<String> {
    let ok = match plant {
        PlantKind::Rapier | PlantKind::RapierRigid | PlantKind::Exact => true,
        PlantKind::Paper => *support == Support::Pivot,
    };
    (!ok).then(|| {
        format!(
            "the {} plant cannot model the {} support (the paper plant models Pivot only; use \
             the exact, rapier or rapier-rigid plant)",
            plant.name(),
            support.name()
        )
    })
}

pub(crate) fn validate_params(p: &Params) -> Result<(), Violation> {
    positive("params.m", p.m)?;
    positive("params.l", p.l)?;
    positive("params.ix", p.ix)?;
    positive("params.iy", p.iy)?;
    positive("params.iz", p.iz)?;
    positive("params.iw", p.iw)?;
    positive("params.kt", p.kt)?;
    non_negative("params.kb", p.kb)?;
    positive("params.rm", p.rm)?;
    non_negative("params.g", p.g)?;
    positive("params.v_max", p.v_max)?;
    if let Some(i) = p.i_max {
        positive("params.i_max", i)?;
    }
    non_negative("params.viscous", p.viscous)?;
    non_negative("params.coulomb", p.coulomb)?;
    non_negative("params.r_battery", p.r_battery)?;
    let smallest = p.ix.min(p.iy).min(p.iz);
    if p.iw >= smallest {
        return Err(violation(
            "params.iw".into(),
            format!(
                "the rotor inertia {} must be below the smallest of ix, iy, iz ({smallest}): \
                 these are the locked totals that include the rotors",
                p.iw
            ),
        ));
    }
    let ii = [("ix", p.ix), ("iy", p.iy), ("iz", p.iz)];
    for k in 0..3 {
        let (name, v) = ii[k];
        let (a, b) = (ii[(k + 1) % 3].1, ii[(k + 2) % 3].1);
        if v > a + b {
            return Err(violation(
                format!("params.{name}"),
                format!("violates the triangle inequality of an inertia tensor: {v} > {a} + {b}"),
            ));
        }
    }
    // The centre of mass must sit inside what the locked inertia allows: J - m l^2 (x, y)
    // would otherwise not be a valid inertia about the centre of mass.
    let ml2 = p.m * p.l * p.l;
    for (name, v) in [("ix", p.ix), ("iy", p.iy)] {
        if v <= ml2 {
            return Err(violation(
                format!("params.{name}"),
                format!(
                    "must exceed m l^2 = {} kg m^2 (its value about the centre of mass \
                     would be negative), got {}",
                    crate::format::num(ml2),
                    crate::format::written(v)
                ),
            ));
        }
    }
    Ok(())
}

/// Why a start on the floor cannot be simulated: a vertex inside the floor (the contact
/// would eject the cube with energy from nowhere), or a speed past the engine's cap.
pub(crate) fn floor_start(
    spec: &SceneSpec,
    model: &Model,
    initial: &CubeState,
) -> Option<Violation> {
    if !matches!(spec.support, Support::Floor(_)) {
        return None;
    }
    let lowest = initial.vertex_heights(model)[0];
    if lowest < -1e-9 {
        let init = &spec.initial;
        let field = if init.position[2] < 0.0 {
            "initial.position"
        } else if init.attitude_deg != [0.0; 3] {
            "initial.attitude_deg"
        } else {
            "initial.pose"
        };
        return Some(violation(
            field.into(),
            format!(
                "starts the cube {} m inside the floor (its lowest vertex at z = {} m); raise \
                 initial.position's z by that much or turn the cube out of the floor",
                crate::format::num(-lowest),
                crate::format::num(lowest)
            ),
        ));
    }
    let cap = crate::plant::rapier::max_linear_speed();
    let speed = model
        .vertices_body()
        .iter()
        .map(|v| (initial.velocity + initial.q * initial.omega.cross(v)).norm())
        .fold(0.0, f64::max);
    (spec.plant.is_rapier() && (speed.is_nan() || speed > cap)).then(|| {
        let field = if initial.velocity.norm() * 2.0 > speed {
            "initial.velocity"
        } else {
            "initial.body_rates"
        };
        violation(
            field.into(),
            format!(
                "moves a point of the cube at {} m/s, past the {} m/s the Rapier engine lets \
                 any body reach; the run would not reproduce it",
                crate::format::num(speed),
                crate::format::num(cap)
            ),
        )
    })
}

/// Valid settings outside the range where a step means much, as (field, rule).
pub(crate) fn warnings(spec: &SceneSpec, model: &Model) -> Vec<Violation> {
    let p = &spec.params;
    let mut out = Vec::new();
    if spec.plant.is_rapier() {
        let cap = crate::plant::rapier::max_linear_speed();
        for (k, d) in spec.disturbances.iter().enumerate() {
            let kick = match d {
                DisturbanceSpec::Push {
                    force, duration, ..
                } => crate::format::norm3(force) * duration,
                DisturbanceSpec::Impulse { impulse, .. } => crate::format::norm3(impulse),
                _ => continue,
            };
            let dv = kick / p.m;
            if dv.is_nan() || dv > cap {
                out.push(violation(
                    format!("disturbances[{k}]"),
                    format!(
                        "changes the cube's speed by {} m/s, past the {} m/s the Rapier \
                         engine lets any body reach; the run will not reproduce it",
                        crate::format::num(dv),
                        crate::format::num(cap)
                    ),
                ));
            }
        }
    }
    if p.kb > 0.0 {
        let tau = p.iw * p.rm / (p.kt * p.kb);
        if spec.dt > tau {
            out.push(violation(
                "dt".into(),
                format!(
                    "{} s is longer than the motor's electrical-mechanical time constant \
                     Iw Rm / (Kt Kb) = {} s, so the step does not resolve the back-EMF \
                     braking and the results mean little; use dt below {}",
                    crate::format::written(spec.dt),
                    crate::format::num(tau),
                    crate::format::num(tau / 10.0)
                ),
            ));
        }
    }
    // With the step too long for the motor, the one-step probe of the plant would disagree for
    // that reason alone.
    if spec.plant == PlantKind::Rapier && out.is_empty() {
        out.extend(
            crate::plant::rapier_fidelity(model, spec.dt, spec.substeps)
                .into_iter()
                .map(Violation::from),
        );
    }
    out
}

/// The recovery law: thresholds that hand back below where they take over, and a corner
/// balance with a feedback controller to hand back to.
fn validate_recovery(spec: &SceneSpec) -> Result<(), Violation> {
    let Some(r) = &spec.recovery else {
        return Ok(());
    };
    positive("recovery.engage", r.engage)?;
    positive("recovery.release", r.release)?;
    if let Some(b) = r.yaw_budget {
        non_negative("recovery.yaw_budget", b)?;
    }
    if r.release >= r.engage {
        return Err(violation(
            "recovery.release".into(),
            format!(
                "must be below recovery.engage ({}), got {}",
                crate::format::written(r.engage),
                crate::format::written(r.release)
            ),
        ));
    }
    if !(0.0..=1.0).contains(&r.band) {
        return Err(violation(
            "recovery.band".into(),
            format!(
                "must be between 0 and 1, got {}",
                crate::format::written(r.band)
            ),
        ));
    }
    recovery_rule(spec, spec.controller.kind())
}

/// The recovery law's rules about the controller `kind` behind it, checked against the
/// controller that will run (the scene's own, `--controller`, a sweep's or compare's): a
/// corner balance with a feedback law to hand back to.
pub(crate) fn recovery_rule(spec: &SceneSpec, kind: ControllerKind) -> Result<(), Violation> {
    if spec.recovery.is_none() || kind == ControllerKind::JumpUp {
        // A jump-up puts it in front of its corner catch.
        return Ok(());
    }
    if spec.support != Support::Pivot {
        return Err(violation(
            "recovery".into(),
            "the recovery law catches the cube on its corner; the support is not the pivot".into(),
        ));
    }
    if !kind.is_feedback() {
        return Err(violation(
            "recovery".into(),
            format!(
                "needs a balance controller to hand back to (PID, fuzzy PID or LQR), not {}",
                kind.name()
            ),
        ));
    }
    Ok(())
}
