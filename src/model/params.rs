//! Physical parameters (the paper's Table 1) and the constants derived from them once.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::frames;

/// Physical parameters in SI units. Defaults are the paper's Table 1 with Kb = Kt.
///
/// `ix`, `iy`, `iz` are the inertia about the pivot corner O, in the body frame, of the
/// whole system with the wheels locked (shell, motors and rotors with their full inertia).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Total mass, kg.
    pub m: f64,
    /// Distance from the corner O to the centre of mass, m.
    pub l: f64,
    /// Locked inertia about O along x_B, kg m^2.
    pub ix: f64,
    /// Locked inertia about O along y_B, kg m^2.
    pub iy: f64,
    /// Locked inertia about O along z_B (the main diagonal), kg m^2.
    pub iz: f64,
    /// Axial inertia of one rotor, kg m^2.
    pub iw: f64,
    /// Motor torque constant, N m/A.
    pub kt: f64,
    /// Motor back-EMF constant, V s/rad.
    pub kb: f64,
    /// Armature resistance, ohm.
    pub rm: f64,
    /// Gravitational acceleration, m/s^2.
    pub g: f64,
    /// Supply voltage limit, V: commands are clipped to [-v_max, v_max].
    pub v_max: f64,
    /// Optional driver current limit, A: the armature current is clipped to [-i_max, i_max].
    pub i_max: Option<f64>,
    /// Each rotor's viscous friction (bearing and motor), N m s/rad: a torque -viscous Omega.
    #[serde(skip_serializing_if = "is_zero")]
    pub viscous: f64,
    /// Each rotor's Coulomb friction, N m: a torque -coulomb sign(Omega), smoothed below
    /// 0.01 rad/s as the `Friction` fault's.
    #[serde(skip_serializing_if = "is_zero")]
    pub coulomb: f64,
    /// The battery's internal resistance, ohm: the supply sags to v_max - r_battery I_bus with
    /// the drivers' total current ([`crate::model::motor::Motors::bus_volts`]).
    #[serde(skip_serializing_if = "is_zero")]
    pub r_battery: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for Params {
    fn default() -> Self {
        Self {
            m: 1.4,
            l: 0.135,
            ix: 0.0347,
            iy: 0.0347,
            iz: 0.0116,
            iw: 0.00155,
            kt: 0.0251,
            kb: 0.0251,
            rm: 0.464,
            g: 9.81,
            v_max: 24.0,
            i_max: None,
            viscous: 0.0,
            coulomb: 0.0,
            r_battery: 0.0,
        }
    }
}

/// Distance of each wheel centre from the cube centre along +a_j, as a fraction of the side.
/// Only the Rapier mass split and the drawings use it: once J is fixed, where an axisymmetric
/// rotor sits on its axis does not change the dynamics.
pub const WHEEL_OFFSET_FRACTION: f64 = 0.3;

/// Immutable model: parameters plus the constants every plant and controller shares.
#[derive(Debug, Clone)]
pub struct Model {
    /// The physical parameters it was derived from.
    pub params: Params,
    /// Locked inertia about O in B, diag(Ix, Iy, Iz), kg m^2.
    pub j: Matrix3<f64>,
    /// Wheel axes as columns (Tbf).
    pub a: Matrix3<f64>,
    /// Centre of mass in B, (0, 0, l), m.
    pub r_c: Vector3<f64>,
    /// Inverse of J - Iw A A^T, the effective inertia of the cube with free wheels.
    pub m_eff_inv: Matrix3<f64>,
    /// Cube side s = 2 l / sqrt 3, m.
    pub side: f64,
}

/// Parameters from which no model can be derived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `params.{field}`: {rule}")]
pub struct ModelError {
    /// The parameter at fault, as named in a scene's `params`.
    pub field: &'static str,
    pub rule: String,
}

impl Model {
    /// Derives the constants, or says which parameter makes that impossible in floating point
    /// (inertias so small that the effective inertia cannot be inverted, say).
    pub fn new(params: Params) -> Result<Self, ModelError> {
        let j = Matrix3::from_diagonal(&Vector3::new(params.ix, params.iy, params.iz));
        let a = frames::tbf();
        let m_eff = j - params.iw * a * a.transpose();
        let m_eff_inv = m_eff
            .try_inverse()
            .filter(|m| m.iter().all(|x| x.is_finite()))
            .ok_or_else(|| ModelError {
                field: "ix",
                rule: format!(
                    "the effective inertia J - Iw A A^T (ix {:e}, iy {:e}, iz {:e}, iw {:e} \
                     kg m^2) cannot be inverted in double precision; use inertias above \
                     about 1e-100 kg m^2",
                    params.ix, params.iy, params.iz, params.iw
                ),
            })?;
        Ok(Self {
            params,
            j,
            a,
            r_c: Vector3::new(0.0, 0.0, params.l),
            m_eff_inv,
            side: 2.0 * params.l / 3f64.sqrt(),
        })
    }

    /// Gravity in world coordinates, m/s^2.
    pub fn gravity_world(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.params.g)
    }

    /// Centre of wheel `j` in B, m.
    pub fn wheel_centre(&self, j: usize) -> Vector3<f64> {
        self.r_c + WHEEL_OFFSET_FRACTION * self.side * self.a.column(j)
    }

    /// The cube's eight vertices in B, m. The pivot corner O is the first.
    pub fn vertices_body(&self) -> [Vector3<f64>; 8] {
        let centre = self.r_c;
        let h = self.side / 2.0;
        let mut out = [Vector3::zeros(); 8];
        for (k, v) in out.iter_mut().enumerate() {
            let sign = |bit: usize| if k & (1 << bit) == 0 { -1.0 } else { 1.0 };
            *v = centre
                + h * (sign(0) * self.a.column(0)
                    + sign(1) * self.a.column(1)
                    + sign(2) * self.a.column(2));
        }
        out
    }
}

impl Default for Model {
    fn default() -> Self {
        Self::new(Params::default()).unwrap_or_else(|e| unreachable!("Table 1 builds: {e}"))
    }
}
