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
    /// A whole count, rounded once to this type: what `of(n as f64)` gives (an i32 is exact in
    /// f64), without going through f64, which a Cortex-M4 converts in software.
    fn of_count(n: i32) -> Self;
    /// This value in another scalar type, rounded to it (through f64, exact for both).
    fn cast<U: Real>(self) -> U {
        U::of(self.to_f64())
    }
    /// Whether this is NaN.
    fn is_nan(self) -> bool;
    /// The IEEE total order, as `f64::total_cmp`: sorts breakpoints without a panic on NaN.
    fn total_cmp(&self, other: &Self) -> Ordering;
    /// (sin, cos). In f32 the same code on every target, so that the simulator's f32 and a
    /// board's give the same bits (the platform's sinf, a different algorithm, differs in the
    /// last place now and then): within pi/4 of zero (the estimator's small rotations) two
    /// polynomials in f32 alone (libm's sinf computes in f64, in software on a Cortex-M4),
    /// beyond it the libm crate's; in f64 nalgebra's, so the simulator's f64 results stay what
    /// they were.
    fn sin_cos_portable(self) -> (Self, Self);
    /// asin, from the same source as [`Real::sin_cos_portable`].
    fn asin_portable(self) -> Self;
    /// atan2(self, x), from the same source as [`Real::sin_cos_portable`].
    fn atan2_portable(self, x: Self) -> Self;
    /// The square root, correctly rounded as IEEE 754 requires, so the same bits everywhere:
    /// with the `intrinsics` feature the compiler's own (the FPU's VSQRT on a Cortex-M4F,
    /// where libm's sqrtf is software), else nalgebra's (the standard library's or libm's).
    #[inline]
    fn sqrt_exact(self) -> Self {
        ComplexField::sqrt(self)
    }
    /// The Euclidean norm of `v` with [`Real::sqrt_exact`]: nalgebra's `norm`, the same sum.
    #[inline]
    fn norm_of<const N: usize>(v: &nalgebra::SVector<Self, N>) -> Self {
        v.norm_squared().sqrt_exact()
    }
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
    fn of_count(n: i32) -> Self {
        f64::from(n)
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
    fn of_count(n: i32) -> Self {
        n as f32
    }
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    fn total_cmp(&self, other: &Self) -> Ordering {
        f32::total_cmp(self, other)
    }
    fn sin_cos_portable(self) -> (Self, Self) {
        let quarter = core::f32::consts::FRAC_PI_4;
        if (-quarter..=quarter).contains(&self) {
            sin_cos_small(self)
        } else {
            (libm_math::sinf(self), libm_math::cosf(self))
        }
    }
    /// The compiler's square root, which is VSQRT.F32 on a Cortex-M4F (one instruction, 14
    /// cycles).
    #[cfg(feature = "intrinsics")]
    #[inline]
    #[allow(unsafe_code, unused_unsafe)]
    fn sqrt_exact(self) -> Self {
        // SAFETY: no precondition (the intrinsic is an unsafe fn in older compilers only).
        unsafe { core::intrinsics::sqrtf32(self) }
    }
    fn asin_portable(self) -> Self {
        libm_math::asinf(self)
    }
    fn atan2_portable(self, x: Self) -> Self {
        libm_math::atan2f(self, x)
    }
}

/// sin and cos of `x` in [-pi/4, pi/4] in f32 arithmetic only (no range reduction needed):
/// the minimax polynomials of Cephes' sinf and cosf, within 2 ulp of the exact values (tested).
#[inline]
fn sin_cos_small(x: f32) -> (f32, f32) {
    let z = x * x;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place of f32 (at the exact value) between `a` and `b`.
    fn ulps(a: f32, b: f64) -> f64 {
        let exponent = if b == 0.0 {
            -149
        } else {
            (b.abs().log2().floor() as i32 - 23).max(-149)
        };
        (f64::from(a) - b).abs() / 2f64.powi(exponent)
    }

    #[test]
    fn the_small_sine_and_cosine_are_within_two_ulp() {
        let mut worst = (0.0f64, 0.0f64);
        let n = 200_000;
        for k in 0..=n {
            let x =
                -core::f32::consts::FRAC_PI_4 + core::f32::consts::FRAC_PI_2 * k as f32 / n as f32;
            let (s, c) = x.sin_cos_portable();
            let xd = f64::from(x);
            worst.0 = worst.0.max(ulps(s, xd.sin()));
            worst.1 = worst.1.max(ulps(c, xd.cos()));
        }
        for x in [0.0f32, 1e-30, -1e-30, 1e-7, 3e-4, -3e-4] {
            let (s, c) = x.sin_cos_portable();
            worst.0 = worst.0.max(ulps(s, f64::from(x).sin()));
            worst.1 = worst.1.max(ulps(c, f64::from(x).cos()));
        }
        std::println!(
            "sin within {:.2} ulp, cos within {:.2} ulp",
            worst.0,
            worst.1
        );
        assert!(worst.0 <= 2.0 && worst.1 <= 2.0, "{worst:?}");
        // Beyond pi/4 the libm crate's, as before.
        assert_eq!(
            2.0f32.sin_cos_portable(),
            (libm_math::sinf(2.0), libm_math::cosf(2.0))
        );
    }
}
