//! Sensor-level readings, as a robot's firmware gets them: every IMU's register counts (int16,
//! one count being the part's resolution at its full-scale range) and the wheel encoders'
//! counts. [`Counts`] turns them into what the estimator and the laws read: each IMU's sample
//! in the body frame B, the IMUs fused ([`fuse`]), the wheel speeds over a window of counts.
//! The simulator's `precision: F32` runs this same code on the counts its IMU models give, and
//! so does a board in the loop on the counts the host sends it.

use nalgebra::{Matrix3, Vector3};

use crate::Real;
use crate::encoder::{WindowError, WindowSpeed};
use crate::estimator::{ImuSample, fuse};

/// Most IMUs a counted reading carries.
pub const MAX_IMUS: usize = 8;

/// One IMU's counts: gyro x, y, z, then accelerometer x, y, z, in the sensor's axes.
pub type ImuCounts = [i16; 6];

/// How one IMU's counts become a sample in B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountedImu<T> {
    /// One gyro count, rad/s.
    pub gyro_lsb: T,
    /// One accelerometer count, m/s^2.
    pub accel_lsb: T,
    /// The sensor's axes turned into B (v_B = to_body v_sensor); `None`: mounted along B.
    pub to_body: Option<Matrix3<T>>,
}

/// Where the specific force of a point at rest comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fusion<T> {
    /// The first IMU's accelerometer (the gyros averaged).
    First,
    /// The intercept of all the accelerometers with these weights, one per IMU (Trimpe and
    /// D'Andrea's multi-accelerometer estimate).
    Intercept([T; MAX_IMUS]),
    /// None: the accelerometers do not span space (the gyros only).
    GyroOnly,
}

/// The sensor front end: counts in, the fused reading and the wheel speeds out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counts<T: Real> {
    imus: [CountedImu<T>; MAX_IMUS],
    n: usize,
    fusion: Fusion<T>,
    /// 1 / the number of IMUs.
    inv_count: T,
    speed: WindowSpeed<T>,
}

/// Why a front end cannot be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CountsError {
    /// No IMU, or more than [`MAX_IMUS`].
    Imus(usize),
    /// The encoders' window.
    Window(WindowError),
}

impl<T: Real> Counts<T> {
    /// The front end of `imus` fused by `fusion`, the encoders' counts `count_angle` rad each
    /// made into speeds over a window of `window` steps of `dt` s.
    pub fn new(
        imus: &[CountedImu<T>],
        fusion: Fusion<T>,
        count_angle: T,
        window: usize,
        dt: T,
    ) -> Result<Self, CountsError> {
        if imus.is_empty() || imus.len() > MAX_IMUS {
            return Err(CountsError::Imus(imus.len()));
        }
        let mut all = [imus[0]; MAX_IMUS];
        all[..imus.len()].copy_from_slice(imus);
        Ok(Self {
            imus: all,
            n: imus.len(),
            fusion,
            inv_count: T::one() / T::of(imus.len() as f64),
            speed: WindowSpeed::new(window, count_angle, dt).map_err(CountsError::Window)?,
        })
    }

    /// How many IMUs the counts carry.
    pub fn imus(&self) -> usize {
        self.n
    }

    /// The fused gyro rate (B, rad/s), the specific force of a point at rest (B, m/s^2; none
    /// with [`Fusion::GyroOnly`]) and the wheel speeds (rad/s) of one step's counts: `imus`
    /// (one per IMU, in order) and the encoders' `wheels`.
    #[inline]
    pub fn reading(
        &mut self,
        imus: &[ImuCounts],
        wheels: [i64; 3],
    ) -> (Vector3<T>, Option<Vector3<T>>, Vector3<T>) {
        let zero = ImuSample {
            gyro: Vector3::zeros(),
            accel: Vector3::zeros(),
        };
        let mut samples = [zero; MAX_IMUS];
        let n = self.n.min(imus.len());
        for ((s, c), imu) in samples.iter_mut().zip(imus).zip(&self.imus).take(n) {
            let count = |k: usize| T::of_count(i32::from(c[k]));
            let g = Vector3::new(count(0), count(1), count(2)) * imu.gyro_lsb;
            let a = Vector3::new(count(3), count(4), count(5)) * imu.accel_lsb;
            *s = match &imu.to_body {
                Some(r) => ImuSample {
                    gyro: r * g,
                    accel: r * a,
                },
                None => ImuSample { gyro: g, accel: a },
            };
        }
        let samples = &samples[..n];
        let (gyro, force) = match &self.fusion {
            Fusion::First => fuse(samples, None, self.inv_count),
            Fusion::Intercept(w) => fuse(samples, Some(&w[..n]), self.inv_count),
            Fusion::GyroOnly => (fuse(samples, None, self.inv_count).0, None),
        };
        (gyro, force, self.speed.update(wheels))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_become_readings_in_the_body_frame() {
        // Two IMUs, the second turned by 90 deg about z (its x along B's y).
        let turned = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let imus = [
            CountedImu {
                gyro_lsb: 0.5,
                accel_lsb: 0.25,
                to_body: None,
            },
            CountedImu {
                gyro_lsb: 0.5,
                accel_lsb: 0.25,
                to_body: Some(turned),
            },
        ];
        let mut c = Counts::new(&imus, Fusion::First, 0.01, 2, 0.001).unwrap();
        // Both read the same body rate (2, 0, 1): the turned one sees it as (0, -2, 1).
        let (gyro, force, _) = c.reading(&[[4, 0, 2, 0, 0, 40], [0, -4, 2, 0, 0, 40]], [0; 3]);
        assert_eq!(gyro, Vector3::new(2.0, 0.0, 1.0));
        assert_eq!(force, Some(Vector3::new(0.0, 0.0, 10.0)));
        // Counts 10 apart over the two-step window: 10 x 0.01 rad / 0.002 s.
        c.reading(&[[0; 6]; 2], [5, 0, 0]);
        let (_, _, speed) = c.reading(&[[0; 6]; 2], [10, 0, -10]);
        assert!(
            (speed - Vector3::new(50.0, 0.0, -50.0)).norm() < 1e-9,
            "{speed}"
        );
        let (_, none, _) = Counts::new(&imus, Fusion::GyroOnly, 0.01, 1, 0.001)
            .unwrap()
            .reading(&[[0; 6]; 2], [0; 3]);
        assert_eq!(none, None);
        assert_eq!(
            Counts::<f64>::new(&[], Fusion::First, 0.01, 1, 0.001),
            Err(CountsError::Imus(0))
        );
    }
}
