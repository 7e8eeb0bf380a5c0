//! The search of one direction: its starts, a witness for a push, the bracket and the bisection.

use nalgebra::Vector3;

use crate::experiment::capture::{Capture, Form};
use crate::model::Model;
use crate::numerics::random::Stream;
use crate::scene::Scene;

use super::case::START_FRACTION;
use super::{Case, DirectionLimit, LimitSettings};

/// The searches of one direction: its sweep scene at any push, the settings, the starts.
pub struct Search<'a> {
    /// The scene with the push set to a magnitude, N.
    pub scene_at: &'a (dyn Fn(f64) -> Result<Scene, String> + Sync),
    /// How hard to try.
    pub settings: LimitSettings,
    /// Push direction, degrees from world x (for the starts and the report).
    pub azimuth_deg: f64,
    /// Push duration, s (for the 1-D references).
    pub duration_s: f64,
    /// The push's disturbance index.
    pub push: usize,
    /// Hears of each push tried: (azimuth deg, push N, whether a witness was found).
    pub tried: Option<&'a (dyn Fn(f64, f64, bool) + Sync)>,
}

impl Search<'_> {
    /// The open-loop starts in z: every motor against the tilt (yaw free), then the torque
    /// along the tilt axis (zero yaw), then perturbations of the first.
    fn starts(&self, model: &Model) -> Vec<Vec<f64>> {
        let n = self.settings.pieces;
        let az = crate::model::frames::to_rad(self.azimuth_deg);
        let axis = Vector3::z().cross(&Vector3::new(az.cos(), az.sin(), 0.0));
        let c = model.a.transpose() * axis;
        let largest = c.amax().max(1e-12);
        let asin = |f: f64| f.clamp(-START_FRACTION, START_FRACTION).asin();
        let yaw_free: Vec<f64> = (0..n)
            .flat_map(|_| {
                c.iter()
                    .map(|cj| asin(START_FRACTION * cj.signum()))
                    .collect::<Vec<_>>()
            })
            .collect();
        let zero_yaw: Vec<f64> = (0..n)
            .flat_map(|_| {
                c.iter()
                    .map(|cj| asin(START_FRACTION * cj / largest))
                    .collect::<Vec<_>>()
            })
            .collect();
        let mut starts = vec![yaw_free.clone(), zero_yaw];
        let mut rng = Stream::new(self.azimuth_deg.to_bits(), 0);
        while starts.len() < self.settings.starts.max(1) {
            starts.push(
                yaw_free
                    .iter()
                    .map(|z| z + 0.6 * (rng.uniform() - 0.5))
                    .collect(),
            );
        }
        starts.truncate(self.settings.starts.max(1));
        starts
    }

    /// A witness for a push of `force` N, searched from `warm` first (if any).
    fn witness(
        &self,
        force: f64,
        warm: Option<&Vec<f64>>,
        evaluations: &std::sync::atomic::AtomicU64,
    ) -> Result<Option<Vec<f64>>, String> {
        let scene = (self.scene_at)(force)?;
        let case = Case::new(&scene, &self.settings, self.push)?;
        let starts = warm
            .cloned()
            .into_iter()
            .chain(std::iter::once(case.law_start()))
            .chain(self.starts(&scene.truth));
        for z0 in starts {
            let z = super::optimise::optimise(&case, z0, self.settings.iterations, evaluations);
            evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if case.caught(&case.volts(&z)) {
                if let Some(tried) = self.tried {
                    tried(self.azimuth_deg, force, true);
                }
                return Ok(Some(z));
            }
        }
        if let Some(tried) = self.tried {
            tried(self.azimuth_deg, force, false);
        }
        Ok(None)
    }

    /// A witness (commands per piece, as a report holds them) for a push of `force` N,
    /// searched from `warm` (the same) first: the history optimised near a shipped limit.
    pub fn witness_near(
        &self,
        force: f64,
        warm: &[[f64; 3]],
    ) -> Result<Option<Vec<[f64; 3]>>, String> {
        let scene = (self.scene_at)(force)?;
        let p = &scene.truth.params;
        let scale = p.i_max.unwrap_or(p.v_max);
        let z: Vec<f64> = warm
            .iter()
            .flatten()
            .map(|c| (c / scale).clamp(-1.0, 1.0).asin())
            .collect();
        let evaluations = std::sync::atomic::AtomicU64::new(0);
        let case = Case::new(&scene, &self.settings, self.push)?;
        Ok(self
            .witness(force, Some(&z), &evaluations)?
            .map(|z| case.volts(&z).iter().map(|v| [v.x, v.y, v.z]).collect()))
    }

    /// The limit of this direction.
    pub fn run(&self) -> Result<DirectionLimit, String> {
        let scene = (self.scene_at)(1.0)?;
        let capture = Capture::new(&scene.truth, crate::model::frames::to_rad(self.azimuth_deg));
        let zero_yaw_n = capture.limit(self.duration_s, Form::ZeroYaw);
        let yaw_free_n = capture.limit(self.duration_s, Form::YawFree);
        let evaluations = std::sync::atomic::AtomicU64::new(0);
        let tol = self.settings.tolerance_n;
        let mut f = zero_yaw_n.max(1.0);
        let mut lo: Option<(f64, Vec<f64>)> = None;
        let mut hi: Option<f64> = None;
        // Bracket: up by 10 % from a witnessed push, down from a missed one.
        while lo.is_none() || hi.is_none() {
            let warm = lo.as_ref().map(|(_, z)| z);
            match self.witness(f, warm, &evaluations)? {
                Some(z) => {
                    lo = Some((f, z));
                    f *= 1.1;
                }
                None => {
                    hi = Some(f);
                    if f < tol {
                        break;
                    }
                    f /= 1.1;
                }
            }
            if lo.is_some() && hi.is_some_and(|h| h <= lo.as_ref().map_or(0.0, |l| l.0)) {
                hi = None;
            }
        }
        let (mut lo, mut hi) = (lo.unwrap_or((0.0, Vec::new())), hi.unwrap_or(f));
        while hi - lo.0 > tol {
            let mid = 0.5 * (lo.0 + hi);
            // Below the spacing of the numbers there the interval no longer shrinks.
            if mid <= lo.0 || mid >= hi {
                break;
            }
            match self.witness(mid, Some(&lo.1), &evaluations)? {
                Some(z) => lo = (mid, z),
                None => hi = mid,
            }
        }
        let case = Case::new(&(self.scene_at)(lo.0)?, &self.settings, self.push)?;
        let current = case.truth.params.i_max.is_some();
        let witness: Vec<[f64; 3]> = case.volts(&lo.1).iter().map(|v| [v.x, v.y, v.z]).collect();
        Ok(DirectionLimit {
            azimuth_deg: self.azimuth_deg,
            zero_yaw_n,
            yaw_free_n,
            optimised_n: lo.0,
            missed_n: hi,
            witness_v: if current { Vec::new() } else { witness.clone() },
            witness_a: if current { witness } else { Vec::new() },
            evaluations: evaluations.into_inner(),
        })
    }
}
