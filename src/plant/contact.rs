//! The exact plant on the floor: the cube a free gyrostat, its eight vertices against the plane
//! z_W = 0 with Coulomb friction, time-stepped at the velocity level.
//!
//! The rigid-body equations are the exact plant's about the centre of mass C instead of O.
//! With J_C the locked inertia about C, M = J_C - Iw A A^T (the body less the rotors' spin),
//! c and v the position and velocity of C (W), R the attitude:
//!
//! ```text
//!     M w' = tau_C - w x (J_C w + Iw A Omega) - A tau,     m v' = m g + F
//!     Omega' = tau / Iw - A^T w',                          q' = 1/2 q (x) (0, w),  c' = v
//! ```
//!
//! tau_C = (p - r_c) x R^T F + R^T T is the wrench about C in B. A step of dt is semi-implicit
//! Euler, as contact solvers step (MuJoCo's default, Rapier's): the smooth accelerations give
//! free velocities (w*, v*); the contact impulses change them; the attitude and C move with
//! the new velocities (q <- q (x) exp(w dt / 2), c <- c + v dt).
//!
//! Contact: a vertex at height g (arm d = R (x_i - r_c) from C) moves at u = v + R w x d. An
//! impulse P on it changes v by P / m and w by M^-1 (R^T d x R^T P), and leaves each rotor's
//! absolute spin a_j . w + Omega_j alone (a contact cannot torque a free rotor about its
//! axis), so Omega changes by -A^T dw. The impulses solve, per vertex, the complementarity
//! problem of a rigid, inelastic contact with Coulomb's cone:
//!
//! ```text
//!     0 <= P_n  _|_  u_n - b >= 0,     |P_t| <= mu P_n,  P_t opposing u_t when it slides
//! ```
//!
//! with b = -g / dt above the floor (the vertex may approach to touch it, not pass it: a
//! speculative contact) and b = beta (-g - slop) / dt below it (a penetration left by the
//! attitude's curved path is pushed out over a few steps), raised to -e u_n for an impact
//! faster than [`BOUNCE_SPEED`] (restitution e). Projected Gauss-Seidel solves it: per vertex
//! the normal impulse from the normal row, then the tangential pair from its 2x2 block,
//! projected onto the disc |P_t| <= mu P_n (the cone itself, not a pyramid); warm-started
//! from the last step's impulses, at most [`ITERATIONS`] sweeps, fewer once a sweep changes no
//! vertex's velocity by more than [`TOLERANCE`] of g dt. It is arithmetic on fixed-size arrays:
//! deterministic (the same state takes the same sweeps) and free of allocation.
//!
//! A step of the scene's `dt` is `substeps` such steps of dt / substeps, the input held (the
//! motor law evaluated at each); the contacts reported are the impulses summed over the step,
//! as forces over dt.
//!
//! Brakes and seized rotors are rotor torques, as in the one-body Rapier form: the torque
//! that stops the rotor over the step through the coupling I / Iw + A^T M^-1 A, a brake's
//! limited to its torque ([`lock::holding`]). The floor's work is each impulse dot its
//! vertex's mean velocity over the step (at its start and its end): a resting contact, whose
//! impulse only cancels gravity's step, does none, and a plastic impact loses half the
//! impulse times the speed it stops. E - E0 less the rotors', the external and the floor's
//! work is the step's own error, first order in dt.

use nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector2, Vector3};

use super::{
    BuildError, Contact, Impulse, Plant, PlantConfig, PlantInput, PlantKind, Rotorless, lock,
};
use crate::model::support::Floor;
use crate::model::{CubeState, Model, MotorOutput, Support};

/// Largest number of Gauss-Seidel sweeps over the contacts in a step.
pub const ITERATIONS: usize = 8;
/// A sweep that changes no vertex's velocity by more than this fraction of g h (gravity's
/// over a sub-step h) ends the solve.
pub const TOLERANCE: f64 = 1e-4;
/// Fraction of a penetration pushed out per step (Baumgarte's beta).
pub const BETA: f64 = 0.2;
/// Penetration left alone, m.
pub const SLOP: f64 = 1e-5;
/// Approach speed above which restitution acts, m/s.
pub const BOUNCE_SPEED: f64 = 0.05;

/// One vertex in the contact solve of a step.
#[derive(Clone, Copy, Default)]
struct Row {
    /// Which vertex (0..8).
    vertex: usize,
    /// Arm from C in W, m.
    arm: Vector3<f64>,
    /// The normal velocity the contact must reach at least, m/s.
    target: f64,
    /// 1 / W_nn, the normal row's effective mass, kg.
    normal_mass: f64,
    /// W_tn: the tangential velocity one unit of normal impulse makes, 1/kg.
    coupling: Vector2<f64>,
    /// The inverse of the tangential 2x2 block of W, kg.
    tangent_mass: Matrix2<f64>,
    /// R M^-1 R^T (d x e_k) for k = x, y, z: the turn a unit impulse along e_k makes, W.
    turn: [Vector3<f64>; 3],
    /// The vertex's velocity at the sub-step's start, m/s (W).
    start: Vector3<f64>,
    /// The impulse, N s (W): the warm start, then the solution.
    impulse: Vector3<f64>,
}

/// What the contacts need of the cube and the floor, fixed for a run.
#[derive(Clone)]
struct Body {
    floor: Floor,
    /// Mass, kg.
    m: f64,
    /// M^-1 = (J_C - Iw A A^T)^-1, B, 1/(kg m^2).
    m_inv: Matrix3<f64>,
    /// The vertices from C, B, m.
    arms: [Vector3<f64>; 8],
    /// The largest distance of a vertex from C, m: with the rates, how far a vertex can move
    /// in a step.
    reach: f64,
}

/// The exact plant on the floor (see the module doc).
#[derive(Clone)]
pub struct ContactPlant {
    model: Model,
    body: Body,
    dt: f64,
    /// Sub-steps per step (the scene's `substeps`).
    substeps: usize,
    /// J_C, the locked inertia about the centre of mass, B, kg m^2.
    j_c: Matrix3<f64>,
    state: CubeState,
    /// Each vertex's impulse at the last step (W, N s), the next step's first guess.
    impulses: [Vector3<f64>; 8],
    /// The contact rows of the sub-step (kept, not built afresh on the stack each time).
    rows: [Row; 8],
    contacts: Vec<Contact>,
    work: f64,
    external_work: f64,
    contact_work: f64,
}

impl ContactPlant {
    /// The plant for a configuration on the floor.
    pub fn new(config: &PlantConfig) -> Result<Self, BuildError> {
        let Support::Floor(floor) = config.support else {
            return Err(BuildError::Unsupported {
                plant: "exact",
                support: config.support.name(),
                why: "the contact form is the floor's; a pivot or an edge is ExactPlant",
            });
        };
        let model = config.model.clone();
        let p = &model.params;
        let r = model.r_c;
        let rotorless = Rotorless::of(&model);
        let m_inv = rotorless.inverse(&rotorless.about_com)?;
        let j_c = rotorless.about_com + p.iw * model.a * model.a.transpose();
        let arms = model.vertices_body().map(|v| v - r);
        let reach = arms.iter().map(|d| d.norm()).fold(0.0, f64::max);
        Ok(Self {
            body: Body {
                floor,
                m: p.m,
                m_inv,
                arms,
                reach,
            },
            model,
            dt: config.dt,
            substeps: config.substeps.max(1),
            j_c,
            state: config.initial,
            impulses: [Vector3::zeros(); 8],
            rows: [Row::default(); 8],
            contacts: Vec::with_capacity(8),
            work: 0.0,
            external_work: 0.0,
            contact_work: 0.0,
        })
    }

    /// Work the floor's impulses have done on the cube since the start, J (never positive
    /// but for the push-out of a penetration).
    pub fn contact_work(&self) -> f64 {
        self.contact_work
    }

    /// C's velocity, the rates and the rotors' speeds right after `blow` strikes the cube at
    /// attitude `rot` (each rotor's absolute spin kept); counts the blow's work.
    fn struck(
        &mut self,
        blow: &Impulse,
        rot: &Matrix3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (model, s0) = (&self.model, &self.state);
        let r_c = model.r_c;
        let dw = self.body.m_inv * (blow.point - r_c).cross(&(rot.transpose() * blow.linear));
        let omega = s0.omega + dw;
        let speed = s0.wheel_speed - model.a.transpose() * dw;
        let v = s0.velocity + rot * s0.omega.cross(&r_c) + blow.linear / self.body.m;
        let after = CubeState {
            omega,
            wheel_speed: speed,
            velocity: v - rot * omega.cross(&r_c),
            ..*s0
        };
        self.external_work += after.energy(model) - s0.energy(model);
        (v, omega, speed)
    }

    /// One sub-step of `h` s, the impulse `blow` at its start; adds the floor's impulses on
    /// each vertex to `total`. Returns what the motors did at its start.
    fn substep(
        &mut self,
        input: &PlantInput,
        blow: Option<&Impulse>,
        h: f64,
        total: &mut [Vector3<f64>; 8],
    ) -> MotorOutput {
        let s0 = self.state;
        let rot0 = *s0.q.to_rotation_matrix().matrix();
        // C's velocity and the rates, which an impulse at the start changes.
        let (v, omega, speed) = match blow {
            Some(blow) => self.struck(blow, &rot0),
            None => (
                s0.velocity + rot0 * s0.omega.cross(&self.model.r_c),
                s0.omega,
                s0.wheel_speed,
            ),
        };
        let model = &self.model;
        let (a, iw, m) = (model.a, model.params.iw, model.params.m);
        let r_c = model.r_c;
        let out = input.motors.drive(&input.volts, &speed);
        let held = lock::holding(&self.body.m_inv, &a, iw, input, &out.torque, &speed, h);
        let rotor = out.torque + held;

        // The smooth step: gravity, the wrench, the gyroscopic and the rotors' torques.
        let wrench = &input.wrench;
        let forced = !wrench.is_zero();
        let mut torque_c = -omega.cross(&(self.j_c * omega + iw * a * speed)) - a * rotor;
        if forced {
            let f_body = rot0.transpose() * wrench.force;
            torque_c += (wrench.point - r_c).cross(&f_body) + rot0.transpose() * wrench.torque;
        }
        let omega_free = omega + self.body.m_inv * torque_c * h;
        let mut v_new = v + (input.gravity + wrench.force / m) * h;
        let mut w_new = rot0 * omega_free;

        // The contacts.
        let c0 = s0.position + rot0 * r_c;
        let w0 = rot0 * omega;
        let rows = &mut self.rows;
        let (body, warm) = (&self.body, &self.impulses);
        let n = gather(body, warm, &rot0, &c0, &v_new, &w_new, (&v, &w0), h, rows);
        let small = TOLERANCE * model.params.g * h;
        let mu = body.floor.friction;
        solve(
            &mut rows[..n],
            m,
            mu,
            body.reach,
            small,
            &mut v_new,
            &mut w_new,
        );
        self.impulses = [Vector3::zeros(); 8];
        for row in &rows[..n] {
            let p = row.impulse;
            self.impulses[row.vertex] = p;
            total[row.vertex] += p;
            if p.z > 0.0 {
                let after = v_new + w_new.cross(&row.arm);
                self.contact_work += p.dot(&(row.start + after)) * 0.5;
            }
        }

        // The new velocities move the body.
        let omega_new = rot0.transpose() * w_new;
        let speed_new = speed + rotor * (h / iw) - a.transpose() * (omega_new - omega);
        let q = s0.q * UnitQuaternion::from_scaled_axis(omega_new * h);
        let q = UnitQuaternion::new_normalize(q.into_inner());
        let c = c0 + v_new * h;
        let rot = *q.to_rotation_matrix().matrix();
        self.state = CubeState {
            t: s0.t + h,
            q,
            omega: omega_new,
            wheel_speed: speed_new,
            wheel_angle: s0.wheel_angle + speed_new * h,
            position: c - rot * r_c,
            velocity: v_new - rot * omega_new.cross(&r_c),
        };
        if forced {
            // The wrench's power at its point and through its torque, trapezoid over the step.
            let point_velocity = |v: &Vector3<f64>, rot: &Matrix3<f64>, w: &Vector3<f64>| {
                v + rot * w.cross(&(wrench.point - r_c))
            };
            let power0 =
                wrench.force.dot(&point_velocity(&v, &rot0, &omega)) + wrench.torque.dot(&w0);
            let power1 = wrench.force.dot(&point_velocity(&v_new, &rot, &omega_new))
                + wrench.torque.dot(&w_new);
            self.external_work += (power0 + power1) * 0.5 * h;
        }
        self.work += rotor.dot(&(speed + speed_new)) * 0.5 * h;
        out
    }
}

/// The rows of the vertices of `body` that can reach the floor in a sub-step of `h` s, into
/// `rows`, each warm-started with its vertex's last impulse (`impulses`); returns how many.
/// `rot` is the attitude, `c`, `v`, `w` C's position, its velocity and the rates (W), `start`
/// the velocity and the rates at the sub-step's start.
#[allow(clippy::too_many_arguments)]
fn gather(
    body: &Body,
    impulses: &[Vector3<f64>; 8],
    rot: &Matrix3<f64>,
    c: &Vector3<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    start: (&Vector3<f64>, &Vector3<f64>),
    h: f64,
    rows: &mut [Row; 8],
) -> usize {
    let m = body.m;
    let e = body.floor.restitution;
    let i_inv = rot * body.m_inv * rot.transpose();
    let margin = h * (v.norm() + w.norm() * body.reach) + SLOP;
    let up = rot.row(2).transpose();
    let mut n = 0;
    for (k, d) in body.arms.iter().enumerate() {
        let gap = c.z + up.dot(d);
        if gap > margin {
            continue;
        }
        let arm = rot * d;
        let turn = [
            i_inv * Vector3::new(0.0, arm.z, -arm.y),
            i_inv * Vector3::new(-arm.z, 0.0, arm.x),
            i_inv * Vector3::new(arm.y, -arm.x, 0.0),
        ];
        // W e_k = e_k / m + (turn_k x arm): the vertex's velocity per unit impulse.
        let col = |k: usize| turn[k].cross(&arm) + Vector3::ith(k, 1.0 / m);
        let (wx, wy, wz) = (col(0), col(1), col(2));
        let block = Matrix2::new(wx.x, wy.x, wx.y, wy.y);
        let free = v + w.cross(&arm);
        let mut target = if gap >= 0.0 {
            -gap / h
        } else {
            BETA * (-gap - SLOP).max(0.0) / h
        };
        if e > 0.0 && free.z < -BOUNCE_SPEED {
            target = target.max(-e * free.z);
        }
        let row = &mut rows[n];
        row.vertex = k;
        row.arm = arm;
        row.target = target;
        row.normal_mass = 1.0 / wz.z;
        row.coupling = Vector2::new(wz.x, wz.y);
        row.tangent_mass = block.try_inverse().unwrap_or_default();
        row.turn = turn;
        row.start = start.0 + start.1.cross(&arm);
        row.impulse = impulses[k];
        n += 1;
    }
    n
}

/// Adds the impulse `dp` (W, N s) on `row`'s vertex to C's velocity `v` and the rates `w`.
#[inline]
fn apply(v: &mut Vector3<f64>, w: &mut Vector3<f64>, inv_mass: f64, row: &Row, dp: &Vector3<f64>) {
    *v += dp * inv_mass;
    *w += row.turn[0] * dp.x + row.turn[1] * dp.y + row.turn[2] * dp.z;
}

/// Solves the contacts of `rows` (mass `m`, kg; friction `mu`) on the velocities `v`, `w` (W)
/// in place, from their warm starts, until a sweep changes no vertex's velocity by more than
/// `small` (m/s; `reach` m, the farthest vertex from C).
#[allow(clippy::too_many_arguments)]
fn solve(
    rows: &mut [Row],
    m: f64,
    mu: f64,
    reach: f64,
    small: f64,
    v: &mut Vector3<f64>,
    w: &mut Vector3<f64>,
) {
    let inv_mass = 1.0 / m;
    for row in rows.iter() {
        if row.impulse != Vector3::zeros() {
            apply(v, w, inv_mass, row, &row.impulse);
        }
    }
    for _ in 0..ITERATIONS {
        let (v0, w0) = (*v, *w);
        for row in rows.iter_mut() {
            let p = row.impulse;
            let u = *v + w.cross(&row.arm);
            let normal = (p.z - (u.z - row.target) * row.normal_mass).max(0.0);
            let dn = normal - p.z;
            let ut = Vector2::new(u.x, u.y) + row.coupling * dn;
            let mut t = Vector2::new(p.x, p.y) - row.tangent_mass * ut;
            let limit = mu * normal;
            let norm = t.norm();
            if norm > limit {
                t *= limit / norm;
            }
            let dp = Vector3::new(t.x - p.x, t.y - p.y, dn);
            apply(v, w, inv_mass, row, &dp);
            row.impulse = Vector3::new(t.x, t.y, normal);
        }
        // (The impulses of four coplanar contacts are not unique; the velocities are.)
        if (*v - v0).amax() + reach * (*w - w0).amax() <= small {
            return;
        }
    }
}

impl Plant for ContactPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Exact
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn state(&self) -> CubeState {
        self.state
    }

    fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    fn step(&mut self, input: &PlantInput) -> MotorOutput {
        let h = self.dt / self.substeps as f64;
        let t = self.state.t;
        let mut total = [Vector3::zeros(); 8];
        let out = self.substep(input, input.impulse.as_ref(), h, &mut total);
        for _ in 1..self.substeps {
            self.substep(input, None, h, &mut total);
        }
        // The clock as the other plants keep it, not summed from the sub-steps.
        self.state.t = t + self.dt;
        self.contacts.clear();
        let s = &self.state;
        let rot = s.q.to_rotation_matrix();
        let c = s.position + rot * self.model.r_c;
        for (k, p) in total.iter().enumerate() {
            if p.z > 0.0 {
                self.contacts.push(Contact {
                    point: c + rot * self.body.arms[k],
                    force: p / self.dt,
                });
            }
        }
        out
    }

    fn motor_work(&self) -> f64 {
        self.work
    }

    fn external_work(&self) -> f64 {
        self.external_work
    }
}
