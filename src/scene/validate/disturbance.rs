//! Validation of disturbances: times within the run, finite forces and points on the cube.

use super::*;
use crate::sim::DisturbanceSpec;

pub(crate) fn validate_point(
    field: &str,
    p: &crate::sim::disturbance::Point,
) -> Result<(), Violation> {
    use crate::sim::disturbance::Point;
    match *p {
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

pub(crate) fn validate_disturbance(
    field: &str,
    d: &DisturbanceSpec,
    duration: f64,
) -> Result<(), Violation> {
    use crate::sim::disturbance::MotorFault;
    let f = |name: &str| format!("{field}.{name}");
    start_time(&f("start"), d.start(), duration)?;
    match d {
        DisturbanceSpec::Push {
            duration,
            force,
            at,
            ..
        } => {
            positive(&f("duration"), *duration)?;
            finite3(&f("force"), force)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Impulse { impulse, at, .. } => {
            finite3(&f("impulse"), impulse)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Torque {
            duration, torque, ..
        } => {
            positive(&f("duration"), *duration)?;
            finite3(&f("torque"), torque)?;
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
            positive(&f("rate"), *rate)?;
            if let Some(e) = end {
                finite(&f("end"), *e)?;
                if e <= start {
                    return Err(violation(
                        f("end"),
                        format!("must be after the start ({start} s), got {e}"),
                    ));
                }
            }
            range(&f("force"), *force)?;
            non_negative(&f("force"), force.0)?;
            range(&f("azimuth_deg"), *azimuth_deg)?;
            range(&f("duration"), *span)?;
            positive(&f("duration"), span.0)?;
            validate_point(&f("at"), at)?;
        }
        DisturbanceSpec::Tilt {
            angles_deg, ramp, ..
        } => {
            finite(&f("angles_deg"), angles_deg.0)?;
            finite(&f("angles_deg"), angles_deg.1)?;
            non_negative(&f("ramp"), *ramp)?;
        }
        DisturbanceSpec::Motor {
            duration, fault, ..
        } => {
            if let Some(d) = duration {
                positive(&f("duration"), *d)?;
            }
            match fault {
                MotorFault::Derate(x) => non_negative(&f("fault"), *x)?,
                MotorFault::Friction { viscous, coulomb } => {
                    non_negative(&f("fault.viscous"), *viscous)?;
                    non_negative(&f("fault.coulomb"), *coulomb)?;
                }
                MotorFault::Open | MotorFault::Short | MotorFault::Seized => {}
            }
        }
        DisturbanceSpec::Supply {
            duration, v_max, ..
        } => {
            if let Some(d) = duration {
                positive(&f("duration"), *d)?;
            }
            positive(&f("v_max"), *v_max)?;
        }
    }
    Ok(())
}
