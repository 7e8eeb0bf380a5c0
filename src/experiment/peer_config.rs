//! A scene's controller as a configuration frame: the same numbers, rounded to f32 the same
//! way, that the simulator's `precision: F32` runs with, so a board computes what it computes.

use cubli_control::Real;
use cubli_control::allocation::Saturation;
use cubli_control::counts::MAX_IMUS;
use cubli_control::fuzzy::{self, Engine, Shape, Variable};
use cubli_protocol::message::{self, Config, Drive, Input, Law, Rules, Sensors};

use crate::control::{ControllerSpec, Defuzz, Lqr, allocation};
use crate::model::Balance;
use crate::scene::Scene;
use crate::sensing::FrontEnd;

/// What the host sends the peer each step.
#[derive(Debug, Clone, PartialEq)]
pub enum Reads {
    /// The measured state (the peer does not estimate).
    State,
    /// The fused IMU reading and the wheel speeds (the peer estimates).
    Imu,
    /// The sensors' counts (the peer runs their front end, then estimates).
    Counts(FrontEnd),
}

/// The configuration of `spec` on `scene`, the peer reading what `reads` says. `Err` names
/// what the protocol cannot carry.
pub fn of_scene(scene: &Scene, spec: &ControllerSpec, reads: &Reads) -> Result<Config, String> {
    if !matches!(scene.balance(), Balance::Corner) {
        return Err("a controller outside the simulator balances on the corner only (this scene balances on an edge)".into());
    }
    let s = &scene.spec;
    let dt = s.dt * s.control_every.max(1) as f64;
    let law = law(scene, spec, dt)?;
    let d = allocation::drive(&scene.model).cast::<f32>();
    let q = scene.initial.q.cast::<f32>();
    let q0 = [q.w, q.i, q.j, q.k];
    let (kp, ki) = match &s.sensors {
        Some(sensing) => {
            let (kp, ki) = sensing.estimator.gains();
            (kp as f32, ki as f32)
        }
        None => (0.0, 0.0),
    };
    let input = match reads {
        Reads::State => Input::Measured,
        Reads::Imu => Input::Estimated { kp, ki, q0 },
        Reads::Counts(front) => Input::Counted {
            kp,
            ki,
            q0,
            sensors: sensors(front)?,
        },
    };
    let recovery = s.recovery.map(|r| r.gains::<f32>(&scene.model));
    Ok(Config {
        drive: Drive {
            a: columns(&d.a),
            rm: d.rm,
            kt: d.kt,
            kb: d.kb,
            v_max: d.v_max,
            i_max: d.i_max.unwrap_or(f32::INFINITY),
            failed_wheel: s.failed_wheel.map(|w| w.index() as u8),
            saturation: if s.saturation.is_scale() {
                Saturation::Scale
            } else {
                Saturation::TiltFirst
            },
        },
        telemetry: true,
        dt: s.dt as f32,
        control_dt: f32::of(dt),
        input,
        law,
        recovery,
    })
}

/// The law of `spec` on `scene` at the control period `dt` (s), its numbers in f32.
fn law(scene: &Scene, spec: &ControllerSpec, dt: f64) -> Result<Law, String> {
    let s = &scene.spec;
    Ok(match spec {
        ControllerSpec::Pid(p) => Law::Pid(p.cast()),
        ControllerSpec::FuzzyPid(f) => {
            let gains = f.gains().cast::<f32>();
            let defuzz = match f.defuzz {
                Defuzz::Centroid => fuzzy::Defuzz::Centroid,
                Defuzz::Sampled(n) if u16::try_from(n).is_ok() => fuzzy::Defuzz::Sampled(n),
                Defuzz::Sampled(_) => {
                    return Err("a sampled centroid of more than 65535 points on a board".into());
                }
                Defuzz::WeightedAverage => fuzzy::Defuzz::WeightedAverage,
                Defuzz::Table(_) => {
                    return Err(
                        "defuzz: Table is computed by the simulator; use Centroid on a board"
                            .into(),
                    );
                }
            };
            Law::FuzzyPid {
                gains,
                defuzz,
                rules: rules(&scene.engine(&f.rules).engine().cast::<f32>()),
            }
        }
        // A turn is the LQR on the board, the host streaming the turn's reference.
        ControllerSpec::Lqr(l)
        | ControllerSpec::Turn(crate::control::TurnSettings { law: l, .. }) => {
            let lqr =
                Lqr::<f64>::new(l, &scene.model, s.reference, dt).map_err(|e| e.to_string())?;
            let k = lqr.gain().map(f32::of);
            let mut rows = [0.0f32; 24];
            for (i, x) in rows.iter_mut().enumerate() {
                *x = k[(i / 8, i % 8)];
            }
            Law::Lqr {
                k: rows,
                a: columns(&scene.model.a.map(f32::of)),
            }
        }
        ControllerSpec::Nonlinear(n) => {
            let g = n.gains(&scene.model);
            let p = &scene.model.params;
            Law::Nonlinear {
                body: [p.m, p.l, p.g, p.iw].map(f32::of),
                j: columns(&scene.model.j.map(f32::of)),
                a: columns(&scene.model.a.map(f32::of)),
                gains: [g.a, g.kappa, g.lambda, g.yaw].map(f32::of),
            }
        }
        other => {
            return Err(format!(
                "the {} controller runs only in the simulator; outside it: pid, fuzzy-pid, lqr, nonlinear or turn",
                other.kind().name()
            ));
        }
    })
}

/// The counted input's sensors of `front`.
fn sensors(front: &FrontEnd) -> Result<Sensors, String> {
    let window = u8::try_from(front.window).map_err(|_| "an encoder window over 255 steps")?;
    Sensors::new(&front.imus, front.fusion, front.count_angle, window)
        .ok_or_else(|| format!("a board takes the counts of 1 to {MAX_IMUS} IMUs"))
}

fn columns(a: &nalgebra::Matrix3<f32>) -> [f32; 9] {
    let mut out = [0.0; 9];
    out.copy_from_slice(a.as_slice());
    out
}

fn variable(v: &Variable<f32>) -> message::Variable {
    let (min, max) = v.universe();
    let mut out = message::Variable {
        min,
        max,
        n: v.terms().len() as u8,
        terms: [Shape::Triangle(0.0, 0.0, 0.0); message::MAX_TERMS],
    };
    for (o, t) in out.terms.iter_mut().zip(v.terms()) {
        *o = t.shape();
    }
    out
}

fn rules(e: &Engine<f32>) -> Rules {
    Rules {
        variables: [
            variable(e.e()),
            variable(e.ec()),
            variable(e.output(0)),
            variable(e.output(1)),
            variable(e.output(2)),
        ],
        rules: [*e.rules(0), *e.rules(1), *e.rules(2)],
    }
}
