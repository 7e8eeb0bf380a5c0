//! Each controller's update in f32 against f64 on the same inputs.
//!
//! The bound: an output is a short sum of products (gains times errors, rates and an
//! integral), each operand rounded to f32 (relative 6e-8) and each operation rounding again:
//! some 1e-7 of the output's scale. The derivative amplifies: the difference of two errors
//! rounded to f32 (half an ulp, 3.7e-9 rad at 0.1 rad) over a 1 ms step is 7.5e-6 rad/s, times
//! kd 3.9 some 3e-5 N m on an output scale of about 28 N m: 1e-6, the bound held here.

use cubli_control::Law;
use cubli_control::allocation::{Drive, volts_for_body_torque};
use cubli_control::fuzzy::{Defuzz, Inference, paper};
use cubli_control::fuzzy_pid::{FuzzyPid, FuzzyPidGains};
use cubli_control::lqr::Lqr;
use cubli_control::pid::{Pid, PidGains};
use cubli_control::{Measured, Real};
use nalgebra::{Matrix3, SMatrix, Vector3};

fn gains<T: Real>() -> PidGains<T> {
    PidGains {
        kp: [155.9, 155.9, 117.3].map(T::of),
        ki: [0.01337, 0.01337, 0.1106].map(T::of),
        kd: [3.899, 3.899, 2.327].map(T::of),
        tf: T::of(0.002),
        i_limit: T::of(0.5),
    }
}

/// A wandering measured state at step k.
fn measured<T: Real>(k: u32) -> Measured<T> {
    let s = f64::from(k) * 1e-3;
    let v = |a: f64, b: f64, c: f64| Vector3::new(T::of(a), T::of(b), T::of(c));
    Measured {
        angles: v(
            0.05 * (3.0 * s).sin(),
            -0.04 * (2.0 * s).cos(),
            0.1 * s.sin(),
        ),
        omega: v(
            0.15 * (3.0 * s).cos(),
            0.08 * (2.0 * s).sin(),
            0.1 * s.cos(),
        ),
        wheel_speed: v(40.0 * s.sin(), -30.0 * s.cos(), 10.0),
        dt: T::of(1e-3),
    }
}

fn wide<T: Real>(v: &Vector3<T>) -> Vector3<f64> {
    v.map(T::to_f64)
}

#[test]
fn pid_lqr_fuzzy_pid_and_allocation_agree_in_f32_and_f64() {
    let (mut p64, mut p32) = (Pid::new(gains::<f64>()), Pid::new(gains::<f32>()));
    let k = SMatrix::<f64, 3, 8>::from_fn(|i, j| 10.0 / (1.0 + (i + 2 * j) as f64));
    let (mut l64, mut l32) = (
        Lqr::new(k, Matrix3::identity()),
        Lqr::new(k.map(|x| x as f32), Matrix3::identity()),
    );
    let fuzzy = |g: PidGains<f64>| FuzzyPidGains {
        base: g,
        ke: [69.0; 3],
        kec: [6.0; 3],
        ku_p: [0.078, 0.078, 7.3],
        ku_i: [4.06, 4.06, 35.0],
        ku_d: [0.069, 0.069, 0.0052],
    };
    let f64_gains = fuzzy(gains::<f64>());
    let mut f64c = FuzzyPid::new(
        f64_gains,
        Inference {
            engine: paper::<f64>(),
            defuzz: Defuzz::Centroid,
        },
    );
    let mut f32c = FuzzyPid::new(
        f64_gains.cast::<f32>(),
        Inference {
            engine: paper::<f32>(),
            defuzz: Defuzz::Centroid,
        },
    );
    let drive = Drive {
        a: Matrix3::identity(),
        rm: 0.464,
        kt: 0.0335,
        kb: 0.0335,
        v_max: 24.0,
        i_max: Some(10.0),
    };
    let (z64, z32) = (Vector3::<f64>::zeros(), Vector3::<f32>::zeros());
    let mut worst = [0.0f64; 4];
    for step in 0..5000 {
        let (a, b) = (measured::<f64>(step), measured::<f32>(step));
        let scale = |m: &Measured<f64>, g: &PidGains<f64>| {
            (0..3)
                .map(|k| g.kp[k] * m.angles[k].abs() + g.kd[k] * m.omega[k].abs() + 0.5)
                .sum::<f64>()
        };
        let s = scale(&a, &gains());
        let d = (wide(&p32.update(&b, &z32)) - p64.update(&a, &z64)).amax() / s;
        worst[0] = worst[0].max(d);
        let u64 = l64.update(&a, &z64);
        let u32 = l32.update(&b, &z32);
        let sl = k.abs().row_sum().amax() * 50.0;
        worst[1] = worst[1].max((wide(&u32) - u64).amax() / sl);
        let (f64u, f32u) = (f64c.update(&a, &z64), f32c.update(&b, &z32));
        worst[2] = worst[2].max((wide(&f32u) - f64u).amax() / (s * 2.0));
        let v64 = volts_for_body_torque(&drive, &u64, &a.wheel_speed, None);
        let v32 = volts_for_body_torque(
            &drive.cast::<f32>(),
            &u64.map(|x| x as f32),
            &b.wheel_speed,
            None,
        );
        worst[3] = worst[3].max((wide(&v32) - v64).amax() / drive.v_max);
    }
    println!(
        "f32 against f64, relative to each output's scale: pid {:.1e}, lqr {:.1e}, fuzzy pid {:.1e}, allocation {:.1e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    for (name, w) in ["pid", "lqr", "fuzzy pid", "allocation"].iter().zip(worst) {
        assert!(w < 1e-6, "{name}: {w}");
    }
}
