//! The state each controller keeps, in bytes (the crate docs quote these).

use core::mem::size_of;

use cubli_control::fuzzy::{Engine, Inference};
use cubli_control::fuzzy_pid::FuzzyPid;
use cubli_control::lqr::Lqr;
use cubli_control::nonlinear::Nonlinear;
use cubli_control::pid::Pid;

#[test]
fn state_sizes() {
    let sizes = [
        ("Pid<f32>", size_of::<Pid<f32>>(), size_of::<Pid<f64>>()),
        (
            "FuzzyPid<Inference>",
            size_of::<FuzzyPid<f32, Inference<f32>>>(),
            size_of::<FuzzyPid<f64, Inference<f64>>>(),
        ),
        ("Lqr", size_of::<Lqr<f32>>(), size_of::<Lqr<f64>>()),
        (
            "Nonlinear",
            size_of::<Nonlinear<f32>>(),
            size_of::<Nonlinear<f64>>(),
        ),
        ("Engine", size_of::<Engine<f32>>(), size_of::<Engine<f64>>()),
    ];
    for (name, a, b) in sizes {
        println!("{name}: {a} B in f32, {b} B in f64");
        // Nothing but scalars, flags and small indices: f64 at most twice f32, plus padding.
        assert!(b <= 2 * a + 16, "{name}");
    }
}

#[test]
fn heading_size() {
    use cubli_control::turn::Heading;
    let (a, b) = (size_of::<Heading<f32>>(), size_of::<Heading<f64>>());
    println!("Heading: {a} B in f32, {b} B in f64");
    assert_eq!((a, b), (16, 32), "four scalars");
}

#[test]
fn estimator_size() {
    use cubli_control::estimator::Estimator;
    let (a, b) = (size_of::<Estimator<f32>>(), size_of::<Estimator<f64>>());
    println!("Estimator: {a} B in f32, {b} B in f64");
    assert!(b <= 2 * a + 16);
}

#[test]
fn supervisor_size() {
    use cubli_control::jump::Supervisor;
    let (a, b) = (size_of::<Supervisor<f32>>(), size_of::<Supervisor<f64>>());
    println!("Supervisor: {a} B in f32, {b} B in f64");
    assert!(b <= 2 * a + 16);
}

#[test]
fn encoder_sizes() {
    use cubli_control::encoder::{PeriodSpeed, WindowSpeed};
    let w = (size_of::<WindowSpeed<f32>>(), size_of::<WindowSpeed<f64>>());
    let p = (size_of::<PeriodSpeed<f32>>(), size_of::<PeriodSpeed<f64>>());
    println!(
        "WindowSpeed: {} / {} B, PeriodSpeed: {} / {} B",
        w.0, w.1, p.0, p.1
    );
    assert!(w.1 <= w.0 + 16 && p.1 <= 2 * p.0);
}

#[test]
fn counts_front_end_sizes() {
    use cubli_control::counts::Counts;
    use cubli_control::encoder::WindowSpeed;
    let (a, b) = (size_of::<Counts<f32>>(), size_of::<Counts<f64>>());
    println!("Counts: {a} B in f32, {b} B in f64");
    // Its window of counts and, per IMU, two scales, a rotation and a weight.
    let per_imu = 2 + 9 + 1 + 1;
    assert!(
        a <= size_of::<WindowSpeed<f32>>() + 8 * 4 * per_imu + 64,
        "{a}"
    );
}
