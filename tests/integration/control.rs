//! Controllers: the fuzzy engine against hand computation and the paper's tables, the
//! allocation against the motor law, the LQR design, and closed-loop balance on every plant.

use cubli::control::allocation;
use cubli::control::lqr::{self, Lqr};
use cubli::control::{Controller, ControllerKind, LqrSettings, Reference};
use cubli::control::{Defuzz, FuzzyEngine, PAPER_RULES, RuleBase};
use cubli::experiment::rig::{self, RigRequest};
use cubli::model::{Model, Params, frames, motor};
use cubli::plant::PlantKind;
use cubli::scene;
use cubli::sim::{self, Trajectory};
use nalgebra::Vector3;

const LABELS: [&str; 7] = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"];

/// Tables 2 to 4 of the paper as printed (rows E = NB..PB, columns EC = NB..PB), with the
/// misprint "ZZ" of Table 2 read as Z.
const PAPER_KP: &str = "PB PB PM PM PS Z Z / PB PB PM PS PS Z NS / PM PM PM PS Z NS NS / \
    PM PM PS Z NS NM NM / PS PS Z NS NS NM NM / PS Z NS NM NM NM NB / Z Z NM NM NM NB NB";
const PAPER_KI: &str = "NB NB NM NM NS Z Z / NB NB NM NS NS Z Z / NB NM NS NS Z PS PS / \
    NM NM NS Z PS PM PM / NM NS Z PS PS PM PB / Z Z PS PS PM PB PB / Z Z PS PM PM PB PB";
const PAPER_KD: &str = "PS NS NB NB NB NM PS / PS NS NB NM NM NS Z / Z NS NM NM NS NS Z / \
    Z NS NS NS NS NS Z / Z Z Z Z Z Z Z / PB NS PS PS PS PS PB / PB PM PM PM PS PS PB";

fn table(text: &str) -> Vec<Vec<String>> {
    text.split('/')
        .map(|row| row.split_whitespace().map(String::from).collect())
        .collect()
}

fn rule_base() -> RuleBase {
    ron::from_str(PAPER_RULES).expect("the asset parses")
}

#[test]
fn the_rule_asset_matches_the_paper_cell_by_cell() {
    let rb = rule_base();
    for (name, out, paper) in [
        ("kp", &rb.outputs.kp, PAPER_KP),
        ("ki", &rb.outputs.ki, PAPER_KI),
        ("kd", &rb.outputs.kd, PAPER_KD),
    ] {
        assert_eq!(out.rules, table(paper), "table {name}");
        let names: Vec<&str> = out.variable.terms.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, LABELS);
    }
    assert_eq!(rb.inputs.e.universe, (-6.0, 6.0));
    assert_eq!(rb.inputs.ec.universe, (-6.0, 6.0));
    assert_eq!(rb.outputs.kp.variable.universe, (-3.0, 3.0));
    assert_eq!(rb.outputs.ki.variable.universe, (-0.08, 0.08));
    assert_eq!(rb.outputs.kd.variable.universe, (-1.0, 1.0));
}

#[test]
fn fuzzy_engine_matches_hand_computed_values() {
    let eng = FuzzyEngine::paper();
    // e = 0.5: Z 0.75, PS 0.25; ec = 0: Z 1. kp rules: (Z, Z) -> Z at 0.75, (PS, Z) -> NS at
    // 0.25. The aggregated set's pieces integrate to area 19/16 and moment -11/32.
    let out = eng.infer(0.5, 0.0, Defuzz::Centroid);
    assert!((out[0] + 11.0 / 38.0).abs() < 1e-12, "dkp {}", out[0]);
    let wa = eng.infer(0.5, 0.0, Defuzz::WeightedAverage);
    assert!((wa[0] + 0.25).abs() < 1e-12, "weighted dkp {}", wa[0]);
    // e = 1, ec = 0: Z and NS both at 0.5, a trapezoid from -2 to 1 symmetric about -0.5.
    let out = eng.infer(1.0, 0.0, Defuzz::Centroid);
    assert!((out[0] + 0.5).abs() < 1e-12);
    // A lone right shoulder clipped at 1 on [-3, 3]: its centroid is 2 + 2/3, short of 3.
    let out = eng.infer(-6.0, -6.0, Defuzz::Centroid);
    assert!((out[0] - 8.0 / 3.0).abs() < 1e-12);
    // Inputs beyond the universe are clamped onto it.
    assert_eq!(eng.infer(-60.0, -9.0, Defuzz::Centroid), out);
    // ki at (0, 0): the Z x Z rule gives Z, centroid 0.
    assert!(eng.infer(0.0, 0.0, Defuzz::Centroid)[1].abs() < 1e-15);
}

#[test]
fn exact_centroid_agrees_with_dense_sampling() {
    let eng = FuzzyEngine::paper();
    let mut worst = [0.0f64; 3];
    let mut k = 0;
    for i in 0..=24 {
        for j in 0..=24 {
            let (e, ec) = (
                -6.0 + 0.5 * i as f64 + 0.13 * (k % 3) as f64,
                -6.0 + 0.5 * j as f64,
            );
            k += 1;
            let exact = eng.infer(e, ec, Defuzz::Centroid);
            let dense = eng.infer(e, ec, Defuzz::Sampled(200_001));
            for o in 0..3 {
                let (lo, hi) = eng.output_universe(o);
                worst[o] = worst[o].max((exact[o] - dense[o]).abs() / (hi - lo));
            }
        }
    }
    eprintln!("exact vs 200001-point centroid, relative to the range: {worst:?}");
    assert!(worst.iter().all(|w| *w < 1e-5), "{worst:?}");
    // MATLAB's 101-point sum is within a few per cent of the range of the exact one.
    let s = eng.infer(0.5, 0.0, Defuzz::Sampled(101))[0];
    assert!((s + 11.0 / 38.0).abs() < 0.02 * 6.0 && s != -11.0 / 38.0);
}

fn negate(label: &str) -> &str {
    let k = LABELS.iter().position(|l| *l == label).unwrap();
    LABELS[6 - k]
}

#[test]
fn fuzzy_surfaces_are_odd_where_the_tables_are() {
    let eng = FuzzyEngine::paper();
    let rb = rule_base();
    let outs = [&rb.outputs.kp, &rb.outputs.ki, &rb.outputs.kd];
    let mut checked = 0;
    for (o, out) in outs.iter().enumerate() {
        let odd = |i: usize, j: usize| out.rules[i][j] == negate(&out.rules[6 - i][6 - j]);
        // Points inside the cell [i, i+1] x [j, j+1] of term centres fire only the four rules
        // at its corners; where all four are odd-symmetric, so is the output.
        for i in 0..6 {
            for j in 0..6 {
                if !(odd(i, j) && odd(i + 1, j) && odd(i, j + 1) && odd(i + 1, j + 1)) {
                    continue;
                }
                for (fe, fc) in [(0.3, 0.7), (0.5, 0.5), (0.9, 0.1)] {
                    let e = -6.0 + 2.0 * (i as f64 + fe);
                    let ec = -6.0 + 2.0 * (j as f64 + fc);
                    for d in [
                        Defuzz::Centroid,
                        Defuzz::WeightedAverage,
                        Defuzz::Sampled(101),
                    ] {
                        let a = eng.infer(e, ec, d)[o];
                        let b = eng.infer(-e, -ec, d)[o];
                        assert!(
                            (a + b).abs() < 1e-12,
                            "output {o} at ({e}, {ec}) {d:?}: {a} {b}"
                        );
                    }
                    checked += 1;
                }
            }
        }
    }
    eprintln!("odd symmetry checked at {checked} points");
    assert!(checked > 30);
}

#[test]
fn allocation_inverts_the_motor_law() {
    let model = Model::default();
    for (tb, w) in [
        (
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(10.0, -50.0, 120.0),
        ),
        (
            Vector3::new(-0.05, 0.4, -0.3),
            Vector3::new(-200.0, 0.0, 30.0),
        ),
    ] {
        let v = allocation::volts_for_body_torque(&model, &tb, &w);
        assert!(v.amax() < model.params.v_max, "case within the limit");
        let tau = motor::drive(&model.params, &v, &w).torque;
        let felt = -(model.a * tau);
        assert!((felt - tb).norm() < 1e-12, "{felt} vs {tb}");
    }
    // Beyond the limit the torque is scaled as a whole: same direction, within the supply.
    let tb = Vector3::new(40.0, -10.0, 5.0);
    let w = Vector3::new(30.0, -20.0, 10.0);
    let v = allocation::volts_for_body_torque(&model, &tb, &w);
    assert!(v.amax() <= model.params.v_max * (1.0 + 1e-12));
    assert!(
        (v.amax() - model.params.v_max).abs() < 1e-9,
        "uses the whole supply"
    );
    let felt = -(model.a * motor::drive(&model.params, &v, &w).torque);
    assert!((felt.normalize() - tb.normalize()).norm() < 1e-12);
    // And within the driver current limit when there is one.
    let limited = Model::new(Params {
        i_max: Some(5.0),
        ..Params::default()
    })
    .unwrap();
    let v = allocation::volts_for_body_torque(&limited, &tb, &w);
    let out = motor::drive(&limited.params, &v, &w);
    assert!(out.current.amax() <= 5.0 + 1e-9);
    let felt = -(limited.a * out.torque);
    assert!((felt.normalize() - tb.normalize()).norm() < 1e-9);
}

#[test]
fn lqr_design_stabilises_the_linearisation_and_solves_the_riccati_equation() {
    let model = Model::default();
    let (a, b) = lqr::linearisation(&model);
    // Upright is unstable in the open loop.
    let open = a.complex_eigenvalues();
    assert!(open.iter().any(|l| l.re > 1.0));
    let dt = 1e-3;
    let (ad, bd) = lqr::discretise(&a, &b, dt);
    let ctrl = Lqr::<f64>::new(&LqrSettings::default(), &model, Reference::default(), dt).unwrap();
    let k = ctrl.gain();
    let closed = (ad - bd * k).complex_eigenvalues();
    let radius = closed.iter().map(|l| l.norm()).fold(0.0, f64::max);
    eprintln!("LQR closed-loop spectral radius {radius:.6}");
    assert!(radius < 1.0);
    // The gain is optimal: perturbing it raises the cost from a given state.
    let cost = |k: &nalgebra::SMatrix<f64, 3, 8>| {
        let mut x = nalgebra::SVector::<f64, 8>::zeros();
        x[0] = 0.05;
        x[2] = -0.1;
        let s = LqrSettings::default();
        let mut j = 0.0;
        for _ in 0..20_000 {
            let u = -(k * x);
            let q: f64 = (0..3)
                .map(|i| s.q_angle[i] * x[i] * x[i] + s.q_rate[i] * x[3 + i] * x[3 + i])
                .sum::<f64>()
                + s.q_wheel * (x[6] * x[6] + x[7] * x[7]);
            j += q + s.r * u.norm_squared();
            x = ad * x + bd * u;
        }
        j
    };
    let j0 = cost(k);
    for scale in [0.9, 1.1] {
        assert!(cost(&(k * scale)) > j0);
    }
}

#[test]
fn every_controller_balances_the_paper_experiment_on_every_plant() {
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    )))
    .unwrap();
    for kind in ControllerKind::FEEDBACK {
        for plant in PlantKind::ALL {
            let mut rig = rig::build(
                &scene,
                &RigRequest {
                    plant: Some(plant),
                    controller: Some(scene.controller_spec(Some(kind))),
                    ..RigRequest::default()
                },
            )
            .unwrap();
            let mut traj = Trajectory::default();
            let out = sim::run(&mut rig, &mut [&mut traj]).unwrap();
            let tilt = frames::to_deg(out.final_state.tilt());
            eprintln!(
                "{} on {}: final tilt {tilt:.5} deg",
                kind.name(),
                plant.name()
            );
            assert_eq!(
                out.ending,
                sim::Ending::Completed,
                "{} on {}",
                kind.name(),
                plant.name()
            );
            assert!(
                tilt < 0.1,
                "{} on {}: final tilt {tilt} deg",
                kind.name(),
                plant.name()
            );
        }
    }
}

#[test]
fn control_updates_do_not_allocate() {
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    )))
    .unwrap();
    for kind in ControllerKind::FEEDBACK {
        let mut c: Box<dyn Controller> = scene
            .build_controller(&scene.controller_spec(Some(kind)))
            .unwrap();
        let mut s = *scene.initial();
        c.update(&s, 1e-3);
        let before = crate::alloc_count::allocations();
        for k in 0..1000 {
            s.t = k as f64 * 1e-3;
            s.omega.x = 0.01 * (k as f64).sin();
            c.update(&s, 1e-3);
        }
        let n = crate::alloc_count::allocations() - before;
        assert_eq!(n, 0, "{} allocated {n} times in 1000 updates", kind.name());
    }
}

/// The tabulated corrections steer the paper experiment like the exact centroid: the attitude
/// stays within a small fraction of the initial tilt of the exact-centroid run.
#[test]
fn a_tabulated_fuzzy_pid_follows_the_exact_centroid_closely() {
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    )))
    .unwrap();
    let run = |defuzz: Defuzz| {
        let mut spec = scene.controller_spec(Some(ControllerKind::FuzzyPid));
        let cubli::control::ControllerSpec::FuzzyPid(s) = &mut spec else {
            unreachable!("asked for the fuzzy PID")
        };
        s.defuzz = defuzz;
        let mut rig = rig::build(
            &scene,
            &RigRequest {
                plant: Some(PlantKind::Exact),
                controller: Some(spec),
                ..RigRequest::default()
            },
        )
        .unwrap();
        let mut traj = Trajectory::default();
        let out = sim::run(&mut rig, &mut [&mut traj]).unwrap();
        assert_eq!(out.ending, sim::Ending::Completed);
        traj.records.iter().map(|r| r.state).collect::<Vec<_>>()
    };
    let exact = run(Defuzz::Centroid);
    let initial_deg = frames::to_deg(exact[0].tilt());
    let mut last = f64::INFINITY;
    for cells in [4, 16] {
        let d = crate::common::max_attitude_difference_deg(&exact, &run(Defuzz::Table(cells)));
        eprintln!(
            "Table({cells}): {d:.3e} deg from the exact centroid (start {initial_deg:.2} deg)"
        );
        assert!(d < 1e-3 * initial_deg, "Table({cells}): {d} deg");
        assert!(d < last, "Table({cells}) no closer than the coarser table");
        last = d;
    }
}

/// Through a 10 A driver, on a 3 deg grid of initial tilts (gamma 10 deg), the backstepping law
/// brings back more starts than the LQR (36 and 32 of 81 when written), and on the paper's
/// unlimited drive it balances the paper experiment on every plant.
#[test]
fn the_nonlinear_law_catches_more_of_the_10a_region_than_the_lqr() {
    let dir = super::common::scratch("nonlinear-region");
    let root = env!("CARGO_MANIFEST_DIR");
    let sweep = super::common::write_scene(
        &dir,
        "region.ron",
        &format!(
            "(\n  scene: \"{root}/scenes/paper-balance-10a.ron\",\n  controllers: [Lqr, Nonlinear],\n  duration: Some(2.0),\n  axes: [\n    (path: \"initial.attitude_deg.0\", values: Range(from: -12.0, to: 12.0, count: 9)),\n    (path: \"initial.attitude_deg.1\", values: Range(from: -12.0, to: 12.0, count: 9)),\n  ],\n)"
        ),
    );
    let out = dir.join("out");
    let o = super::common::cubli(&["sweep", &sweep, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", super::common::text(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let caught = |name: &str| {
        summary["controllers"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["controller"] == name)
            .unwrap()["survived"]
            .as_u64()
            .unwrap()
    };
    let (lqr, nonlinear) = (caught("lqr"), caught("nonlinear"));
    eprintln!("10 A region, 81 starts: lqr {lqr}, nonlinear {nonlinear}");
    assert!(nonlinear > lqr, "nonlinear {nonlinear}, lqr {lqr}");
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    )))
    .unwrap();
    for plant in PlantKind::ALL {
        let mut rig = rig::build(
            &scene,
            &RigRequest {
                plant: Some(plant),
                controller: Some(scene.controller_spec(Some(ControllerKind::Nonlinear))),
                ..RigRequest::default()
            },
        )
        .unwrap();
        let out = sim::run(&mut rig, &mut []).unwrap();
        let tilt = frames::to_deg(out.final_state.tilt());
        assert_eq!(out.ending, sim::Ending::Completed, "{}", plant.name());
        assert!(
            tilt < 1.0,
            "nonlinear on {}: final tilt {tilt} deg",
            plant.name()
        );
    }
}
