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
        } else if (-REDUCED..=REDUCED).contains(&self) {
            sin_cos_reduced(self)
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
        if (-0.5..=0.5).contains(&self) {
            libm_math::asinf(self)
        } else {
            asin_large(self)
        }
    }
    fn atan2_portable(self, x: Self) -> Self {
        // The libm crate's atan2f computes in f32 alone.
        libm_math::atan2f(self, x)
    }
}

/// |x| up to which sine and cosine reduce by [`sin_cos_reduced`], rad (k |pi/2| products exact).
const REDUCED: f32 = 1000.0;

/// sin and cos of `x` (|x| up to [`REDUCED`]) in f32 alone: x - k pi/2 by Cody and Waite's
/// three-part pi/2 (its first two parts short enough that k times them is exact), the small
/// polynomials on the rest, the quadrant k mod 4 by swapping and negating (libm's sinf and
/// cosf reduce and evaluate in f64, software on a Cortex-M4).
#[inline]
fn sin_cos_reduced(x: f32) -> (f32, f32) {
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    let t = x * core::f32::consts::FRAC_2_PI;
    let k = (t + if t < 0.0 { -0.5 } else { 0.5 }) as i32;
    let kf = k as f32;
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let (s, c) = sin_cos_small(r);
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// asin of `x`, 0.5 < |x| <= 1, in f32 alone (FreeBSD's e_asinf.c before it moved to
/// double, with its ten-coefficient R; within 2.8 ulp, tested): pi/2 - 2 asin(sqrt((1 - |x|) / 2)), the square root split into a short head and
/// its remainder where |x| <= 0.975 so that the subtraction keeps its bits; NaN beyond 1.
fn asin_large(x: f32) -> f32 {
    const PIO2_HI: f32 = f32::from_bits(0x3fc9_0fda);
    const PIO2_LO: f32 = f32::from_bits(0x33a2_2168);
    const PIO4_HI: f32 = f32::from_bits(0x3f49_0fdb);
    let a = if x < 0.0 { -x } else { x };
    if a >= 1.0 {
        return if a == 1.0 {
            if x < 0.0 {
                -PIO2_HI - PIO2_LO
            } else {
                PIO2_HI + PIO2_LO
            }
        } else {
            f32::NAN
        };
    }
    let t = (1.0 - a) * 0.5;
    // R(t) = p / q, the rational approximation of (asin(sqrt t) - sqrt t) / t^1.5.
    let p = t
        * (1.666_666_7e-1
            + t * (-3.255_658_1e-1
                + t * (2.012_125_3e-1
                    + t * (-4.005_553_6e-2 + t * (7.915_35e-4 + t * 3.479_331e-5)))));
    let q = 1.0 + t * (-2.403_395 + t * (2.020_945_8 + t * (-6.882_84e-1 + t * 7.703_815_4e-2)));
    let s = t.sqrt_exact();
    let y = if a >= 0.975 {
        PIO2_HI - (2.0 * (s + s * (p / q)) - PIO2_LO)
    } else {
        let head = f32::from_bits(s.to_bits() & 0xffff_f000);
        let c = (t - head * head) / (s + head);
        let r = p / q;
        let p = 2.0 * s * r - (PIO2_LO - 2.0 * c);
        let q = PIO4_HI - 2.0 * head;
        PIO4_HI - (p - q)
    };
    if x < 0.0 { -y } else { y }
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
    }

    #[test]
    fn the_reduced_sine_and_cosine_and_the_arcsine_are_within_a_few_ulp_of_the_exact() {
        // Beyond pi/4 up to 1000 rad: within 2 ulp of the value, or 2 ulp of 1 (1.2e-7) where
        // the value is near zero (the reduced argument carries the rounding of x itself).
        let mut worst = (0.0f64, 0.0f64);
        let n = 400_000;
        for k in 0..=n {
            let x = -1000.0 + 2000.0 * k as f32 / n as f32;
            let (s, c) = x.sin_cos_portable();
            let xd = f64::from(x);
            let off = |got: f32, want: f64| {
                ulps(got, want).min((f64::from(got) - want).abs() / 2f64.powi(-23))
            };
            worst.0 = worst.0.max(off(s, xd.sin()));
            worst.1 = worst.1.max(off(c, xd.cos()));
        }
        std::println!(
            "reduced: sin within {:.2}, cos within {:.2} ulp",
            worst.0,
            worst.1
        );
        assert!(worst.0 <= 2.0 && worst.1 <= 2.0, "{worst:?}");
        let mut asin = 0.0f64;
        for k in 0..=200_000 {
            let x = -1.0 + 2.0 * k as f32 / 200_000.0;
            asin = asin.max(ulps(x.asin_portable(), f64::from(x).asin()));
        }
        // Measured: 2.74 ulp, near |x| = 0.5 where f32 alone subtracts two close terms (libm's
        // asinf, in f64 there, is within 1).
        std::println!("asin within {asin:.2} ulp");
        assert!(asin <= 3.0, "{asin}");
        assert!(1.5f32.asin_portable().is_nan() && f32::NAN.asin_portable().is_nan());
        assert_eq!((-1.0f32).asin_portable(), -core::f32::consts::FRAC_PI_2);
        // Beyond the reduction's range, the libm crate's.
        assert_eq!(
            2000.0f32.sin_cos_portable(),
            (libm_math::sinf(2000.0), libm_math::cosf(2000.0))
        );
    }
}
