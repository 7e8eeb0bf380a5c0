//! The scalar the control code computes in: `f32` (what a Cortex-M4F's FPU does in hardware)
//! or `f64` (the simulator's).

use core::cmp::Ordering;

use nalgebra::{ComplexField, RealField};

/// A real number type the control code is generic over: nalgebra's `RealField` (arithmetic,
/// `min`/`max`/`clamp`, and `sqrt` and the trigonometry from the standard library with the
/// `std` feature, from libm without) plus what the code needs beyond it.
pub trait Real: RealField + Copy {
    /// Positive infinity: the outer corners of a shoulder set.
    const INFINITY: Self;
    /// Whether computations guard against their rounding: a PID's integral carries its
    /// rounding error forward (Kahan), the estimator's quaternion is renormalised every
    /// update, an angle already within [-pi, pi) is not wrapped through pi. In f32, where an increment of 1e-7 on a sum of 0.1 loses a few tenths of
    /// a percent in ten minutes and the quaternion's norm drifts 0.7 %; not in f64, whose
    /// results stay those of the plain code.
    const COMPENSATED: bool;
    /// `x` rounded to this type (exact for `f64`).
    fn of(x: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// This value in another scalar type, rounded to it (through f64, exact for both).
    fn cast<U: Real>(self) -> U {
        U::of(self.to_f64())
    }
    /// Whether this is NaN.
    fn is_nan(self) -> bool;
    /// The IEEE total order, as `f64::total_cmp`: sorts breakpoints without a panic on NaN.
    fn total_cmp(&self, other: &Self) -> Ordering;
    /// (sin, cos). In f32 from the libm crate on every target, so that the simulator's f32
    /// and a board's give the same bits (the platform's sinf, a different algorithm, differs
    /// from it in the last place now and then); in f64 nalgebra's, so the simulator's f64
    /// results stay what they were.
    fn sin_cos_portable(self) -> (Self, Self);
    /// asin, from the same source as [`Real::sin_cos_portable`].
    fn asin_portable(self) -> Self;
    /// atan2(self, x), from the same source as [`Real::sin_cos_portable`].
    fn atan2_portable(self, x: Self) -> Self;
    /// The lesser of `self` and `other` by one comparison: `min` without the IEEE minNum
    /// library call a Cortex-M4's FPU needs (it has no VMINNM). `self` when they are equal or
    /// either is NaN.
    #[inline]
    fn lesser(self, other: Self) -> Self {
        if other < self { other } else { self }
    }
    /// The greater of `self` and `other` by one comparison (see [`Real::lesser`]).
    #[inline]
    fn greater(self, other: Self) -> Self {
        if other > self { other } else { self }
    }
}

impl Real for f64 {
    const INFINITY: Self = f64::INFINITY;
    const COMPENSATED: bool = false;
    fn of(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    fn total_cmp(&self, other: &Self) -> Ordering {
        f64::total_cmp(self, other)
    }
    fn sin_cos_portable(self) -> (Self, Self) {
        (ComplexField::sin(self), ComplexField::cos(self))
    }
    fn asin_portable(self) -> Self {
        ComplexField::asin(self)
    }
    fn atan2_portable(self, x: Self) -> Self {
        RealField::atan2(self, x)
    }
}

impl Real for f32 {
    const INFINITY: Self = f32::INFINITY;
    const COMPENSATED: bool = true;
    fn of(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    fn total_cmp(&self, other: &Self) -> Ordering {
        f32::total_cmp(self, other)
    }
    fn sin_cos_portable(self) -> (Self, Self) {
        (libm_math::sinf(self), libm_math::cosf(self))
    }
    fn asin_portable(self) -> Self {
        libm_math::asinf(self)
    }
    fn atan2_portable(self, x: Self) -> Self {
        libm_math::atan2f(self, x)
    }
}
