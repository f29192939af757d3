//! Fixed-size linear-algebra aliases and kernels of the hot path (no allocation).

use nalgebra::{SMatrix, SVector};

/// Number of generalised coordinates, `n = 6`: `q = (x_c, y_c, θ, y1, y2, y3)`.
pub const N: usize = 6;
/// Number of controls, `m = 11`: eight thruster forces and three joint torques.
pub const M: usize = 11;

/// A 2-vector (planar position, velocity or force).
pub type Vec2 = SVector<f64, 2>;
/// A vector of generalised coordinates or forces, dimension `n = 6`.
pub type Vec6 = SVector<f64, N>;
/// A control vector, dimension `m = 11`.
pub type Vec11 = SVector<f64, M>;
/// An `n × n` matrix (mass matrix, extended Jacobian).
pub type Mat6 = SMatrix<f64, N, N>;
/// The `n × m` control matrix `B(q)`.
pub type Mat6x11 = SMatrix<f64, N, M>;
/// A `2 × n` point Jacobian.
pub type Mat2x6 = SMatrix<f64, 2, N>;

/// `(sin x, cos x)`, within one ulp of the exact values (not always correctly rounded), for
/// the hot path: about a third of the cost of the C library's `sincos` (one argument
/// reduction and two short polynomials, no call), and the same bits on every platform.
///
/// The method is fdlibm's (Sun Microsystems, 1993; FreeBSD `k_sin.c`, `k_cos.c`,
/// `e_rem_pio2.c`): `x = n π/2 + y`, `|y| ≤ π/4`, with `n π/2` subtracted in two rounds of a
/// 33 + 33-bit split of `π/2` plus a 53-bit tail (good to about 119 bits, so `y` keeps full
/// precision even next to a multiple of `π/2`), then the minimax kernels for `sin` and
/// `cos` on `[−π/4, π/4]` with the reduction's tail as a correction. Arguments with
/// `|x| > 10⁵` (and NaN, ±∞) go to [`f64::sin_cos`].
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ([s], [c]) = sin_cos_lanes([x]);
    (s, c)
}

/// [`sin_cos`] of `L` arguments at once, bit for bit the same per lane: branch-free in the
/// lanes (the quadrant picks and signs the kernels' results by bit masks), so the compiler
/// evaluates the lanes side by side in vector registers. One branch for all lanes sends
/// the set to [`f64::sin_cos`] lane by lane if any argument is beyond the fast path.
#[inline]
pub fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> ([f64; L], [f64; L]) {
    const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17; // first 33 bits of π/2
    const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11; // next 33 bits
    const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21; // π/2 − PIO2_1 − PIO2_2
    // 1.5 · 2⁵²: adding it rounds to the nearest integer n (|n| < 2⁵¹), which then sits in
    // the low bits of the sum (two's complement modulo 2⁵¹); subtracting it again gives n.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let (mut sin, mut cos) = ([0.0; L], [0.0; L]);
    if !x.iter().all(|v| v.abs() <= 1e5) {
        for i in 0..L {
            (sin[i], cos[i]) = x[i].sin_cos();
        }
        return (sin, cos);
    }
    for i in 0..L {
        let shifted = x[i] * INV_PIO2 + ROUND;
        let fn_ = shifted - ROUND;
        let n = shifted.to_bits();
        // r − w = x − n π/2 in two rounds (fdlibm's medium case); fn_ · PIO2_1 and
        // fn_ · PIO2_2 are exact (|n| < 2²⁰, 33-bit constants).
        let r0 = x[i] - fn_ * PIO2_1;
        let w0 = fn_ * PIO2_2;
        let r = r0 - w0;
        let w = fn_ * PIO2_2T - ((r0 - r) - w0);
        let y0 = r - w;
        let y1 = (r - y0) - w;
        let (s, c) = (kernel_sin(y0, y1).to_bits(), kernel_cos(y0, y1).to_bits());
        // n mod 4 = 0: (s, c); 1: (c, −s); 2: (−s, −c); 3: (−c, s).
        let odd = (n & 1).wrapping_neg();
        let (sin_bits, cos_bits) = ((c & odd) | (s & !odd), (s & odd) | (c & !odd));
        sin[i] = f64::from_bits(sin_bits ^ ((n & 2) << 62));
        cos[i] = f64::from_bits(cos_bits ^ ((n.wrapping_add(1) & 2) << 62));
    }
    (sin, cos)
}

/// `sin(x + y)` for `|x| ≤ π/4`, `|y|` below half an ulp of `x` (fdlibm `__kernel_sin`).
#[inline]
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// `cos(x + y)` for `|x| ≤ π/4`, `|y|` below half an ulp of `x` (fdlibm `__kernel_cos`,
/// FreeBSD's 2008 form).
#[inline]
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let one_minus = 1.0 - hz;
    one_minus + (((1.0 - one_minus) - hz) + (z * r - x * y))
}
#[cfg(test)]
mod tests {
    use super::*;

    /// `|a − b|` in units of the last place of `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        let ulp = f64::from_bits(b.abs().max(f64::MIN_POSITIVE).to_bits() + 1) - b.abs();
        (a - b).abs() / ulp
    }

    #[test]
    fn sin_cos_is_within_an_ulp_of_the_c_library() {
        // The C library's sin and cos are within an ulp of the exact values (glibc: correctly
        // rounded in practice); ours are too, so the two differ by at most one ulp.
        let mut worst: f64 = 0.0;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max(ulps(s, s0)).max(ulps(c, c0));
            assert!(
                ulps(s, s0) <= 1.0 && ulps(c, c0) <= 1.0,
                "x = {x:e}: ({s:e}, {c:e}) vs ({s0:e}, {c0:e})"
            );
        };
        // A dense sweep of the range the robot's angles live in, a sparse one up to the
        // fast path's limit, and the neighbourhoods of multiples of π/2 (where the reduction
        // cancels most digits) and of the limit.
        let mut x = -20.0;
        while x < 20.0 {
            check(x);
            x += 1.37e-4;
        }
        let mut x = 1e-300;
        while x < 1e5 {
            check(x);
            check(-x);
            x *= 1.01;
        }
        for k in 1..2000 {
            let m = k as f64 * std::f64::consts::FRAC_PI_2;
            for d in [-2, -1, 0, 1, 2] {
                check(f64::from_bits((m.to_bits() as i64 + d) as u64));
            }
        }
        for x in [
            0.0,
            -0.0,
            1e5,
            -1e5,
            1e5 + 1.0,
            3e7,
            f64::MIN_POSITIVE,
            5e-324,
        ] {
            check(x);
        }
        assert!(worst <= 1.0);
        // Beyond the fast path, and non-finite arguments, are the library's.
        assert_eq!(sin_cos(1e6), 1e6f64.sin_cos());
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn sin_cos_lanes_are_sin_cos_bit_for_bit() {
        let bits = |(s, c): (f64, f64)| (s.to_bits(), c.to_bits());
        let mut x = -7.3;
        while x < 7.3 {
            // Every quadrant in every lane, signed zeros among them.
            let lanes = [
                x,
                -0.5 * x,
                x + std::f64::consts::PI,
                if x < 0.0 { -0.0 } else { 0.0 },
            ];
            let (sin, cos) = sin_cos_lanes(lanes);
            for i in 0..4 {
                assert_eq!(
                    bits((sin[i], cos[i])),
                    bits(sin_cos(lanes[i])),
                    "x = {:e}",
                    lanes[i]
                );
            }
            x += 1.1e-3;
        }
        // One lane beyond the fast path sends all four to the library.
        let lanes = [0.3, 2e5, -1.0, f64::NAN];
        let (sin, cos) = sin_cos_lanes(lanes);
        for i in 0..3 {
            assert_eq!(bits((sin[i], cos[i])), bits(lanes[i].sin_cos()));
        }
        assert!(sin[3].is_nan() && cos[3].is_nan());
    }
}
