//! The sensing chain on its own against the truth: bias convergence, the steady error the
//! noise densities predict, and the multi-accelerometer vertical exact where one IMU's is not.

use cubli::control::Precision::F64;
use cubli::model::{CubeState, Model, frames};
use cubli::plant::PlantKind;
use cubli::sensing::{self, Estimator, EstimatorSpec};
use cubli::sensing::{AxisSpec, Imu, ImuSpec};
use nalgebra::{UnitQuaternion, Vector3};

const DT: f64 = 1e-3;

/// Tilt of the estimate from the truth: the angle between the two verticals in B, rad.
fn tilt_error(truth: &UnitQuaternion<f64>, estimate: &UnitQuaternion<f64>) -> f64 {
    let z = Vector3::z();
    angle(
        &truth.inverse_transform_vector(&z),
        &estimate.inverse_transform_vector(&z),
    )
}

/// The angle between two vectors, accurate when it is tiny (acos is not below about 1e-8).
fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// A cube at rest at `q`: the specific force of any point is R^T (0, 0, g).
fn at_rest(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.inverse_transform_vector(&Vector3::new(0.0, 0.0, 9.81))
}

#[test]
fn mahony_learns_a_gyro_bias_and_holds_the_attitude() {
    let q = frames::quat_from_angles(&Vector3::new(0.05, -0.03, 0.2));
    let bias = Vector3::new(0.01, -0.02, 0.005);
    let mut e = Estimator::new(&EstimatorSpec::Mahony { kp: 2.0, ki: 0.5 }, q, F64);
    let f = at_rest(&q);
    let mut worst_late = 0.0f64;
    for k in 0..60_000 {
        let (seen, _) = e.update(&bias, Some(&f), DT);
        if k > 50_000 {
            worst_late = worst_late.max(tilt_error(&q, &seen));
        }
    }
    // The tilt bias components are observed (the yaw component about the vertical is not).
    let up = q.inverse_transform_vector(&Vector3::z());
    let tilt_part = |v: Vector3<f64>| v - up * up.dot(&v);
    let left = (tilt_part(e.bias()) + tilt_part(bias)).norm() / tilt_part(bias).norm();
    eprintln!(
        "mahony: bias learnt to {left:.2e} of its tilt part, tilt error {:.2e} deg after 50 s",
        frames::to_deg(worst_late)
    );
    assert!(left < 1e-3, "bias left {left}");
    assert!(frames::to_deg(worst_late) < 1e-3);
    // Without the integral the same bias leaves a standing error of |b| / kp.
    let mut c = Estimator::new(&EstimatorSpec::Complementary(2.0), q, F64);
    let mut last = q;
    for _ in 0..20_000 {
        last = c.update(&bias, Some(&f), DT).0;
    }
    let standing = tilt_error(&q, &last);
    let predicted = tilt_part(bias).norm() / 2.0;
    eprintln!(
        "complementary: standing error {standing:.4e} rad, |b_tilt| / kp {predicted:.4e} rad"
    );
    assert!((standing - predicted).abs() < 0.02 * predicted);
}

/// A cube at rest seen by noisy sensors: the complementary filter's tilt error is an
/// Ornstein-Uhlenbeck process with per-axis variance Ng^2 / (2 kp) + kp Na^2 / (2 g^2).
#[test]
fn the_steady_error_under_noise_is_what_the_densities_predict() {
    let (ng, na, kp, g) = (1e-3, 5e-3, 3.0, 9.81);
    let spec = ImuSpec {
        gyro: Some(AxisSpec {
            noise_density: ng,
            ..AxisSpec::default()
        }),
        accel: Some(AxisSpec {
            noise_density: na,
            ..AxisSpec::default()
        }),
        ..ImuSpec::default()
    };
    let mut imu = Imu::new(&spec, DT, 11, 0);
    let q = UnitQuaternion::identity();
    let mut e = Estimator::new(&EstimatorSpec::Complementary(kp), q, F64);
    let f = at_rest(&q);
    let (mut sq, mut n) = (0.0, 0u64);
    for k in 0..400_000 {
        let (gyro, accel) = imu.read(&Vector3::zeros(), &Vector3::zeros(), &f);
        let (seen, _) = e.update(&gyro, Some(&accel), DT);
        if k > 10_000 {
            let err = tilt_error(&q, &seen);
            sq += err * err;
            n += 1;
        }
    }
    let rms = (sq / n as f64).sqrt();
    let per_axis = ng * ng / (2.0 * kp) + kp * na * na / (2.0 * g * g);
    let predicted = (2.0 * per_axis).sqrt();
    eprintln!("noise: tilt error RMS {rms:.4e} rad, predicted {predicted:.4e} rad");
    assert!(
        (rms - predicted).abs() < 0.05 * predicted,
        "{rms} against {predicted}"
    );
}

/// A cube falling off its corner with spinning wheels: every accelerometer feels the turning,
/// but the intercept of six at the face centres is the corner's specific force exactly, while
/// one at the centre of mass reads the vertical wrong by degrees.
#[test]
fn the_multi_accelerometer_vertical_is_exact_where_one_accelerometer_is_not() {
    let model = Model::default();
    let initial = CubeState {
        q: frames::quat_from_angles(&Vector3::new(0.1, -0.08, 0.3)),
        omega: Vector3::new(0.5, -0.3, 1.0),
        wheel_speed: Vector3::new(80.0, -40.0, 20.0),
        ..CubeState::upright()
    };
    let config = crate::common::config(&model, initial, DT, 4);
    let mut plant = crate::common::build(PlantKind::Exact, &config);
    let specs = cubli::sensing::one_per_face(&model, cubli::sensing::Part::Icm42688);
    let perfect: Vec<ImuSpec> = specs.iter().map(|s| ImuSpec { part: None, ..*s }).collect();
    let mut imus: Vec<Imu> = perfect
        .iter()
        .enumerate()
        .map(|(k, s)| Imu::new(s, DT, 3, k as u64))
        .collect();
    let positions: Vec<Vector3<f64>> = imus.iter().map(|i| i.position).collect();
    let w = sensing::intercept_weights(&positions).expect("six face centres span space");
    let mut centre = Imu::new(
        &ImuSpec {
            position: model.r_c.into(),
            ..ImuSpec::default()
        },
        DT,
        3,
        9,
    );
    let (mut multi_worst, mut single_worst) = (0.0f64, 0.0f64);
    let mut last = plant.state();
    for _ in 0..400 {
        plant.step_volts(&Vector3::new(6.0, -6.0, 3.0));
        let s = plant.state();
        let omega_dot = (s.omega - last.omega) / DT;
        let f_o = s.q.inverse_transform_vector(&-model.gravity_world());
        let readings: Vec<Vector3<f64>> = imus
            .iter_mut()
            .map(|i| i.read(&s.omega, &omega_dot, &f_o).1)
            .collect();
        let intercept: Vector3<f64> = readings.iter().zip(&w).map(|(f, c)| f * *c).sum();
        let up = s.q.inverse_transform_vector(&Vector3::z());
        multi_worst = multi_worst.max(angle(&intercept, &up));
        let one = centre.read(&s.omega, &omega_dot, &f_o).1;
        single_worst = single_worst.max(angle(&one, &up));
        last = s;
    }
    eprintln!(
        "vertical from six accelerometers off by {:.2e} deg at most, from one at the centre {:.2} deg",
        frames::to_deg(multi_worst),
        frames::to_deg(single_worst)
    );
    assert!(frames::to_deg(multi_worst) < 1e-9);
    assert!(frames::to_deg(single_worst) > 1.0);
}

/// Encoders at a constant 50 rad/s: the window's speed is the count rate, within one count per
/// window; edge timing within one step per count.
#[test]
fn encoders_count_like_real_ones() {
    use cubli::sensing::{EncoderSpec, Encoders, SpeedFrom};
    let speed = 50.0;
    for (from, tolerance) in [
        (SpeedFrom::Window(10), 1.0),
        (SpeedFrom::EdgeTiming(0.05), 0.25),
    ] {
        let spec = EncoderSpec {
            counts_per_rev: 1024,
            speed: from,
        };
        let mut e = Encoders::new(spec, DT);
        let count = std::f64::consts::TAU / 1024.0;
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let angle = Vector3::new(speed * k as f64 * DT, -speed * k as f64 * DT, 0.0);
            let (counted, seen) = e.read(&angle);
            assert!((angle.x - counted.x) >= 0.0 && (angle.x - counted.x) < count + 1e-12);
            if k > 100 {
                worst = worst
                    .max((seen.x - speed).abs())
                    .max((seen.y + speed).abs());
                assert_eq!(seen.z, 0.0);
            }
        }
        // One count per window (10 ms) is 0.61 rad/s; 50 rad/s is 8.1 counts a step.
        eprintln!("encoder {from:?}: speed within {worst:.3} rad/s");
        assert!(
            worst < tolerance * (count / (10.0 * DT)) + 1e-9,
            "{from:?}: {worst}"
        );
    }
}

/// A sensing scene runs bit-identically twice (every noise stream comes from the seed).
#[test]
fn sensing_runs_are_reproducible() {
    use cubli::experiment::rig::{self, RigRequest};
    use cubli::sim::{self, Trajectory};
    let scene = cubli::scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/sensing-multi-accel.ron"
    )))
    .unwrap()
    .with_duration(0.3)
    .unwrap();
    let run = || {
        let mut rig = rig::build(&scene, &RigRequest::default()).unwrap();
        let mut traj = Trajectory::default();
        sim::run(&mut rig, &mut [&mut traj]).unwrap();
        traj.records
            .iter()
            .map(|r| (r.measured.q.coords, r.raw.map(|w| w.accel)))
            .collect::<Vec<_>>()
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    assert!(a.iter().all(|x| x.1.is_some()), "raw readings recorded");
}
