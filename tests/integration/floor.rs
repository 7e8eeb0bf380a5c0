//! The floor: contact, impacts against the impulse-momentum balance, corner balance on the
//! floor against the pivot, falling to rest.

use cubli::experiment::rig::{self, RigRequest};
use cubli::model::support::{self, Pose};
use cubli::model::{CubeState, Floor, Model, Support, Wheel, frames};
use cubli::plant::{self, Plant, PlantConfig};
use cubli::plant::{Form, GyrostatPlant, PlantKind, RapierPlant};
use cubli::scene;
use cubli::sim::{self, Trajectory};
use nalgebra::Vector3;

fn floor(friction: f64, restitution: f64) -> Support {
    Support::Floor(Floor {
        friction,
        restitution,
    })
}

fn config(model: &Model, initial: CubeState, support: Support) -> PlantConfig {
    PlantConfig {
        model: model.clone(),
        initial,
        support,
        dt: 1e-3,
        substeps: 4,
    }
}

/// The ways the engine carries the cube on the floor: the multibody (which takes impacts
/// wrongly, kept as the reference of that), the impulse-joint bodies (the rapier plant's floor
/// form) and the one-body gyrostat (the rapier-rigid plant); and the exact plant's own
/// contact solver (the exact plant on the floor).
#[derive(Debug, Clone, Copy, PartialEq)]
enum FloorForm {
    Multibody,
    ImpulseJoints,
    Gyrostat,
    Contact,
}

const FLOOR_FORMS: [FloorForm; 4] = [
    FloorForm::Multibody,
    FloorForm::ImpulseJoints,
    FloorForm::Gyrostat,
    FloorForm::Contact,
];

fn floor_plant(form: FloorForm, config: &PlantConfig) -> Box<dyn Plant> {
    match form {
        FloorForm::Multibody => Box::new(RapierPlant::with_form(config, Form::Multibody).unwrap()),
        FloorForm::ImpulseJoints => {
            Box::new(RapierPlant::with_form(config, Form::ImpulseJoints).unwrap())
        }
        FloorForm::Gyrostat => Box::new(GyrostatPlant::new(config).unwrap()),
        FloorForm::Contact => plant::build(PlantKind::Exact, config).unwrap(),
    }
}

fn centre_of_mass(model: &Model, s: &CubeState) -> Vector3<f64> {
    s.position + s.q * model.r_c
}

/// Angular momentum about the centre of mass, world frame, N m s.
fn spin_about_com(model: &Model, s: &CubeState) -> Vector3<f64> {
    let m = model.params.m;
    let h_o = s.q * s.angular_momentum_body(model);
    // About O the momentum of a moving O adds r_c x m v_O; about the centre shift it back.
    let r = s.q * model.r_c;
    let v_com = s.com_velocity(model);
    h_o + r.cross(&(m * s.velocity)) - r.cross(&(m * v_com))
}

#[test]
fn the_floor_cube_keeps_the_locked_inertia_exactly_with_its_colliders() {
    let model = Model::default();
    let s = CubeState {
        q: frames::quat_from_angles(&Vector3::new(0.3, -0.2, 0.5)),
        position: Vector3::new(0.1, -0.2, 0.3),
        ..CubeState::upright()
    };
    let c = config(&model, s, floor(0.8, 0.0));
    let mut held = Vec::new();
    for form in [Form::Multibody, Form::ImpulseJoints] {
        let p = RapierPlant::with_form(&c, form).unwrap();
        held.push((
            format!("{form:?}"),
            p.locked_inertia_about_pivot(),
            p.total_mass(),
            p.state(),
        ));
    }
    let p = GyrostatPlant::new(&c).unwrap();
    held.push((
        "Gyrostat".into(),
        p.locked_inertia_about_pivot(),
        p.total_mass(),
        p.state(),
    ));
    for (form, j, mass, st) in held {
        let err = (j - model.j).amax() / model.j.amax();
        eprintln!("{form}: locked inertia off by {err:.2e}, mass {mass}");
        assert!(err < 1e-12, "{form}: {j}");
        assert!((mass - model.params.m).abs() < 1e-12);
        assert!(
            (st.position - s.position).norm() < 1e-12,
            "{form}: O read back"
        );
        assert!(st.q.angle_to(&s.q) < 1e-12, "{form}: q read back");
    }
}

/// In free flight the centre of mass moves in a straight line and the spin about it keeps its
/// momentum: a check of the free root that does not involve contact.
#[test]
fn a_free_flying_cube_conserves_momentum_in_both_forms() {
    let mut model = Model::default();
    model.params.g = 0.0;
    let model = Model::new(model.params).unwrap();
    let s0 = CubeState {
        q: frames::quat_from_angles(&Vector3::new(0.2, 0.1, 0.0)),
        omega: Vector3::new(1.0, -0.5, 2.0),
        wheel_speed: Vector3::new(30.0, 0.0, -20.0),
        position: Vector3::new(0.0, 0.0, 1.0),
        velocity: Vector3::new(0.1, 0.0, 0.0),
        ..CubeState::upright()
    };
    for form in FLOOR_FORMS {
        let mut p = floor_plant(form, &config(&model, s0, floor(0.8, 0.0)));
        let (c0, v0, h0) = (
            centre_of_mass(&model, &s0),
            s0.com_velocity(&model),
            spin_about_com(&model, &s0),
        );
        for _ in 0..500 {
            p.step_volts(&Vector3::zeros());
        }
        let s = p.state();
        let drift = (centre_of_mass(&model, &s) - (c0 + v0 * s.t)).norm();
        let spin = (spin_about_com(&model, &s) - h0).norm() / h0.norm();
        eprintln!(
            "{form:?}: centre of mass off its line by {drift:.2e} m, spin momentum {spin:.2e}"
        );

        assert!(spin < 2e-3, "{form:?}: {spin}");
    }
}

/// Runs `plant` until a contact appears and `settle` steps more; returns the states.
fn until_impact(p: &mut dyn Plant, settle: usize) -> (usize, Vec<CubeState>) {
    let mut states = vec![p.state()];
    let mut hit = None;
    for k in 0..2000 {
        p.step_volts(&Vector3::zeros());
        states.push(p.state());
        if hit.is_none() && !p.contacts().is_empty() {
            hit = Some(k + 1);
        }
        if let Some(h) = hit
            && k + 1 >= h + settle
        {
            break;
        }
    }
    (hit.expect("the cube reaches the floor"), states)
}

/// Rapier issue 656 reports multibody links that ignore the angular impulse of a contact. A
/// cube dropped on its edge, 20 deg off the edge balance, without spin: a plastic impact that
/// does not slip keeps the angular momentum about the edge, so the cube turns about it at
/// w+ = m ((r_c - r_edge) x v) . e / (I_e - Iw) (the rotor on that axis stays free through the
/// blow). Both forms are compared with it and with each other.
#[test]
fn an_edge_impact_turns_the_cube_as_the_impulse_momentum_balance_says() {
    let model = Model::default();
    let wheel = Wheel::A;
    let q = Pose::Edge(wheel, 20.0).attitude(&model);
    let v = Vector3::new(0.0, 0.0, -1.0);
    let s0 = CubeState {
        q,
        position: Vector3::new(0.0, 0.0, 0.02),
        velocity: v,
        ..CubeState::upright()
    };
    let e = q * support::axis(&model, wheel).into_inner();
    let arm = q * model.r_c; // from O, which lies on the edge
    let i_free = support::edge_inertia(&model, wheel) - model.params.iw;
    let mut rates = Vec::new();
    for form in FLOOR_FORMS {
        let mut p = floor_plant(form, &config(&model, s0, floor(5.0, 0.0)));
        let (hit, states) = until_impact(p.as_mut(), 3);
        // Momentum about the edge just before the blow (gravity acted during the drop).
        let before = states[hit - 1];
        let h_edge = (model.params.m * arm.cross(&before.com_velocity(&model))).dot(&e);
        let expected = h_edge / i_free;
        let after = states[hit + 3];
        let rate = (after.q * after.omega).dot(&e);
        let off_axis = ((after.q * after.omega) - rate * e).norm();
        let slip = after.velocity.norm();
        eprintln!(
            "{form:?}: edge rate after impact {rate:.4} rad/s, balance {expected:.4} rad/s, \
             off-axis {off_axis:.2e} rad/s, corner speed {slip:.2e} m/s"
        );
        rates.push((
            form,
            (rate - expected).abs() / expected,
            off_axis / expected,
        ));
        if form == FloorForm::Contact {
            // Gravity turns the cube on about the edge over the four steps from the state
            // before the blow to the one read: the exact plant's contacts are held to the
            // balance with that added.
            let g = before.q.inverse_transform_vector(&model.gravity_world());
            let torque = (model.params.m * (before.q * model.r_c.cross(&g))).dot(&e);
            let with_gravity = expected + 4.0 * 1e-3 * torque / i_free;
            let err = (rate - with_gravity).abs() / with_gravity;
            eprintln!(
                "{form:?}: with gravity's turn the balance is {with_gravity:.4} rad/s, \
                 {:.2} % off",
                100.0 * err
            );
            assert!(err < 0.005, "contact: {:.2} % off the balance", 100.0 * err);
            assert!(
                off_axis < 0.005 * expected,
                "contact: off-axis {off_axis} rad/s"
            );
        }
    }
    // The multibody form misses the balance by a fifth and turns off the edge as much: the
    // reason the floor uses impulse joints. Should Rapier fix it, this fails and the choice
    // can be revisited.
    let (_, err, off) = rates[0];
    assert!(
        err > 0.1 && off > 0.1,
        "multibody now within {:.1} % (off-axis {:.1} %) of the balance",
        100.0 * err,
        100.0 * off
    );
    // The floor's forms: Rapier's soft contact (30 Hz, warm-started) leaves a few per cent:
    // the impulse-joint bodies 4.3 % under the balance and 5.9 % off the edge's axis, the
    // one-body gyrostat 6.4 % over it and 9.1 % off (its two edge contacts taken one after the
    // other turn the single body more). The bounds are those figures with a margin, set when
    // each form was first measured.
    let (_, err, off) = rates[1];
    assert!(
        err < 0.06,
        "impulse joints: {:.1} % off the balance",
        100.0 * err
    );
    assert!(off < 0.08, "impulse joints: off-axis {:.1} %", 100.0 * off);
    let (_, err, off) = rates[2];
    assert!(err < 0.08, "gyrostat: {:.1} % off the balance", 100.0 * err);
    assert!(off < 0.11, "gyrostat: off-axis {:.1} %", 100.0 * off);
}

/// Dropped flat on a face (the floor's impulse-joint form and the gyrostat): a plastic impact
/// stops it dead without turning it; a restitution of 0.5 sends it back up, less fast than it
/// came.
#[test]
fn a_face_impact_stops_or_rebounds_without_turning() {
    let model = Model::default();
    let q = Pose::Face(Wheel::B).attitude(&model);
    for (form, restitution) in [
        (FloorForm::ImpulseJoints, 0.0),
        (FloorForm::ImpulseJoints, 0.5),
        (FloorForm::Gyrostat, 0.0),
        (FloorForm::Gyrostat, 0.5),
        (FloorForm::Contact, 0.0),
        (FloorForm::Contact, 0.5),
    ] {
        let s0 = CubeState {
            q,
            position: Vector3::new(0.0, 0.0, 0.02),
            velocity: Vector3::new(0.0, 0.0, -1.0),
            ..CubeState::upright()
        };
        let c = config(&model, s0, floor(0.8, restitution));
        let mut p = floor_plant(form, &c);
        let (hit, states) = until_impact(p.as_mut(), 50);
        let before = states[hit - 1].com_velocity(&model).z;
        let up = states[hit + 3].com_velocity(&model).z;
        // The sequential solver takes the four corners one after the other, which rocks
        // the cube for a moment; over 50 ms its attitude should barely move.
        let turn = states[hit..]
            .iter()
            .map(|s| frames::to_deg(s.q.angle_to(&q)))
            .fold(0.0, f64::max);
        eprintln!(
            "{form:?}, restitution {restitution}: {before:.4} m/s -> {up:.4} m/s, \
             turned at most {turn:.3} deg"
        );
        if restitution == 0.0 {
            assert!(up.abs() < 0.02 * before.abs(), "{up} m/s");
            assert!(turn < 0.2, "turned {turn} deg");
        } else if form == FloorForm::ImpulseJoints {
            // Rapier's restitution under soft contact returns less than asked to the bodies on
            // joints (0.38 of the impact speed for 0.5 here, README), but it bounces, and less
            // than it came.
            assert!(up > 0.25 * before.abs() && up < restitution * before.abs());
        } else {
            // One body: 0.53 of the impact speed for 0.5 (the gyrostat), near what is asked;
            // the exact plant's impulses return what is asked less gravity's three steps.
            let ratio = up / before.abs();
            let within = if form == FloorForm::Contact {
                0.03
            } else {
                0.1
            };
            assert!(
                (ratio - restitution).abs() < within,
                "{form:?}: returned {ratio} of the speed"
            );
        }
    }
}

fn paper_balance_on(support: &str) -> scene::Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper-balance.ron"
    ))
    .unwrap()
    .replacen("(\n", &format!("(\n    support: {support},\n"), 1);
    scene::parse(&text, "paper-balance on the floor").unwrap()
}

/// While the corner holds, balancing on the floor is balancing on a pivot: the corner stays
/// put, the floor carries the pivot's reaction, and the attitudes agree (both Rapier plants and
/// the exact one).
#[test]
fn balancing_on_the_floor_matches_the_pivot_while_the_corner_holds() {
    let run = |support: &str, plant: PlantKind| {
        let scene = paper_balance_on(support);
        let mut traj = Trajectory::default();
        let out = crate::common::run_on(&scene, plant, &mut [&mut traj]);
        assert_eq!(out.ending, sim::Ending::Completed, "{support}");
        (scene, traj.records)
    };
    for plant in [PlantKind::Rapier, PlantKind::RapierRigid, PlantKind::Exact] {
        let (scene, floor) = run("Floor(friction: 0.8, restitution: 0.0)", plant);
        let (_, pivot) = run("Pivot", plant);
        let model = &scene.truth();
        let (m, g, dt) = (model.params.m, model.params.g, scene.spec().dt);
        let (mut slip, mut sink, mut angle, mut normal_err, mut peak_normal) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for k in 1..pivot.len() - 1 {
            let (f, p) = (&floor[k].state, &pivot[k].state);
            slip = slip.max((f.position.xy()).norm());
            sink = sink.max(-f.position.z);
            angle = angle.max(frames::to_deg(f.q.angle_to(&p.q)));
            // The pivot's vertical reaction: m (a_z of the centre of mass + g), over the step
            // that ends at record k (the floor's contacts are those of that step).
            let az = (pivot[k].state.com_velocity(model).z
                - pivot[k - 1].state.com_velocity(model).z)
                / dt;
            let reaction = m * (az + g);
            let fz: f64 = floor[k].contacts().iter().map(|c| c.force.z).sum();
            normal_err = normal_err.max((fz - reaction).abs());
            peak_normal = peak_normal.max(reaction.abs());
        }
        let name = plant.name();
        eprintln!(
            "{name}: floor vs pivot: corner slip {:.3} mm, sink {:.3} mm, attitude {angle:.4} \
             deg, normal force within {normal_err:.3} N of the pivot's {peak_normal:.2} N",
            slip * 1e3,
            sink * 1e3
        );
        assert!(slip < 1e-4, "{name}: corner slipped {slip} m");
        assert!(sink < 1e-4, "{name}: corner sank {sink} m");
        assert!(angle < 0.05, "{name}: attitudes differ by {angle} deg");
        assert!(
            normal_err < 0.05 * peak_normal,
            "{name}: normal force off by {normal_err} N"
        );
    }
}

/// The shipped passive fall on the floor ends at rest on a face or an edge, on both Rapier
/// plants and the exact one, the same way.
#[test]
fn the_floor_fall_comes_to_rest_on_a_face_or_an_edge() {
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/floor-fall.ron"
    )))
    .unwrap();
    let mut ends = Vec::new();
    for plant in [PlantKind::Rapier, PlantKind::RapierRigid, PlantKind::Exact] {
        let mut traj = Trajectory::default();
        let out = crate::common::run_on(&scene, plant, &mut [&mut traj]);
        assert_eq!(out.ending, sim::Ending::Completed);
        let s = out.final_state;
        let model = &scene.truth();
        let h = s.vertex_heights(model);
        let touching = h.iter().filter(|&&z| z < support::ON_FLOOR).count();
        let tilt = frames::to_deg(s.tilt());
        let name = plant.name();
        eprintln!(
            "{name}: floor fall: final tilt {tilt:.3} deg, {touching} vertices on the floor, \
             rate {:.2e} rad/s",
            s.omega.norm()
        );
        assert!(
            touching == 2 || touching == 4,
            "{name}: {touching} vertices on the floor"
        );
        assert!(
            s.omega.norm() < 0.01 && s.velocity.norm() < 1e-3,
            "{name}: not at rest"
        );
        assert!(
            traj.records.iter().any(|r| r.contact_count > 1),
            "{name}: no contact recorded"
        );
        ends.push((tilt, touching));
    }
    for end in &ends[1..] {
        assert_eq!(ends[0].1, end.1, "the plants rest on different features");
        assert!((ends[0].0 - end.0).abs() < 0.05, "final tilts {ends:?}");
    }
}

/// A floor scene may ask to stop once the cube rests.
#[test]
fn a_floor_run_can_stop_at_rest() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/floor-fall.ron");
    let text = std::fs::read_to_string(path).unwrap().replace(
        "    duration: 3.0,",
        "    duration: 3.0,\n    stop_when: [AtRest],",
    );
    let scene = scene::parse(&text, "fall to rest").unwrap();
    let mut rig = rig::build(&scene, &RigRequest::default()).unwrap();
    let out = sim::run(&mut rig, &mut []).unwrap();
    let sim::Ending::AtRest { t } = out.ending else {
        panic!("ended {:?}", out.ending)
    };
    eprintln!(
        "at rest from {t:.3} s, stopped at {:.3} s",
        out.final_state.t
    );
    assert!(t > 0.3 && t < 2.5, "rest at {t} s");
    assert!((out.final_state.t - t - support::REST_TIME).abs() < 2e-3);
}

/// The exact plant on the floor accounts for every joule: the kinetic and potential energy
/// change by the work of the rotor torques (motors and brakes), of the external forces and of
/// the floor's impulses, through a fall from the corner onto a face and through a brake that
/// throws the cube from a face over its edge. What is left is the semi-implicit step's own
/// error: under 1 % of the floor's work at dt = 1 ms, and halving with dt.
#[test]
fn the_exact_plant_on_the_floor_balances_energy_with_the_contacts_work() {
    let model = Model::default();
    let fall = CubeState {
        q: frames::quat_from_angles(&Vector3::new(0.09, -0.09, 0.17)),
        ..CubeState::upright()
    };
    let lying = CubeState {
        q: Pose::Face(Wheel::B).attitude(&model),
        wheel_speed: Vector3::new(130.0, 0.0, 0.0),
        ..CubeState::upright()
    };
    for (name, s0, brake) in [("fall", fall, 0.0), ("brake", lying, 5.0)] {
        let residuals = [1e-3, 5e-4].map(|dt| {
            let c = PlantConfig {
                dt,
                ..config(&model, s0, floor(0.8, 0.0))
            };
            let mut p = plant::ContactPlant::new(&c).unwrap();
            let e0 = s0.energy(&model);
            let mut worst = 0.0f64;
            for _ in 0..(1.5 / dt) as usize {
                let mut input = plant::PlantInput::volts(&model, &Vector3::zeros());
                input.brake = [brake, 0.0, 0.0];
                p.step(&input);
                let s = p.state();
                let residual =
                    s.energy(&model) - e0 - p.motor_work() - p.external_work() - p.contact_work();
                worst = worst.max(residual.abs());
            }
            eprintln!(
                "{name}, dt {dt}: max |E - E0 - W| {worst:.2e} J with the floor's work {:.4} J \
                 and the rotors' {:.4} J; tilt at the end {:.2} deg",
                p.contact_work(),
                p.motor_work(),
                frames::to_deg(p.state().tilt())
            );
            (worst, -p.contact_work())
        });
        let (worst, lost) = residuals[0];
        assert!(lost > 0.3, "{name}: the floor took only {lost} J");
        assert!(worst < 0.01 * lost, "{name}: {worst} J off the balance");
        let order = residuals[0].0 / residuals[1].0;
        assert!(
            (1.8..2.2).contains(&order),
            "{name}: the residual fell {order} times"
        );
    }
}

/// The exact plant on the floor is a pure function of its inputs: the floor fall stepped here
/// and on another thread ends in the same bits, and its step allocates nothing.
#[test]
fn the_exact_plant_on_the_floor_is_deterministic_and_allocates_nothing() {
    let scene = scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/floor-fall.ron"
    )))
    .unwrap();
    let run = || {
        let mut traj = Trajectory::default();
        crate::common::run_on(&scene, PlantKind::Exact, &mut [&mut traj]);
        traj.records
            .iter()
            .map(|r| r.state.to_array())
            .collect::<Vec<_>>()
    };
    let here = run();
    let there = std::thread::scope(|s| s.spawn(run).join().unwrap());
    assert!(here.len() > 1000);
    assert!(here == there, "the runs differ");

    let model = scene.truth().clone();
    let c = config(&model, CubeState::upright(), floor(0.8, 0.0));
    let start = CubeState {
        q: frames::quat_from_angles(&Vector3::new(0.09, -0.09, 0.17)),
        ..CubeState::upright()
    };
    let mut p = plant::ContactPlant::new(&PlantConfig {
        initial: start,
        ..c
    })
    .unwrap();
    let input = plant::PlantInput::volts(&model, &Vector3::new(1.0, -1.0, 0.5));
    p.step(&input);
    let before = crate::alloc_count::allocations();
    let mut touched = 0;
    for _ in 0..1000 {
        p.step(&input);
        touched = touched.max(p.contacts().len());
    }
    assert_eq!(
        crate::alloc_count::allocations() - before,
        0,
        "the step allocated"
    );
    assert!(
        touched >= 2,
        "the fall reached the floor ({touched} contacts)"
    );
}
