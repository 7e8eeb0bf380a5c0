//! The bodies of the Rapier plant, shared by every support: how the locked system is split
//! into a cube link and three wheels, and the conversions to Rapier's glam types.

use nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::prelude::*;

use crate::model::Model;

/// Wheel mass as a fraction of the total mass. Any axisymmetric rotor gives the same dynamics
/// once the locked inertia J is fixed; the cube link takes the remainder.
const WHEEL_MASS_FRACTION: f64 = 0.1;
/// Wheel transverse inertia about its centre as a fraction of Iw (a thin disc: 1/2).
const WHEEL_TRANSVERSE_FRACTION: f64 = 0.5;

pub use crate::plant::BuildError;

/// Mass properties of one body about its own centre of mass, in the cube frame B.
#[derive(Debug, Clone, Copy)]
pub struct BodyMass {
    pub mass: f64,
    /// Centre of mass in B, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of B, kg m^2.
    pub inertia: Matrix3<f64>,
}

impl BodyMass {
    /// Inertia about the corner O, axes of B (parallel-axis theorem).
    pub fn about_pivot(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + self.mass * (c.norm_squared() * Matrix3::identity() - c * c.transpose())
    }
}

/// How the locked system is split into a cube link and three wheels.
#[derive(Debug, Clone, Copy)]
pub struct MassSplit {
    pub cube: BodyMass,
    pub wheels: [BodyMass; 3],
}

impl MassSplit {
    /// Splits the model so that the locked total has mass m, centre of mass r_c and inertia
    /// about O exactly J = diag(Ix, Iy, Iz).
    pub fn new(model: &Model) -> Result<Self, BuildError> {
        let p = &model.params;
        let wheel_mass = WHEEL_MASS_FRACTION * p.m;
        let transverse = WHEEL_TRANSVERSE_FRACTION * p.iw;
        let wheels: [BodyMass; 3] = std::array::from_fn(|j| {
            let a = model.a.column(j).into_owned();
            BodyMass {
                mass: wheel_mass,
                com: model.wheel_centre(j),
                inertia: transverse * Matrix3::identity() + (p.iw - transverse) * a * a.transpose(),
            }
        });
        let cube_mass = p.m - 3.0 * wheel_mass;
        let wheel_moment: Vector3<f64> = wheels.iter().map(|w| w.mass * w.com).sum();
        let cube_com = (p.m * model.r_c - wheel_moment) / cube_mass;
        let wheels_about_pivot: Matrix3<f64> = wheels.iter().map(BodyMass::about_pivot).sum();
        let shift = cube_mass
            * (cube_com.norm_squared() * Matrix3::identity() - cube_com * cube_com.transpose());
        let cube_inertia = model.j - wheels_about_pivot - shift;
        let eig = SymmetricEigen::new(cube_inertia);
        let l = eig.eigenvalues;
        if l.min() <= 0.0 {
            return Err(BuildError::MassSplit(format!(
                "the cube link's inertia about its centre of mass would not be positive \
                 (principal values {:.3e}, {:.3e}, {:.3e} kg m^2)",
                l[0], l[1], l[2]
            )));
        }
        if (0..3).any(|i| l[i] > l[(i + 1) % 3] + l[(i + 2) % 3]) {
            return Err(BuildError::MassSplit(format!(
                "the cube link's inertia would violate the triangle inequality \
                 (principal values {:.3e}, {:.3e}, {:.3e} kg m^2)",
                l[0], l[1], l[2]
            )));
        }
        Ok(Self {
            cube: BodyMass {
                mass: cube_mass,
                com: cube_com,
                inertia: cube_inertia,
            },
            wheels,
        })
    }
}

pub fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub fn from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

pub fn quat_from_glam(r: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(r.w, r.x, r.y, r.z))
}

/// Rapier mass properties (in the body's local frame, here B) from a `BodyMass`.
///
/// The principal frame comes from nalgebra's symmetric eigen-decomposition made right-handed:
/// parry's own `with_inertia_matrix` picks wrong axes when two principal values are equal.
pub fn mass_properties(body: &BodyMass) -> MassProperties {
    let eig = SymmetricEigen::new(body.inertia);
    let mut axes = eig.eigenvectors;
    if axes.determinant() < 0.0 {
        axes.column_mut(2).neg_mut();
    }
    let frame = UnitQuaternion::from_matrix(&axes);
    let c = frame.coords;
    MassProperties::with_principal_inertia_frame(
        to_glam(&body.com),
        body.mass,
        to_glam(&eig.eigenvalues),
        Rotation::from_xyzw(c.x, c.y, c.z, c.w).normalize(),
    )
}

pub fn quat_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    let c = q.coords;
    Rotation::from_xyzw(c.x, c.y, c.z, c.w).normalize()
}

pub fn pose_to_glam(q: &UnitQuaternion<f64>, t: &Vector3<f64>) -> Pose {
    Pose::from_parts(to_glam(t), quat_to_glam(q))
}
