//! Fixed-size linear-algebra aliases and kernels of the hot path (no allocation).

use nalgebra::{SMatrix, SVector};

/// Calls `$kernel($n, args…)` with `$n` a literal for `1 ≤ n ≤ 16` (the sizes of the robots
/// here: each arm is the kernel compiled for its size, its loops' trip counts known), and
/// with the run-time `n` above.
macro_rules! at_fixed_size {
    ($n:expr, $kernel:ident($($arg:expr),*)) => {
        match $n {
            1 => $kernel(1, $($arg),*),
            2 => $kernel(2, $($arg),*),
            3 => $kernel(3, $($arg),*),
            4 => $kernel(4, $($arg),*),
            5 => $kernel(5, $($arg),*),
            6 => $kernel(6, $($arg),*),
            7 => $kernel(7, $($arg),*),
            8 => $kernel(8, $($arg),*),
            9 => $kernel(9, $($arg),*),
            10 => $kernel(10, $($arg),*),
            11 => $kernel(11, $($arg),*),
            12 => $kernel(12, $($arg),*),
            13 => $kernel(13, $($arg),*),
            14 => $kernel(14, $($arg),*),
            15 => $kernel(15, $($arg),*),
            16 => $kernel(16, $($arg),*),
            n => $kernel(n, $($arg),*),
        }
    };
}
pub(crate) use at_fixed_size;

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

/// Solves `A x = b` for a symmetric positive definite `A` (only its lower triangle is read)
/// by the square-root-free Cholesky factorisation `A = L D Lᵀ` (`L` unit lower, `D`
/// diagonal); `None` if a pivot `D_jj` is not `> 0` (including NaN), i.e. exactly when the
/// classic `L Lᵀ` factorisation fails (`D_jj` is the square of its pivot). For the small
/// fixed sizes of the hot path this is several times cheaper than the general
/// factorisation object, and it keeps the `K` square roots off the critical path.
pub fn cholesky_solve<const K: usize>(
    a: &SMatrix<f64, K, K>,
    b: &SVector<f64, K>,
) -> Option<SVector<f64, K>> {
    // One array: l[i][k] = L_ik below the diagonal, l[k][i] = L_ik D_kk above it (kept to
    // save a multiplication). Every loop runs over the full constant range `0..K` with the
    // triangle selected by a comparison of loop indices: once the compiler unrolls them all
    // (it does for the sizes used here), the comparisons fold away and no loop is left.
    let mut l = [[0.0; K]; K];
    let mut inv_d = [0.0; K];
    for j in 0..K {
        let mut d = a[(j, j)];
        for k in 0..K {
            if k < j {
                d -= l[j][k] * l[k][j];
            }
        }
        if !(d > 0.0) {
            return None;
        }
        inv_d[j] = 1.0 / d;
        for i in 0..K {
            if i > j {
                let mut s = a[(i, j)];
                for k in 0..K {
                    if k < j {
                        s -= l[i][k] * l[k][j];
                    }
                }
                l[j][i] = s;
                l[i][j] = s * inv_d[j];
            }
        }
    }
    // L y = b, then D Lᵀ x = y.
    let mut x = [0.0; K];
    for i in 0..K {
        let mut s = b[i];
        for k in 0..K {
            if k < i {
                s -= l[i][k] * x[k];
            }
        }
        x[i] = s;
    }
    for r in 0..K {
        let i = K - 1 - r;
        let mut s = x[i] * inv_d[i];
        // The unknowns found last are subtracted last (in both sweeps), so that each new
        // one waits for a single multiply-subtract, not for the whole sum.
        for rk in 0..K {
            let k = K - 1 - rk;
            if k > i {
                s -= l[k][i] * x[k];
            }
        }
        x[i] = s;
    }
    Some(SVector::from(x))
}

/// A matrix as row-major arrays.
pub(crate) fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> [[f64; C]; R] {
    let mut a = [[0.0; C]; R];
    for i in 0..R {
        for j in 0..C {
            a[i][j] = m[(i, j)];
        }
    }
    a
}

/// `det A` by Gaussian elimination on an array (the hot path's per-step health check;
/// nalgebra's general LU object costs several times more).
///
/// First without row exchanges, accepted if every pivot is at least a tenth of the largest
/// entry below it in its column (threshold pivoting with `u = 0.1`: the growth per step is
/// bounded by `1 + 1/u`, ample for a singularity test); otherwise, and for a zero or
/// non-finite pivot, with partial pivoting ([`determinant_pivoted`]).
pub fn determinant(a: &Mat6) -> f64 {
    let mut m = rows(a);
    let (mut det, mut accepted) = (1.0, true);
    eliminate::<0>(&mut m, &mut det, &mut accepted);
    eliminate::<1>(&mut m, &mut det, &mut accepted);
    eliminate::<2>(&mut m, &mut det, &mut accepted);
    eliminate::<3>(&mut m, &mut det, &mut accepted);
    eliminate::<4>(&mut m, &mut det, &mut accepted);
    eliminate::<5>(&mut m, &mut det, &mut accepted);
    if accepted {
        det
    } else {
        determinant_pivoted(a)
    }
}

/// Step `K` of [`determinant`]'s elimination without row exchanges: multiplies `det` by the
/// pivot, clears `accepted` if threshold pivoting rejects it (false for a zero or NaN
/// pivot), and updates the trailing block. A constant `K` makes every loop a fixed range,
/// so the six steps are straight-line code; after a rejected pivot the rest is discarded.
#[inline(always)]
fn eliminate<const K: usize>(m: &mut [[f64; 6]; 6], det: &mut f64, accepted: &mut bool) {
    let pivot_row = m[K];
    let pivot = pivot_row[K];
    let mut below = 0.0f64;
    for row in &m[K + 1..] {
        below = below.max(row[K].abs());
    }
    *accepted &= pivot.abs() >= 0.1 * below && pivot != 0.0;
    *det *= pivot;
    let inv = 1.0 / pivot;
    for row in &mut m[K + 1..] {
        let f = row[K] * inv;
        for c in K + 1..6 {
            row[c] -= f * pivot_row[c];
        }
    }
}

/// `det A` by Gaussian elimination with partial pivoting.
fn determinant_pivoted(a: &Mat6) -> f64 {
    let mut m = rows(a);
    let mut det = 1.0;
    for k in 0..6 {
        let p = (k..6)
            .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
            .unwrap_or(k);
        if m[p][k] == 0.0 {
            return 0.0;
        }
        if p != k {
            m.swap(p, k);
            det = -det;
        }
        let pivot = m[k][k];
        det *= pivot;
        let inv = 1.0 / pivot;
        let (top, bottom) = m.split_at_mut(k + 1);
        for row in bottom.iter_mut() {
            let f = row[k] * inv;
            for c in k + 1..6 {
                row[c] -= f * top[k][c];
            }
        }
    }
    det
}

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

/// `(|det A|, Π_i ‖row_i‖)` of the `n × n` matrix `a` (column-major): the determinant by
/// Gaussian elimination with partial pivoting on a copy in `work` (`n²`), and Hadamard's
/// bound, formed as one square root of the product of the squared row norms (no overflow
/// or underflow for matrices within 1e±25 of unit scale). Compiled per size for
/// `n ≤ 16`.
///
/// # Panics
/// If `a` or `work` has fewer than `n²` entries.
pub fn determinant_and_bound(n: usize, a: &[f64], work: &mut [f64]) -> (f64, f64) {
    at_fixed_size!(n, determinant_and_bound_kernel(a, work))
}

#[inline(always)]
fn determinant_and_bound_kernel(n: usize, a: &[f64], m: &mut [f64]) -> (f64, f64) {
    let (a, m) = (&a[..n * n], &mut m[..n * n]);
    let hadamard = (0..n)
        .map(|r| a[r..].iter().step_by(n).map(|x| x * x).sum::<f64>())
        .product::<f64>()
        .sqrt();
    m.copy_from_slice(a);
    let mut det = 1.0;
    for k in 0..n {
        let column = &m[k * n..(k + 1) * n];
        let p = (k..n)
            .max_by(|&i, &j| column[i].abs().total_cmp(&column[j].abs()))
            .unwrap_or(k);
        if column[p] == 0.0 {
            return (0.0, hadamard);
        }
        if p != k {
            // The columns before k are not read again.
            for col in m[k * n..].chunks_exact_mut(n) {
                col.swap(p, k);
            }
            det = -det;
        }
        let (done, rest) = m.split_at_mut((k + 1) * n);
        let column = &mut done[k * n..];
        let pivot = column[k];
        det *= pivot;
        // The multipliers m_rk / pivot, once each, in place of column k's lower part.
        for f in &mut column[k + 1..] {
            *f /= pivot;
        }
        for col in rest.chunks_exact_mut(n) {
            let mkc = col[k];
            for (x, &f) in col[k + 1..].iter_mut().zip(&column[k + 1..]) {
                *x -= f * mkc;
            }
        }
    }
    (det, hadamard)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn determinant_matches_nalgebra() {
        let a = Mat6::from_fn(|r, c| (((r * 6 + c) * (r + 2 * c + 1)) as f64 * 0.37).sin());
        assert!((determinant(&a) - a.determinant()).abs() < 1e-13 * a.determinant().abs());
        assert!((determinant_pivoted(&a) - a.determinant()).abs() < 1e-13 * a.determinant().abs());
        // Diagonally dominant (no exchange: the first path), and with a zero leading pivot
        // (the second), and with a NaN.
        let d = a + Mat6::identity() * 10.0;
        assert!((determinant(&d) - d.determinant()).abs() < 1e-13 * d.determinant().abs());
        let mut z = d;
        z[(0, 0)] = 0.0;
        assert!((determinant(&z) - z.determinant()).abs() < 1e-13 * z.determinant().abs());
        z[(2, 3)] = f64::NAN;
        assert!(determinant(&z).is_nan());
        let mut singular = a;
        let r0 = singular.row(0).into_owned();
        singular.set_row(3, &(r0 * 2.0));
        assert!(determinant(&singular).abs() < 1e-14);
        assert_eq!(determinant(&Mat6::zeros()), 0.0);
    }

    #[test]
    fn cholesky_solve_matches_nalgebra_and_rejects_indefinite() {
        let r = Mat6::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.61).sin());
        let a = r * r.transpose() + Mat6::identity() * 0.1;
        let b = Vec6::from_fn(|i, _| i as f64 - 2.5);
        let x = cholesky_solve(&a, &b).unwrap();
        let want = a.cholesky().unwrap().solve(&b);
        assert!((x - want).amax() < 1e-12 * want.amax(), "{x} vs {want}");
        assert!((a * x - b).amax() < 1e-12);
        let mut indefinite = a;
        indefinite[(3, 3)] = -1.0;
        assert!(cholesky_solve(&indefinite, &b).is_none());
        assert!(cholesky_solve(&(a * f64::NAN), &b).is_none());
    }

    #[test]
    fn determinant_and_bound_match_nalgebra_at_every_size() {
        for n in [1, 2, 6, 9, 16, 17] {
            let a = nalgebra::DMatrix::from_fn(n, n, |r, c| {
                (((r * n + c) * (r + 2 * c + 1)) as f64 * 0.37).sin()
            });
            let mut work = vec![0.0; n * n];
            let (det, bound) = determinant_and_bound(n, a.as_slice(), &mut work);
            let want = a.determinant();
            assert!(
                (det - want).abs() <= 1e-11 * want.abs(),
                "n = {n}: {det} vs {want}"
            );
            let hadamard: f64 = a.row_iter().map(|r| r.norm()).product();
            assert!((bound - hadamard).abs() <= 1e-12 * hadamard, "n = {n}");
            let mut singular = a.clone();
            singular.column_mut(n - 1).fill(0.0);
            assert_eq!(
                determinant_and_bound(n, singular.as_slice(), &mut work).0,
                0.0
            );
        }
    }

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
