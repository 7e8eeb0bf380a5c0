//! Validation of what the controller reads: the noisy-state sensor channels and real sensing
//! (IMUs, encoders, estimators).

use super::*;
use crate::model::{Model, Params};
use crate::sensing::SensingSpec;
use crate::sensing::SensorSpec;
use crate::sensing::encoder::SpeedFrom;
use crate::sensing::estimator::{self, EstimatorSpec};

pub(crate) fn validate_sensor(sensor: &SensorSpec) -> Result<(), Violation> {
    for (name, c) in sensor.channels() {
        let field = |f: &str| format!("sensor.{name}.{f}");
        non_negative(&field("noise"), c.noise)?;
        finite3(&field("bias"), &c.bias)?;
        non_negative(&field("bias_walk"), c.bias_walk)?;
        non_negative(&field("quantum"), c.quantum)?;
        finite(&field("dropout"), c.dropout)?;
        if !(0.0..=1.0).contains(&c.dropout) {
            return Err(violation(
                field("dropout"),
                format!(
                    "is a probability and must be within [0, 1], got {}",
                    crate::format::written(c.dropout)
                ),
            ));
        }
        if let Some(n) = c.counts_per_rev {
            if name != "wheel_speeds" {
                return Err(violation(
                    field("counts_per_rev"),
                    "only the wheel encoders count (sensor.wheel_speeds)".into(),
                ));
            }
            if n == 0 {
                return Err(violation(
                    field("counts_per_rev"),
                    "must be at least 1".into(),
                ));
            }
        }
    }
    Ok(())
}

/// Longest IMU latency a scene may give, s (the readings are queued step by step).
pub(crate) const MAX_LATENCY_S: f64 = 1.0;

/// IMUs inside the cube with sane figures, encoders, and an estimator in its stable range.
pub(crate) fn validate_sensing(s: &SensingSpec, params: &Params, dt: f64) -> Result<(), Violation> {
    if s.imus.is_empty() {
        return Err(violation(
            "sensors.imus".into(),
            "needs at least one IMU".into(),
        ));
    }
    let model = Model::new(*params).map_err(|e| (format!("params.{}", e.field), e.rule))?;
    for (k, imu) in s.imus.iter().enumerate() {
        validate_imu(&format!("sensors.imus[{k}]"), imu, &model)?;
    }
    if let Some(e) = &s.encoders {
        if e.counts_per_rev == 0 {
            return Err(violation(
                "sensors.encoders.counts_per_rev".into(),
                "must be at least 1".into(),
            ));
        }
        match e.speed {
            SpeedFrom::Window(0) => {
                return Err(violation(
                    "sensors.encoders.speed".into(),
                    "the window needs at least 1 step".into(),
                ));
            }
            SpeedFrom::Window(n) if n as usize > cubli_control::encoder::MAX_WINDOW => {
                return Err(violation(
                    "sensors.encoders.speed".into(),
                    format!(
                        "the window spans at most {} steps, got {n}",
                        cubli_control::encoder::MAX_WINDOW
                    ),
                ));
            }
            SpeedFrom::EdgeTiming(t) => positive("sensors.encoders.speed", t)?,
            _ => {}
        }
    }
    let (kp, ki) = s.estimator.gains();
    // The correction's discrete pole 1 - kp dt stays inside the unit circle for kp dt < 2.
    if !(kp > 0.0 && kp * dt < 2.0) {
        return Err(violation(
            "sensors.estimator".into(),
            format!(
                "the gain {} 1/s is outside the stable range: above 0 and below 2 / dt = {} 1/s",
                crate::format::written(kp),
                crate::format::num(2.0 / dt)
            ),
        ));
    }
    non_negative("sensors.estimator", ki)?;
    if let EstimatorSpec::MultiAccel { .. } = s.estimator {
        let positions: Vec<_> = s
            .imus
            .iter()
            .map(|i| nalgebra::Vector3::from(i.position))
            .collect();
        if estimator::intercept_weights(&positions).is_none() {
            return Err(violation(
                "sensors.imus".into(),
                "the multi-accelerometer estimate needs at least four IMUs not in one plane".into(),
            ));
        }
    }
    Ok(())
}

/// One IMU: a finite pose inside the cube, a positive rate, a latency within bounds, sane axes.
fn validate_imu(
    field: &str,
    imu: &crate::sensing::imu::ImuSpec,
    model: &Model,
) -> Result<(), Violation> {
    let side = model.side;
    finite3(&format!("{field}.position"), &imu.position)?;
    finite3(&format!("{field}.orientation_deg"), &imu.orientation_deg)?;
    let p = nalgebra::Vector3::from(imu.position);
    let inside = (0..3).all(|j| {
        let x = p.dot(&model.a.column(j));
        (-1e-6..=side + 1e-6).contains(&x)
    });
    if !inside {
        return Err(violation(
            format!("{field}.position"),
            format!(
                "({}, {}, {}) m is outside the cube (side {} m from the corner O along the wheel axes)",
                crate::format::written(p.x),
                crate::format::written(p.y),
                crate::format::written(p.z),
                crate::format::num(side)
            ),
        ));
    }
    if let Some(r) = imu.rate_hz {
        positive(&format!("{field}.rate_hz"), r)?;
    }
    if let Some(l) = imu.latency_s {
        non_negative(&format!("{field}.latency_s"), l)?;
        if l > MAX_LATENCY_S {
            return Err(violation(
                format!("{field}.latency_s"),
                format!(
                    "must be at most {MAX_LATENCY_S} s, got {}",
                    crate::format::num(l)
                ),
            ));
        }
    }
    for (name, axes) in [("gyro", &imu.gyro), ("accel", &imu.accel)] {
        let Some(a) = axes else { continue };
        let f = format!("{field}.{name}");
        non_negative(&format!("{f}.noise_density"), a.noise_density)?;
        non_negative(&format!("{f}.bias_walk"), a.bias_walk)?;
        finite3(&format!("{f}.bias"), &a.bias)?;
        finite3(&format!("{f}.scale_factor"), &a.scale_factor)?;
        finite3(&format!("{f}.misalignment"), &a.misalignment)?;
        // Infinite is the default of an axis given without a part's figures: no saturation.
        if a.range.is_nan() || a.range <= 0.0 {
            return Err(violation(
                format!("{f}.range"),
                format!(
                    "must be positive (or absent: no saturation), got {}",
                    crate::format::written(a.range)
                ),
            ));
        }
        non_negative(&format!("{f}.resolution"), a.resolution)?;
    }
    let (gyro, accel, _, _) = imu.resolved(1.0);
    register_fits(&format!("{field}.gyro"), "rad/s", &gyro)?;
    register_fits(&format!("{field}.accel"), "m/s^2", &accel)
}

/// How far past an int16 register's 2^15 counts a full scale may reach: datasheet
/// sensitivities are rounded figures (+-2000 deg/s at 16.4 counts per deg/s needs 32800), and
/// the reading saturates at the register there.
const ROUNDED_SCALE: f64 = 1.01;

/// A quantising axis's range within what the part's int16 register holds: its counts are what
/// a board reads, so a range past them would clip there in f32 and on the board only.
fn register_fits(
    field: &str,
    unit: &str,
    a: &crate::sensing::imu::AxisSpec,
) -> Result<(), Violation> {
    use crate::format::{num, written};
    use crate::sensing::imu::REGISTER_COUNTS;
    if a.resolution <= 0.0 || a.range / a.resolution <= REGISTER_COUNTS * ROUNDED_SCALE {
        return Ok(());
    }
    let widest = REGISTER_COUNTS * a.resolution;
    if a.range.is_infinite() {
        return Err(violation(
            format!("{field}.range"),
            format!(
                "is needed with a resolution: the part's int16 register holds {REGISTER_COUNTS} \
                 counts of {} {unit}, a range of at most {} {unit}",
                written(a.resolution),
                num(widest)
            ),
        ));
    }
    Err(violation(
        format!("{field}.resolution"),
        format!(
            "{} {unit} a count over a range of {} {unit} needs {} counts, and the part's int16 \
             register holds {REGISTER_COUNTS}: this range fits a resolution of at least {} \
             {unit}, this resolution a range of at most {} {unit}",
            written(a.resolution),
            written(a.range),
            num(a.range / a.resolution),
            num(a.range / REGISTER_COUNTS),
            num(widest)
        ),
    ))
}
