//! DC motor with back-EMF, the paper's eq. (8) with the inductance neglected.

use nalgebra::Vector3;

use super::params::Params;

/// What the three motors do over a step for given commands, per wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorOutput {
    /// Voltage applied after the supply limit, V.
    pub volts: Vector3<f64>,
    /// Armature current after the driver limit, A.
    pub current: Vector3<f64>,
    /// Torque on each rotor about its axis, N m (the cube feels -tau_j a_j).
    pub torque: Vector3<f64>,
}

/// Clips commanded volts to the supply limit [-v_max, v_max].
pub fn clip_volts(params: &Params, volts: &Vector3<f64>) -> Vector3<f64> {
    volts.map(|v| v.clamp(-params.v_max, params.v_max))
}

/// Motor torques for applied volts `volts` (already clipped) and wheel speeds
/// `wheel_speed` relative to the cube (rad/s):
/// i_j = (v_j - Kb Omega_j) / Rm, clipped to the driver limit, and tau_j = Kt i_j,
/// which is eq. (8), tau_j = (Kt/Rm) v_j - (Kt Kb/Rm) Omega_j, when no limit is hit.
pub fn drive(params: &Params, volts: &Vector3<f64>, wheel_speed: &Vector3<f64>) -> MotorOutput {
    let mut current = (volts - params.kb * wheel_speed) / params.rm;
    if let Some(i_max) = params.i_max {
        current = current.map(|i| i.clamp(-i_max, i_max));
    }
    MotorOutput {
        volts: *volts,
        current,
        torque: params.kt * current,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq8_without_limits() {
        let p = Params::default();
        let v = Vector3::new(12.0, -3.0, 0.5);
        let w = Vector3::new(100.0, 20.0, -300.0);
        let out = drive(&p, &v, &w);
        for j in 0..3 {
            let expected = p.kt / p.rm * v[j] - p.kt * p.kb / p.rm * w[j];
            assert!((out.torque[j] - expected).abs() < 1e-15);
        }
    }

    #[test]
    fn limits_clip_volts_and_current() {
        let p = Params {
            i_max: Some(5.0),
            ..Params::default()
        };
        let v = clip_volts(&p, &Vector3::new(100.0, -100.0, 1.0));
        assert_eq!(v, Vector3::new(24.0, -24.0, 1.0));
        let out = drive(&p, &v, &Vector3::zeros());
        assert_eq!(out.current, Vector3::new(5.0, -5.0, 1.0 / p.rm));
    }
}
