//! The plants against each other and against the invariants of the exact model.

use crate::common::*;
use cubli::model::{CubeState, Model, Params, frames};
use cubli::plant::PaperPlant;
use cubli::plant::PlantKind;
use cubli::plant::RapierPlant;
use cubli::plant::exact;
use nalgebra::{Matrix3, Vector3};

/// Both forms of the Rapier plant: the multibody and the one-body gyrostat.
const RAPIER: [PlantKind; 2] = [PlantKind::Rapier, PlantKind::RapierRigid];

fn passive_fall_difference(kind: PlantKind, substeps: usize) -> f64 {
    let model = Model::default();
    let init = initial([5.0, -5.0, 10.0], [0.0; 3], [0.0; 3]);
    let c = config(&model, init, 1e-3, substeps);
    let exact = run(build(PlantKind::Exact, &c).as_mut(), 300, Vector3::zeros());
    let rapier = run(build(kind, &c).as_mut(), 300, Vector3::zeros());
    max_attitude_difference_deg(&exact, &rapier)
}

#[test]
fn rapier_passive_fall_matches_exact_within_a_tenth_of_a_degree() {
    for kind in RAPIER {
        let diff = passive_fall_difference(kind, 4);
        eprintln!(
            "{}: passive fall 0.3 s, dt 1 ms, 4 substeps: max attitude difference {diff:.5} deg",
            kind.name()
        );
        assert!(
            diff < 0.1,
            "{}: max attitude difference {diff} deg",
            kind.name()
        );
    }
}

#[test]
fn rapier_error_halves_with_the_substep() {
    for kind in RAPIER {
        let e4 = passive_fall_difference(kind, 4);
        let e8 = passive_fall_difference(kind, 8);
        let e16 = passive_fall_difference(kind, 16);
        eprintln!(
            "{}: substeps 4/8/16: {e4:.5} {e8:.5} {e16:.5} deg; ratios {:.3} {:.3}",
            kind.name(),
            e4 / e8,
            e8 / e16
        );
        for ratio in [e4 / e8, e8 / e16] {
            assert!(
                (1.6..2.4).contains(&ratio),
                "{}: ratio {ratio}",
                kind.name()
            );
        }
    }
}

#[test]
fn rapier_with_spinning_wheels_matches_exact() {
    // Wheels spinning fast and a yaw rate: nonzero vertical momentum and large gyroscopic
    // coupling between cube and rotors.
    let model = Model::default();
    let init = initial([3.0, 2.0, 0.0], [0.5, -0.3, 2.0], [150.0, -80.0, 40.0]);
    let c = config(&model, init, 1e-3, 4);
    let mut exact_plant = build(PlantKind::Exact, &c);
    let exact = run(exact_plant.as_mut(), 300, Vector3::zeros());
    for kind in RAPIER {
        let mut rapier_plant = build(kind, &c);
        let rapier = run(rapier_plant.as_mut(), 300, Vector3::zeros());
        let diff = max_attitude_difference_deg(&exact, &rapier);
        let lz0 = init.vertical_momentum(&model);
        let lz_drift = rapier
            .iter()
            .map(|s| (s.vertical_momentum(&model) - lz0).abs())
            .fold(0.0, f64::max);
        let speed_diff = exact
            .iter()
            .zip(&rapier)
            .map(|(a, b)| (a.wheel_speed - b.wheel_speed).amax())
            .fold(0.0, f64::max);
        let name = kind.name();
        eprintln!(
            "{name}: spinning wheels: attitude diff {diff:.5} deg, wheel speed diff \
             {speed_diff:.3e} rad/s, Lz0 {lz0:.4e}, Lz drift {lz_drift:.3e}"
        );
        assert!(
            lz0.abs() > 0.1,
            "the test needs vertical momentum, got {lz0}"
        );
        assert!(diff < 0.1, "{name}: attitude difference {diff} deg");
        assert!(
            speed_diff < 0.05,
            "{name}: wheel speed difference {speed_diff} rad/s"
        );
        assert!(
            lz_drift < 1e-3 * lz0.abs(),
            "{name}: vertical momentum drift {lz_drift}"
        );
    }
}

#[test]
fn rapier_motor_reaction_matches_exact_accelerations() {
    // From a tilted, moving state, one short step with volts on all three motors: the
    // finite-difference accelerations of each Rapier form against the exact ones.
    let model = Model::default();
    let init = initial([4.0, -3.0, 20.0], [0.2, -0.1, 0.3], [30.0, -20.0, 10.0]);
    let dt = 1e-5;
    let c = config(&model, init, dt, 1);
    let volts = Vector3::new(12.0, -6.0, 3.0);
    for kind in RAPIER {
        let mut plant = build(kind, &c);
        let out = plant.step_volts(&volts);
        let after = plant.state();
        let (omega_dot, wheel_accel) =
            exact::accelerations(&model, &init.q, &init.omega, &init.wheel_speed, &out.torque);
        let fd_omega = (after.omega - init.omega) / dt;
        let fd_wheel = (after.wheel_speed - init.wheel_speed) / dt;
        let e_omega = (fd_omega - omega_dot).norm() / omega_dot.norm();
        let e_wheel = (fd_wheel - wheel_accel).norm() / wheel_accel.norm();
        eprintln!(
            "{}: reaction: relative error omega' {e_omega:.3e}, Omega' {e_wheel:.3e}",
            kind.name()
        );
        // The motor torque dominates gravity here, so a sign or axis error would show at once.
        let (gravity_only, _) = exact::accelerations(
            &model,
            &init.q,
            &init.omega,
            &init.wheel_speed,
            &Vector3::zeros(),
        );
        assert!((omega_dot - gravity_only).norm() > gravity_only.norm());
        assert!(
            e_omega < 1e-3,
            "{}: omega' relative error {e_omega}",
            kind.name()
        );
        assert!(
            e_wheel < 1e-3,
            "{}: Omega' relative error {e_wheel}",
            kind.name()
        );
    }
}

#[test]
fn positive_volts_spin_the_wheel_up_about_its_axis_and_the_cube_back() {
    let model = Model::default();
    let init = initial([0.0; 3], [0.0; 3], [0.0; 3]);
    let c = config(&model, init, 1e-3, 4);
    for kind in PlantKind::ALL {
        for j in 0..3 {
            let mut plant = build(kind, &c);
            let mut v = Vector3::zeros();
            v[j] = 5.0;
            for _ in 0..10 {
                plant.step_volts(&v);
            }
            let s = plant.state();
            let axis = model.a.column(j).into_owned();
            assert!(
                s.wheel_speed[j] > 0.0,
                "{}: wheel {j} speed {}",
                kind.name(),
                s.wheel_speed[j]
            );
            assert!(s.wheel_angle[j] > 0.0, "{}: wheel {j} angle", kind.name());
            assert!(
                s.omega.dot(&axis) < 0.0,
                "{}: cube reaction about a_{j}",
                kind.name()
            );
        }
    }
}

#[test]
fn rapier_locked_inertia_equals_the_paper_values() {
    let model = Model::default();
    for angles in [[0.0; 3], [20.0, -10.0, 45.0]] {
        let c = config(&model, initial(angles, [0.0; 3], [0.0; 3]), 1e-3, 4);
        let plant = RapierPlant::new(&c).expect("default parameters split");
        let j = plant.locked_inertia_about_pivot();
        let err = (j - model.j).abs().max();
        eprintln!("locked inertia error at {angles:?}: {err:.3e} kg m^2");
        assert!(err < 1e-12, "locked inertia {j} differs from J by {err}");
        assert!((plant.total_mass() - model.params.m).abs() < 1e-12);
    }
}

#[test]
fn rapier_rejects_parameters_it_cannot_split() {
    let p = Params {
        ix: 0.0256,
        iy: 0.0256,
        iz: 0.003,
        ..Params::default()
    };
    let model = Model::new(p).unwrap();
    let c = config(&model, initial([0.0; 3], [0.0; 3], [0.0; 3]), 1e-3, 4);
    assert!(RapierPlant::new(&c).is_err());
}

#[test]
fn exact_model_conserves_energy_and_vertical_momentum() {
    // No back-EMF and no volts: tau = 0. Five seconds of full swings (the cube hangs through
    // the floor, which no plant models) with the wheels spinning.
    let p = Params {
        kb: 0.0,
        ..Params::default()
    };
    let model = Model::new(p).unwrap();
    let init = initial([30.0, -20.0, 0.0], [1.0, -2.0, 3.0], [50.0, -30.0, 20.0]);
    let c = config(&model, init, 1e-4, 1);
    let mut plant = build(PlantKind::Exact, &c);
    let (e0, l0) = (init.energy(&model), init.vertical_momentum(&model));
    let mut rotor0 = Vector3::zeros();
    for j in 0..3 {
        rotor0[j] = axial_momentum(&model, &init, j);
    }
    let (mut de, mut dl, mut dr, mut max_tilt) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..50_000 {
        plant.step_volts(&Vector3::zeros());
        let s = plant.state();
        de = de.max((s.energy(&model) - e0).abs());
        dl = dl.max((s.vertical_momentum(&model) - l0).abs());
        for j in 0..3 {
            dr = dr.max((axial_momentum(&model, &s, j) - rotor0[j]).abs());
        }
        max_tilt = max_tilt.max(s.tilt());
    }
    eprintln!(
        "exact 5 s: energy drift {de:.3e} J of {e0:.3} J, Lz drift {dl:.3e}, rotor momentum \
         drift {dr:.3e}, max tilt {:.1} deg",
        frames::to_deg(max_tilt)
    );
    assert!(
        frames::to_deg(max_tilt) > 150.0,
        "the test must swing through large angles"
    );
    assert!(de < 1e-9, "energy drift {de} J");
    assert!(dl < 1e-9, "vertical momentum drift {dl}");
    assert!(dr < 1e-9, "rotor axial momentum drift {dr}");
}

fn axial_momentum(model: &Model, s: &CubeState, j: usize) -> f64 {
    model.params.iw * (model.a.column(j).dot(&s.omega) + s.wheel_speed[j])
}

#[test]
fn exact_model_balances_energy_against_motor_work() {
    let model = Model::default();
    let init = initial([10.0, 5.0, 0.0], [0.0; 3], [0.0; 3]);
    let c = config(&model, init, 1e-4, 1);
    let mut plant = build(PlantKind::Exact, &c);
    let e0 = init.energy(&model);
    let mut worst = 0.0f64;
    for k in 0..10_000 {
        let t = k as f64 * 1e-4;
        let v = Vector3::new(6.0 * (7.0 * t).sin(), -4.0, 3.0 * (3.0 * t).cos());
        plant.step_volts(&v);
        let s = plant.state();
        worst = worst.max((s.energy(&model) - e0 - plant.motor_work()).abs());
    }
    eprintln!(
        "driven exact 1 s: max |E - E0 - W| {worst:.3e} J, W = {:.4} J",
        plant.motor_work()
    );
    assert!(plant.motor_work().abs() > 0.01, "the motors must do work");
    assert!(worst < 1e-9, "energy balance residual {worst} J");
}

#[test]
fn paper_model_holds_the_tilt_to_a_hundredth_of_a_degree_below_9_degrees() {
    let model = Model::default();
    let init = initial([5.0, -5.0, 10.0], [0.0; 3], [0.0; 3]);
    let c = config(&model, init, 1e-3, 1);
    let exact = run(build(PlantKind::Exact, &c).as_mut(), 300, Vector3::zeros());
    let paper = run(build(PlantKind::Paper, &c).as_mut(), 300, Vector3::zeros());
    let mut worst = 0.0f64;
    let mut steps = 0;
    for (e, p) in exact.iter().zip(&paper) {
        if frames::to_deg(e.tilt()) >= 9.0 {
            break;
        }
        worst = worst.max(frames::to_deg((e.tilt() - p.tilt()).abs()));
        steps += 1;
    }
    eprintln!(
        "paper vs exact below 9 deg of tilt ({steps} steps): max tilt difference {worst:.5} deg"
    );
    assert!(steps > 50, "the comparison must cover the fall to 9 deg");
    assert!(worst < 0.01, "tilt difference {worst} deg");
}

/// Central-difference jacobian of the angular accelerations with respect to the attitude
/// angles (columns 0..3) and the rotor torques (columns 3..6), at upright and rest.
fn jacobian(accel: impl Fn(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>) -> [Matrix3<f64>; 2] {
    let h = 1e-6;
    let mut out = [Matrix3::zeros(); 2];
    for (block, m) in out.iter_mut().enumerate() {
        for i in 0..3 {
            let mut d = Vector3::zeros();
            d[i] = h;
            let (plus, minus) = if block == 0 {
                (accel(&d, &Vector3::zeros()), accel(&-d, &Vector3::zeros()))
            } else {
                (accel(&Vector3::zeros(), &d), accel(&Vector3::zeros(), &-d))
            };
            m.set_column(i, &((plus - minus) / (2.0 * h)));
        }
    }
    out
}

#[test]
fn paper_model_linearisation_equals_the_exact_one() {
    let model = Model::default();
    let c = config(&model, initial([0.0; 3], [0.0; 3], [0.0; 3]), 1e-3, 1);
    let paper = PaperPlant::new(&c).unwrap();
    let exact_j = jacobian(|angles, tau| {
        let q = frames::quat_from_angles(angles);
        exact::accelerations(&model, &q, &Vector3::zeros(), &Vector3::zeros(), tau).0
    });
    let paper_j = jacobian(|angles, tau| paper.accelerations(angles, tau).0);
    for k in 0..2 {
        let err = (exact_j[k] - paper_j[k]).abs().max() / exact_j[k].abs().max();
        eprintln!("linearisation block {k}: relative difference {err:.3e}");
        assert!(
            err < 1e-6,
            "block {k}: exact {} paper {}",
            exact_j[k],
            paper_j[k]
        );
    }
    // Velocity terms vanish at rest in both: the exact omega x H is quadratic.
    let h = 1e-6;
    let q = frames::quat_from_angles(&Vector3::zeros());
    for i in 0..3 {
        let mut d = Vector3::zeros();
        d[i] = h;
        let a = exact::accelerations(&model, &q, &d, &Vector3::zeros(), &Vector3::zeros()).0;
        let b = exact::accelerations(&model, &q, &Vector3::zeros(), &d, &Vector3::zeros()).0;
        assert!(a.norm() / h < 1e-5 && b.norm() / h < 1e-5);
    }
}

#[test]
fn closed_loop_balance_agrees_between_engine_and_exact_model() {
    use cubli::experiment::{Drive, crosscheck};
    let scene = cubli::scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    )))
    .unwrap();
    let check = crosscheck(&scene, true, Drive::ClosedLoop).unwrap();
    let rapier = check.max_difference(&check.rapier);
    let paper = check.max_difference(check.paper.as_ref().unwrap());
    eprintln!(
        "closed-loop balance: rapier vs exact {:.4} deg, paper vs exact {:.4} deg",
        rapier.attitude_deg, paper.attitude_deg
    );
    assert!(rapier.attitude_deg < 0.1, "{rapier:?}");
    // The paper's model is a small-angle model: further off, but it balances the same way.
    assert!(paper.attitude_deg > rapier.attitude_deg && paper.attitude_deg < 2.0);
    // The replay of the same run diverges: upright is unstable in the open loop.
    let replay = crosscheck(&scene, true, Drive::Replay).unwrap();
    assert!(replay.max_difference(&replay.rapier).attitude_deg > rapier.attitude_deg);
}

#[test]
fn rapier_matches_exact_for_an_asymmetric_cube() {
    // Ix != Iy: the cube link's principal axes and the paper's pairing of alpha with Iy matter.
    let p = Params {
        ix: 0.040,
        iy: 0.035,
        iz: 0.012,
        ..Params::default()
    };
    let model = Model::new(p).unwrap();
    let init = initial([4.0, 3.0, -20.0], [0.3, -0.2, 1.0], [40.0, -60.0, 20.0]);
    let c = config(&model, init, 1e-3, 4);
    let plant = RapierPlant::new(&c).expect("these parameters split");
    let err = (plant.locked_inertia_about_pivot() - model.j).abs().max();
    assert!(err < 1e-12, "locked inertia off by {err}");
    let exact = run(
        build(PlantKind::Exact, &c).as_mut(),
        300,
        Vector3::new(3.0, -2.0, 1.0),
    );
    for kind in RAPIER {
        let rapier = run(build(kind, &c).as_mut(), 300, Vector3::new(3.0, -2.0, 1.0));
        let diff = max_attitude_difference_deg(&exact, &rapier);
        eprintln!(
            "{}: asymmetric cube, driven 0.3 s: max attitude difference {diff:.5} deg",
            kind.name()
        );
        assert!(
            diff < 0.1,
            "{}: attitude difference {diff} deg",
            kind.name()
        );
    }
}

#[test]
fn exact_model_converges_at_fourth_order() {
    // The reference must be far more accurate than the engine it judges: halving the RK4 step
    // divides the error by about 16.
    let model = Model::default();
    let init = initial([5.0, -5.0, 10.0], [0.2, 0.1, -0.3], [30.0, 0.0, -20.0]);
    let fall = |dt: f64| {
        let c = config(&model, init, dt, 1);
        let steps = (0.3 / dt).round() as usize;
        *run(
            build(PlantKind::Exact, &c).as_mut(),
            steps,
            Vector3::new(1.0, 0.0, -1.0),
        )
        .last()
        .unwrap()
    };
    let reference = fall(2.5e-4);
    let err = |dt: f64| frames::to_deg(fall(dt).q.angle_to(&reference.q));
    let (e1, e2) = (err(4e-3), err(2e-3));
    eprintln!(
        "exact RK4 attitude error at 0.3 s: dt 4 ms {e1:.3e} deg, 2 ms {e2:.3e} deg, ratio {:.1}",
        e1 / e2
    );
    assert!((12.0..20.0).contains(&(e1 / e2)), "ratio {}", e1 / e2);
    assert!(
        err(1e-3) < 1e-6,
        "at the default step the reference is within 1e-6 deg"
    );
}
