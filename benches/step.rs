//! Cost of one control update and of one physics step.
//!
//! `cargo bench --bench step` (the release profile; criterion reports per-call times).

use cubli_control::Law as _;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use cubli::control::Precision::F64;
use cubli::control::{ControllerKind, ControllerSpec};
use cubli::control::{Defuzz, FuzzyEngine};
use cubli::model::frames;
use cubli::plant::{self, PlantKind};
use cubli::scene;
use nalgebra::Vector3;

fn scene() -> scene::Scene {
    scene::load_or_default(None).expect("the embedded scene is valid")
}

fn control(c: &mut Criterion) {
    let scene = scene();
    let mut state = *scene.initial();
    for kind in ControllerKind::FEEDBACK {
        let mut ctrl = scene
            .build_controller(&scene.controller_spec(Some(kind)))
            .expect("the scene's controllers build");
        let mut k = 0u64;
        c.bench_function(&format!("{} update (3 axes)", kind.name()), |b| {
            b.iter(|| {
                k += 1;
                state.t = k as f64 * 1e-3;
                state.q = frames::quat_from_angles(&Vector3::new(
                    0.05 * (k as f64 * 0.01).sin(),
                    -0.04,
                    0.1,
                ));
                black_box(ctrl.update(black_box(&state), 1e-3))
            })
        });
    }
    let mut spec = scene.controller_spec(Some(ControllerKind::FuzzyPid));
    if let ControllerSpec::FuzzyPid(s) = &mut spec {
        s.defuzz = Defuzz::Table(16);
    }
    let mut ctrl = scene.build_controller(&spec).expect("the table builds");
    let mut k = 0u64;
    c.bench_function("fuzzy-pid update (3 axes), Table(16)", |b| {
        b.iter(|| {
            k += 1;
            state.t = k as f64 * 1e-3;
            state.q =
                frames::quat_from_angles(&Vector3::new(0.05 * (k as f64 * 0.01).sin(), -0.04, 0.1));
            black_box(ctrl.update(black_box(&state), 1e-3))
        })
    });
    let engine = FuzzyEngine::paper();
    for (name, d) in [
        ("centroid", Defuzz::Centroid),
        ("sampled(101)", Defuzz::Sampled(101)),
        ("weighted-average", Defuzz::WeightedAverage),
    ] {
        let mut x = 0.0f64;
        c.bench_function(&format!("fuzzy inference, 3 outputs, {name}"), |b| {
            b.iter(|| {
                x = (x + 0.37) % 12.0;
                black_box(engine.infer(black_box(x - 6.0), black_box(2.5 - x / 3.0), d))
            })
        });
    }
}

fn physics(c: &mut Criterion) {
    let scene = scene();
    for kind in PlantKind::ALL {
        let mut p = plant::build(kind, &scene.plant_config()).expect("the plants build");
        let v = Vector3::new(0.5, -0.5, 0.2);
        c.bench_function(&format!("{} plant step (dt 1 ms)", kind.name()), |b| {
            b.iter(|| black_box(p.step_volts(black_box(&v))))
        });
    }
}

/// Both Rapier plants on their other supports: a hinge along an edge, and the floor (contact).
fn supports(c: &mut Criterion) {
    for (name, file) in [
        ("edge hinge", "scenes/edge-balance.ron"),
        ("floor", "scenes/floor-fall.ron"),
    ] {
        let scene = scene::load(std::path::Path::new(file)).expect("the shipped scene loads");
        let mut config = scene.plant_config();
        if name == "edge hinge" {
            config.support = cubli::model::Support::Edge(cubli::model::Wheel::A);
        }
        for kind in [PlantKind::Rapier, PlantKind::RapierRigid] {
            let mut p = plant::build(kind, &config).expect("the plant builds");
            let v = Vector3::new(0.5, -0.5, 0.2);
            let title = format!("{} plant step on the {name} (dt 1 ms)", kind.name());
            c.bench_function(&title, |b| {
                b.iter(|| black_box(p.step_volts(black_box(&v))))
            });
        }
    }
}

/// The sensing chain (IMUs, encoders, estimator) for one step, as the shipped scenes set it up.
fn sensing(c: &mut Criterion) {
    use cubli::sim::Sensor;
    for name in ["complementary", "mahony", "multi-accel"] {
        let path = format!("scenes/sensing-{name}.ron");
        let scene = scene::load(std::path::Path::new(&path)).expect("the shipped scene loads");
        let spec = scene.spec().sensors.clone().expect("a sensing scene");
        let mut chain =
            cubli::sensing::Sensing::new(&spec, scene.model(), 1e-3, 1, scene.initial(), F64);
        let mut state = *scene.initial();
        let mut k = 0u64;
        let mut perfect = spec.clone();
        for imu in &mut perfect.imus {
            imu.part = None;
        }
        let mut bare =
            cubli::sensing::Sensing::new(&perfect, scene.model(), 1e-3, 1, scene.initial(), F64);
        let mut s2 = *scene.initial();
        c.bench_function(&format!("sensing step, {name}, perfect IMUs"), |b| {
            b.iter(|| {
                s2.wheel_angle.x += 0.05;
                black_box(bare.measure(black_box(&s2)))
            })
        });
        c.bench_function(&format!("sensing step, {name}"), |b| {
            b.iter(|| {
                k += 1;
                state.t = k as f64 * 1e-3;
                state.omega.x = 0.1 * (k as f64 * 0.01).sin();
                state.wheel_angle.x += 0.05;
                black_box(chain.measure(black_box(&state)))
            })
        });
    }
}

/// The control crate's updates on their own, in f32 and in f64: what a firmware pays.
fn crate_updates(c: &mut Criterion) {
    crate_updates_in::<f32>(c, "f32");
    crate_updates_in::<f64>(c, "f64");
}

fn crate_updates_in<T: cubli_control::Real>(c: &mut Criterion, name: &str) {
    use cubli_control::allocation::{Drive, volts_for_body_torque};
    use cubli_control::fuzzy::{Defuzz as D, Inference, paper};
    use cubli_control::fuzzy_pid::{FuzzyPid, FuzzyPidGains};
    use cubli_control::pid::{Pid, PidGains};
    use cubli_control::{Measured, lqr::Lqr};
    let t = |x: f64| T::of(x);
    let base = PidGains {
        kp: [t(16.0); 3],
        ki: [t(2.0); 3],
        kd: [t(1.3); 3],
        tf: t(0.002),
        i_limit: t(0.5),
    };
    let gains = FuzzyPidGains {
        base,
        ke: [t(69.0); 3],
        kec: [t(6.0); 3],
        ku_p: [t(1.0); 3],
        ku_i: [t(5.0); 3],
        ku_d: [t(0.1); 3],
    };
    let inference = Inference {
        engine: paper::<T>(),
        defuzz: D::Centroid,
    };
    let mut fuzzy = FuzzyPid::new(gains, inference);
    let mut pid = Pid::new(base);
    let mut lqr = Lqr::new(
        nalgebra::SMatrix::from_element(t(0.1)),
        nalgebra::Matrix3::identity(),
    );
    let drive = Drive {
        a: nalgebra::Matrix3::identity(),
        rm: t(1.9),
        kt: t(0.0335),
        kb: t(0.0335),
        v_max: t(12.0),
        i_max: None,
    };
    let zero = Vector3::zeros();
    let mut k = 0u32;
    let mut measured = move || {
        k = k.wrapping_add(1);
        let a = t(0.05 * (f64::from(k) * 0.01).sin());
        Measured {
            angles: Vector3::new(a, t(-0.04), t(0.1)),
            omega: Vector3::new(t(0.2), a, t(0.0)),
            wheel_speed: Vector3::new(t(10.0), t(-5.0), a),
            dt: t(1e-3),
        }
    };
    c.bench_function(&format!("control crate: fuzzy-pid update, {name}"), |b| {
        b.iter(|| black_box(fuzzy.update(black_box(&measured()), &zero)))
    });
    c.bench_function(&format!("control crate: pid update, {name}"), |b| {
        b.iter(|| black_box(pid.update(black_box(&measured()), &zero)))
    });
    c.bench_function(&format!("control crate: lqr update, {name}"), |b| {
        b.iter(|| black_box(lqr.update(black_box(&measured()), &zero)))
    });
    let mut estimator = cubli_control::estimator::Estimator::new(
        t(2.0),
        t(0.1),
        nalgebra::UnitQuaternion::identity(),
    );
    let up = Vector3::new(t(0.1), t(-0.2), t(9.8));
    c.bench_function(&format!("control crate: estimator update, {name}"), |b| {
        b.iter(|| {
            let m = measured();
            black_box(estimator.update(black_box(&m.omega), Some(&up), m.dt))
        })
    });
    let mut window = cubli_control::encoder::WindowSpeed::new(5, t(0.003), t(1e-3)).unwrap();
    let mut ticks = 0i64;
    c.bench_function(
        &format!("control crate: encoder window speed, {name}"),
        |b| {
            b.iter(|| {
                ticks += 3;
                black_box(window.update(black_box([ticks, -ticks, 2 * ticks])))
            })
        },
    );
    let mut edge = cubli_control::edge::EdgeBalance::new(
        cubli_control::edge::Law::<T, Inference<T>>::Pid(base),
    );
    c.bench_function(&format!("control crate: edge pid update, {name}"), |b| {
        b.iter(|| {
            let m = measured();
            let e = cubli_control::edge::EdgeMeasured {
                theta: m.angles.x,
                rate: m.omega.x,
                wheel_speed: m.wheel_speed.x,
                dt: m.dt,
            };
            black_box(edge.update(black_box(&e)))
        })
    });
    let gains = cubli_control::recovery::RecoveryGains {
        lambda: t(7.5),
        // Below the measured divergence: the law is in force at every update.
        engage: t(0.01),
        release: t(0.005),
        band: t(0.1),
        yaw_budget: t(1.0),
        capture: t(0.02),
    };
    let mut recovery = cubli_control::recovery::Recovery::new(gains, drive);
    c.bench_function(
        &format!("control crate: recovery update (in force), {name}"),
        |b| b.iter(|| black_box(recovery.update(black_box(&measured())))),
    );
    c.bench_function(&format!("control crate: allocation, {name}"), |b| {
        b.iter(|| {
            let m = measured();
            black_box(volts_for_body_torque(
                &drive,
                black_box(&m.angles),
                &m.wheel_speed,
                None,
            ))
        })
    });
}

criterion_group! {
    name = benches;
    // Criterion's own plots need system fonts, which a fresh machine lacks.
    config = Criterion::default().without_plots();
    targets = control, physics, supports, sensing, crate_updates
}
criterion_main!(benches);
