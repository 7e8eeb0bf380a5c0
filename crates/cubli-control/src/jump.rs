//! The jump-up supervisor: from a face onto an edge, then onto the corner, by braking spun-up
//! wheels. It decides the stage and the spin-ups and brakes; the edge and corner laws that
//! catch the cube are the caller's (an [`EdgeBalance`](crate::edge::EdgeBalance) and a corner
//! controller), asked when [`Step`] says so.
//!
//! Stage 1 spins wheel E (on the edge's axis) up to `edge_speed` against the cube, then brakes
//! it: its momentum tips the cube onto the edge, where the edge law takes over within
//! `catch_edge` of the balance. After `hold_s` there, the two other wheels spin up (the edge law
//! keeping wheel E) so that their momentum lies along k = a_E x z_B, and braking them turns the
//! cube about k onto the corner, where the corner law takes over within `catch_corner` of
//! upright.

use core::fmt;

use nalgebra::{Matrix3, Vector3};

use crate::Real;

/// Time constant of a spin-up once the torque limit no longer binds, s.
const SPIN_TIME: f64 = 0.02;

/// Where the jump is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Spinning up the wheel that lifts the cube onto its edge.
    SpinEdge,
    /// Braked: rising onto the edge.
    BrakeEdge,
    /// Balancing on the edge.
    HoldEdge,
    /// Spinning up the other two wheels for the corner.
    SpinCorner,
    /// Braked: rising onto the corner.
    BrakeCorner,
    /// Balancing on the corner.
    HoldCorner,
}

impl Phase {
    /// The stage as logs name it.
    pub fn name(self) -> &'static str {
        match self {
            Phase::SpinEdge => "spin-up for the edge",
            Phase::BrakeEdge => "brake: rising to the edge",
            Phase::HoldEdge => "balancing on the edge",
            Phase::SpinCorner => "spin-up for the corner",
            Phase::BrakeCorner => "brake: rising to the corner",
            Phase::HoldCorner => "balancing on the corner",
        }
    }
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The jump's settings and the cube's numbers it needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpSettings<T> {
    /// The wheel on the edge's axis (0 to 2).
    pub edge: usize,
    /// Wheel speed before the first brake, rad/s.
    pub edge_speed: T,
    /// Speed of each of the two other wheels before the second brake, rad/s.
    pub corner_speed: T,
    /// Most torque a spin-up puts on a wheel, N m.
    pub spin_torque: T,
    /// The edge law takes over within this of the edge balance, rad.
    pub catch_edge: T,
    /// The corner law takes over within this tilt of upright, rad.
    pub catch_corner: T,
    /// Time held on the edge before the second stage, s.
    pub hold_s: T,
    /// The edge law must hold the cube within this of the balance to go on, rad.
    pub settled: T,
    /// Wheel axes in B, one per column.
    pub a: Matrix3<T>,
    /// k = a_E x z_B normalised, in B: the turn from the edge balance to the corner.
    pub corner_axis: Vector3<T>,
    /// Rotor inertia, kg m^2.
    pub iw: T,
    /// Winding resistance (ohm), torque constant (N m/A), back-EMF constant (V s/rad).
    pub rm: T,
    /// Torque constant, N m/A.
    pub kt: T,
    /// Back-EMF constant, V s/rad.
    pub kb: T,
    /// Most torque a brake holds, N m, and the time it takes to engage fully, s.
    pub brake_torque: T,
    /// Time from engaging a brake to its full torque, s.
    pub brake_engage_s: T,
    /// Release the edge brake once the cube has the energy to reach the edge (none: brake
    /// the rotor to a stop, whatever it delivers).
    pub release: Option<EdgeRelease<T>>,
    /// Jump onto the edge again when the first stage ends lying on a face (none: once).
    pub retry: Option<EdgeRetry<T>>,
}

/// A first stage that ends lying on a face, short of the edge or rolled over it, is jumped
/// again with its wheel's speed learnt ([`learnt_speed`]) from how near the balance it came:
/// short of it by the potential energy it lacked; over it, as a step down. At most `tries`
/// times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeRetry<T> {
    /// m g d, gravity's moment about the edge at the balance, N m.
    pub mgd: T,
    /// The share of the rise's energy asked for on top, 1.
    pub margin: T,
    /// Jumps taken again at most.
    pub tries: u32,
}

/// Lying within this of a face's angle about the edge (45 deg), rad: the stage is over.
const ON_FACE: f64 = 0.09;
/// Body rate about the edge under which a cube on a face lies still, rad/s.
const STILL: f64 = 0.05;

/// The edge brake released on energy: once the cube turning about the edge at theta' from
/// theta has 1/2 M theta'^2 >= m g d (1 - cos theta) (1 + margin), enough to rise to the
/// balance, the brake lets go and the rotor keeps what it did not give. M = I_e - Iw: with
/// the brake off the rotor on the edge's own axis turns freely and no longer counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeRelease<T> {
    /// M = I_e - Iw, the cube about the edge with its rotor free, kg m^2.
    pub inertia: T,
    /// m g d, gravity's moment about the edge at the balance, N m.
    pub mgd: T,
    /// The share of the rise's energy asked for on top (the catch takes the rest), 1.
    pub margin: T,
}

/// What the supervisor reads each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpMeasured<T> {
    /// Time, s.
    pub t: T,
    /// The angle about the edge from its balance, rad.
    pub theta: T,
    /// Tilt from upright on the corner, rad.
    pub tilt: T,
    /// Wheel speeds relative to the cube, rad/s.
    pub wheel_speed: Vector3<T>,
    /// The rate about the edge's axis a_E, rad/s.
    pub edge_rate: T,
}

/// What to do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step<T> {
    /// Apply these volts (spin-up, or zero under the brakes).
    Volts(Vector3<T>),
    /// Run the edge law.
    Edge,
    /// Run the edge law for wheel E and spin the others up:
    /// [`Supervisor::spin_with_edge`] gives the volts.
    EdgeAndSpin,
    /// Run the corner law.
    Corner,
}

/// The supervisor's state: the stage, when it began, the spin-up targets and the brakes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor<T: Real> {
    settings: JumpSettings<T>,
    phase: Phase,
    since: T,
    target: Vector3<T>,
    brakes: [T; 3],
    /// Whether the edge brake has let go on energy ([`EdgeRelease`]).
    released: bool,
    /// The first stage's angle when its brake engaged, and the nearest it came to the
    /// balance since (|theta|, rad; the sign of theta when it crossed), for a retry.
    braked_from: T,
    nearest: T,
    crossed: bool,
    /// Jumps taken again so far.
    tries: u32,
}

/// -1 for a negative number (or -0), else 1, as `f64::signum` (which gives NaN for NaN, where
/// this gives 1).
fn sign<T: Real>(x: T) -> T {
    if x < T::zero() || (x == T::zero() && (T::one() / x) < T::zero()) {
        -T::one()
    } else {
        T::one()
    }
}

impl<T: Real> Supervisor<T> {
    /// A supervisor in its first stage.
    pub fn new(settings: JumpSettings<T>) -> Self {
        Self {
            settings,
            phase: Phase::SpinEdge,
            since: T::zero(),
            target: Vector3::zeros(),
            brakes: [T::zero(); 3],
            released: false,
            braked_from: T::zero(),
            nearest: T::zero(),
            crossed: false,
            tries: 0,
        }
    }

    /// The edge speed in use (the setting's, or learnt by a retry), rad/s.
    pub fn edge_speed(&self) -> T {
        self.settings.edge_speed
    }

    /// Whether the first stage is over without the edge: lying still on a face after its
    /// brake, short of the balance or over it. Then, with tries left, the speed is learnt and
    /// the stage begins again.
    fn retry(&mut self, m: &JumpMeasured<T>) -> bool {
        let Some(r) = self.settings.retry else {
            return false;
        };
        let quarter = T::of(core::f64::consts::FRAC_PI_4);
        let lying = (m.theta.abs() - quarter).abs() < T::of(ON_FACE)
            && m.edge_rate.abs() < T::of(STILL)
            && m.t - self.since > T::of(0.2);
        if !lying || self.tries >= r.tries {
            return false;
        }
        let (_, from) = self.braked_from.sin_cos_portable();
        let (_, near) = self.nearest.sin_cos_portable();
        let wanted = r.mgd * (T::one() - from) * (T::one() + r.margin);
        // Over the balance is too much: a step down by the learner's largest.
        let delivered = if self.crossed {
            wanted * T::of(1.5625)
        } else {
            r.mgd * (near - from)
        };
        self.tries += 1;
        self.settings.edge_speed = learnt_speed(self.settings.edge_speed, delivered, wanted);
        self.target = Vector3::zeros();
        self.released = false;
        self.enter(Phase::SpinEdge, m.t);
        true
    }

    /// The stage the jump is in.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The brake torques (N m) the last step engaged.
    pub fn brakes(&self) -> [T; 3] {
        self.brakes
    }

    fn enter(&mut self, phase: Phase, t: T) {
        self.phase = phase;
        self.since = t;
    }

    /// Volts that put rotor torque `tau` (N m) on wheels spinning at `speed` (rad/s).
    fn volts_for(&self, tau: &Vector3<T>, speed: &Vector3<T>) -> Vector3<T> {
        let p = &self.settings;
        tau * (p.rm / p.kt) + speed * p.kb
    }

    /// Torques that bring the wheels in `mask` to their targets, no more than the spin torque.
    fn spin(&self, speed: &Vector3<T>, mask: [bool; 3]) -> Vector3<T> {
        let limit = self.settings.spin_torque;
        Vector3::from_fn(|j, _| {
            if mask[j] {
                (self.settings.iw * (self.target[j] - speed[j]) / T::of(SPIN_TIME))
                    .clamp(-limit, limit)
            } else {
                T::zero()
            }
        })
    }

    fn reached(&self, speed: &Vector3<T>, mask: [bool; 3]) -> bool {
        (0..3).all(|j| {
            !mask[j] || (speed[j] - self.target[j]).abs() < T::of(0.01) * self.target[j].abs()
        })
    }

    /// The torque a brake holds `since` s after engaging, N m: a linear build-up.
    fn holding(&self, since: T) -> T {
        let (torque, engage) = (self.settings.brake_torque, self.settings.brake_engage_s);
        if since < T::zero() {
            T::zero()
        } else if engage <= T::zero() {
            torque
        } else {
            torque * (since / engage).min(T::one())
        }
    }

    fn masks(&self) -> ([bool; 3], [bool; 3]) {
        let e = self.settings.edge;
        ([e != 0, e != 1, e != 2], [e == 0, e == 1, e == 2])
    }

    /// Moves the stage on as `m` allows and says what to do this step.
    pub fn update(&mut self, m: &JumpMeasured<T>) -> Step<T> {
        let s = self.settings;
        let e = s.edge.min(2);
        let (others, only_edge) = self.masks();
        let theta = m.theta;
        if self.phase == Phase::SpinEdge && self.target == Vector3::zeros() {
            // Turn towards the edge balance: momentum along -sign(theta) a_E.
            self.target[e] = -sign(theta) * s.edge_speed;
        }
        if matches!(self.phase, Phase::BrakeEdge | Phase::HoldEdge) {
            let near = theta.abs();
            if near < self.nearest {
                self.nearest = near;
            }
            self.crossed |= theta * self.braked_from < T::zero();
            if self.retry(m) {
                return self.update(m);
            }
        }
        match self.phase {
            Phase::SpinEdge if self.reached(&m.wheel_speed, only_edge) => {
                self.braked_from = theta;
                self.nearest = theta.abs();
                self.crossed = false;
                self.enter(Phase::BrakeEdge, m.t)
            }
            Phase::BrakeEdge if theta.abs() < s.catch_edge => self.enter(Phase::HoldEdge, m.t),
            Phase::HoldEdge if m.t - self.since >= s.hold_s && theta.abs() < s.settled => {
                let k = s.corner_axis;
                self.target = Vector3::from_fn(|j, _| {
                    if others[j] {
                        s.corner_speed * sign(s.a.column(j).dot(&k))
                    } else {
                        T::zero()
                    }
                });
                self.enter(Phase::SpinCorner, m.t)
            }
            Phase::SpinCorner if self.reached(&m.wheel_speed, others) => {
                self.enter(Phase::BrakeCorner, m.t)
            }
            Phase::BrakeCorner if m.tilt < s.catch_corner => self.enter(Phase::HoldCorner, m.t),
            _ => {}
        }
        let since = m.t - self.since;
        self.brakes = [T::zero(); 3];
        match self.phase {
            Phase::SpinEdge => {
                let tau = self.spin(&m.wheel_speed, only_edge);
                Step::Volts(self.volts_for(&tau, &m.wheel_speed))
            }
            Phase::BrakeEdge => {
                if let Some(r) = s.release {
                    let kinetic = T::of(0.5) * r.inertia * m.edge_rate * m.edge_rate;
                    let (_, cos) = theta.sin_cos_portable();
                    let rise = r.mgd * (T::one() - cos) * (T::one() + r.margin);
                    // Only while it turns towards the balance.
                    self.released |= kinetic >= rise && m.edge_rate * theta < T::zero();
                }
                if !self.released {
                    self.brakes[e] = self.holding(since);
                }
                Step::Volts(Vector3::zeros())
            }
            Phase::HoldEdge => Step::Edge,
            Phase::SpinCorner => Step::EdgeAndSpin,
            Phase::BrakeCorner => {
                let holding = self.holding(since);
                for (b, free) in self.brakes.iter_mut().zip(others) {
                    if free {
                        *b = holding;
                    }
                }
                Step::Volts(Vector3::zeros())
            }
            Phase::HoldCorner => Step::Corner,
        }
    }

    /// The volts of [`Step::EdgeAndSpin`]: the other two wheels spun up, wheel E given the
    /// edge law's body torque `edge` (N m, if it asked for one).
    pub fn spin_with_edge(&self, edge: Option<&Vector3<T>>, speed: &Vector3<T>) -> Vector3<T> {
        let (others, _) = self.masks();
        let e = self.settings.edge.min(2);
        let mut tau = self.spin(speed, others);
        if let Some(u) = edge {
            let axis_e = self.settings.a.column(e).into_owned();
            tau[e] = -u.dot(&axis_e);
        }
        self.volts_for(&tau, speed)
    }
}

/// The wheel speed for a stage's next jump (rad/s), learnt from the last: `speed` delivered
/// `delivered` J (the potential energy the cube gained over the stage, plus its kinetic
/// energy where the catching law took it) where `wanted` J would have brought it to the
/// balance with the margin the catch needs. A brake hands the cube the rotor's momentum
/// Iw Omega, so what it delivers goes as the speed squared, whatever the losses in the brake
/// and the floor: the speed scales with sqrt(wanted / delivered), each step held within
/// 0.8x to 1.25x so that one odd trial cannot throw it far.
pub fn learnt_speed<T: Real>(speed: T, delivered: T, wanted: T) -> T {
    let (low, high) = (T::of(0.8), T::of(1.25));
    // Nothing delivered, or no need stated (NaN included): step up.
    let ratio = wanted / delivered;
    if delivered > T::zero() && wanted > T::zero() {
        speed * ratio.sqrt_exact().clamp(low, high)
    } else {
        speed * high
    }
}

#[cfg(test)]
mod learning_tests {
    use super::learnt_speed;

    #[test]
    fn a_speed_is_scaled_by_the_root_of_the_energy_missing_and_held_near_the_last() {
        // Delivered a quarter too little: the speed grows by sqrt(1 / 0.75).
        let s = learnt_speed(100.0f64, 0.75, 1.0);
        assert!((s - 100.0 / 0.75f64.sqrt()).abs() < 1e-9);
        assert_eq!(learnt_speed(100.0f64, 0.1, 1.0), 125.0, "held within 1.25x");
        assert_eq!(learnt_speed(100.0f64, 4.0, 1.0), 80.0, "held within 0.8x");
        assert_eq!(
            learnt_speed(100.0f64, 0.0, 1.0),
            125.0,
            "nothing delivered: up"
        );
        assert_eq!(learnt_speed(100.0f64, 1.0, 1.0), 100.0);
    }
}
