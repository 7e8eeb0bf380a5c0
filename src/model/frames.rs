//! Frames, wheel axes and attitude angles (docs/plants.md, Conventions).
//!
//! This is the one place where degrees become radians and back.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Radians from degrees: the single conversion point used by scenes and reports.
pub fn to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Degrees from radians: the single conversion point used by scenes and reports.
pub fn to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Tbf = Ry(-theta) Rx(45 deg), theta = atan(1/sqrt 2) exactly (the paper rounds to 35.3 deg).
///
/// Its columns are the wheel axes a_A, a_B, a_C in the body frame; it maps wheel-frame
/// components to body components.
pub fn tbf() -> Matrix3<f64> {
    let s2 = 2f64.sqrt();
    let s3 = 3f64.sqrt();
    let s6 = 6f64.sqrt();
    Matrix3::new(
        (2.0f64 / 3.0).sqrt(),
        -1.0 / s6,
        -1.0 / s6,
        0.0,
        1.0 / s2,
        -1.0 / s2,
        1.0 / s3,
        1.0 / s3,
        1.0 / s3,
    )
}

/// The rotation body to world for attitude angles (alpha, beta, gamma) in radians:
/// R = Rz(gamma) Ry(beta) Rx(alpha).
pub fn quat_from_angles(angles: &Vector3<f64>) -> UnitQuaternion<f64> {
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angles.x);
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angles.y);
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angles.z);
    rz * ry * rx
}

/// Attitude angles (alpha, beta, gamma) in radians of a body-to-world rotation,
/// the inverse of [`quat_from_angles`] with beta in [-90, 90] deg.
pub fn angles_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    cubli_control::attitude_angles(q)
}

/// Tilt in radians: the angle between the main diagonal z_B and the vertical.
///
/// Equals acos(cos alpha cos beta) for the attitude angles.
pub fn tilt(q: &UnitQuaternion<f64>) -> f64 {
    let z_b_world = q * Vector3::z();
    z_b_world.z.clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn tbf_is_ry_rx_product_and_orthonormal() {
        let theta = (1.0 / 2f64.sqrt()).atan();
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), -theta);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), to_rad(45.0));
        let product = (ry * rx).into_inner();
        assert!((product - tbf()).norm() < 1e-15);
        assert!((tbf() * tbf().transpose() - Matrix3::identity()).norm() < 1e-15);
        let sum: Vector3<f64> = tbf().column_sum();
        assert!((sum / 3f64.sqrt() - Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn angles_round_trip_and_tilt() {
        let a = Vector3::new(to_rad(5.0), to_rad(-5.0), to_rad(10.0));
        let q = quat_from_angles(&a);
        assert!((angles_from_quat(&q) - a).norm() < 1e-14);
        assert!((tilt(&q).cos() - a.x.cos() * a.y.cos()).abs() < 1e-14);
    }
}
