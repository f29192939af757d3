//! Dense factorisations of `spacemanip`'s hot paths, each written once: `L D Lᵀ` of Gram
//! matrices `B̂B̂ᵀ` with the pivot ratio of a rank test ([`ldl`], [`solve_spd`] at a fixed
//! size), Cholesky `L Lᵀ` of mass matrices ([`cholesky`]), and Gaussian elimination for the
//! determinant that tests the task Jacobian ([`determinant_and_bound`], [`determinant6`]).
//!
//! The run-time-size kernels work on column-major slices (nalgebra's storage) and are
//! compiled per size for `n ≤ 16` ([`at_fixed_size!`]), with the same operations in the same
//! order at every size. They allocate nothing. (The stepper's LU of its iteration matrix,
//! which follows the loop's block structure, and the multibody model's sparse `Lᵀ D L`,
//! which follows the tree's, live with their structures: `spacemanip-sim`'s `KinematicLu`,
//! `spacemanip-model`'s `ltdl_factor`.)

use nalgebra::{SMatrix, SVector};

/// A 6 × 6 matrix (the paper's extended Jacobian).
type Mat6 = SMatrix<f64, 6, 6>;

/// The largest size compiled on its own ([`at_fixed_size!`]; the stepper's fixed-size
/// kernels of its iteration matrix stop at the same size).
pub const FIXED_SIZE_MAX: usize = 16;

/// Calls `$kernel($n, args…)` with `$n` a literal for `1 ≤ n ≤` [`FIXED_SIZE_MAX`] (the
/// sizes of the robots here: each arm is the kernel, an `#[inline(always)]` function of the
/// size, compiled for its size with its loops' trip counts known) and with the run-time `n`
/// above. The
/// operations and their order do not depend on the arm: the results are the same bits.
#[macro_export]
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

/// Solves `A x = b` for a symmetric positive definite `A` (only its lower triangle is read)
/// by the square-root-free Cholesky factorisation `A = L D Lᵀ` (`L` unit lower, `D`
/// diagonal); `None` if a pivot `D_jj` is not `> 0` (including NaN), i.e. exactly when the
/// classic `L Lᵀ` factorisation fails (`D_jj` is the square of its pivot). For the small
/// fixed sizes of the hot path this is several times cheaper than the general
/// factorisation object, and it keeps the `K` square roots off the critical path.
pub fn solve_spd<const K: usize>(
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

/// A matrix as row-major arrays (for the kernels on arrays).
pub fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> [[f64; C]; R] {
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
/// non-finite pivot, with partial pivoting (`determinant_pivoted`).
#[inline]
pub fn determinant6(a: &Mat6) -> f64 {
    determinant_of_rows(rows(a))
}

/// [`determinant6`] of the matrix whose rows are `m`.
#[inline(always)]
fn determinant_of_rows(rows: [[f64; 6]; 6]) -> f64 {
    let mut m = rows;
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
        determinant_pivoted(rows)
    }
}

/// Step `K` of [`determinant6`]'s elimination without row exchanges: multiplies `det` by the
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

/// `det A` by Gaussian elimination with partial pivoting (`m`: the rows of `A`).
fn determinant_pivoted(mut m: [[f64; 6]; 6]) -> f64 {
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

/// `(det A, Π_i ‖row_i‖)` of the `n × n` matrix `a` (column-major): the determinant by
/// [`determinant6`] at `n = 6`, otherwise by Gaussian elimination with partial pivoting on a
/// copy in `work` (`n²`), compiled per size for `n ≤ 16`; and Hadamard's bound, formed as
/// one square root of the product of the squared row norms (no overflow or underflow for
/// matrices within 1e±25 of unit scale).
///
/// # Panics
/// If `a` or `work` has fewer than `n²` entries.
pub fn determinant_and_bound(n: usize, a: &[f64], work: &mut [f64]) -> (f64, f64) {
    if n == 6 {
        // The straight-line kernel of the paper's 6 × 6 Jacobian, on its rows.
        let a = &a[..36];
        let m: [[f64; 6]; 6] = std::array::from_fn(|r| std::array::from_fn(|c| a[c * 6 + r]));
        return (determinant_of_rows(m), hadamard_bound(6, a));
    }
    at_fixed_size!(n, determinant_and_bound_kernel(a, work))
}

/// `Π_i ‖row_i‖` of the `n × n` matrix `a` (column-major), as one square root of the product
/// of the squared row norms.
#[inline(always)]
fn hadamard_bound(n: usize, a: &[f64]) -> f64 {
    (0..n)
        .map(|r| a[r..].iter().step_by(n).map(|x| x * x).sum::<f64>())
        .product::<f64>()
        .sqrt()
}

#[inline(always)]
fn determinant_and_bound_kernel(n: usize, a: &[f64], m: &mut [f64]) -> (f64, f64) {
    let (a, m) = (&a[..n * n], &mut m[..n * n]);
    let hadamard = hadamard_bound(n, a);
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

/// Cholesky `M = L Lᵀ` of the lower triangle of the `n × n` matrix `m` (column-major),
/// stored as `U = Lᵀ` in the upper triangle of `u` (column `i` of `U` is row `i` of `L`, so
/// that every product of the factorisation and of the forward substitution runs down
/// contiguous columns); false if `M` is not positive definite. The operations and their
/// order are Cholesky–Banachiewicz's.
pub fn cholesky(n: usize, m: &[f64], u: &mut [f64]) -> bool {
    at_fixed_size!(n, cholesky_kernel(m, u))
}

/// [`cholesky`] at one size.
#[inline(always)]
fn cholesky_kernel(n: usize, m: &[f64], u: &mut [f64]) -> bool {
    let (m, u) = (&m[..n * n], &mut u[..n * n]);
    for j in 0..n {
        let (done, rest) = u.split_at_mut((j + 1) * n);
        let l_j = &mut done[j * n..];
        let mut d = m[j * n + j];
        for &l in &l_j[..j] {
            d -= l * l;
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        l_j[j] = d;
        let l_j = &l_j[..j];
        for (i, l_i) in (j + 1..n).zip(rest.chunks_exact_mut(n)) {
            let mut s = m[j * n + i];
            for (&a, &b) in l_i[..j].iter().zip(l_j) {
                s -= a * b;
            }
            l_i[j] = s / d;
        }
    }
    true
}

/// `x ← M⁻¹ x` (`n` entries) by the factor `U = Lᵀ` of [`cholesky`] (`n × n`,
/// column-major): two triangular solves.
pub fn cholesky_solve(n: usize, u: &[f64], x: &mut [f64]) {
    at_fixed_size!(n, cholesky_solve_kernel(u, x));
}

#[inline(always)]
fn cholesky_solve_kernel(n: usize, u: &[f64], x: &mut [f64]) {
    let (u, x) = (&u[..n * n], &mut x[..n]);
    // L y = b: row i of L is column i of U.
    for (i, l_i) in u.chunks_exact(n).enumerate() {
        let (done, rest) = x.split_at_mut(i);
        let mut s = rest[0];
        for (&l, &xk) in l_i[..i].iter().zip(done.iter()) {
            s -= l * xk;
        }
        rest[0] = s / l_i[i];
    }
    // Lᵀ x = y: column i of L is row i of U.
    for i in (0..n).rev() {
        let (head, tail) = x.split_at_mut(i + 1);
        let mut s = head[i];
        let column = u.get((i + 1) * n + i..).unwrap_or_default();
        for (&l, &xk) in column.iter().step_by(n).zip(tail.iter()) {
            s -= l * xk;
        }
        head[i] = s / u[i * n + i];
    }
}

/// The square-root-free Cholesky factorisation `G = L D Lᵀ` of the symmetric `n × n` matrix
/// whose lower triangle is in `a` (column-major; a Gram matrix `B̂B̂ᵀ`, [`gram_lower`]), in
/// place: on return `L` (unit lower) strictly below the diagonal, `L D` above it, and
/// `1/D_jj` in `inv_d` (`n`). Returns the ratio of the smallest to the largest pivot `D_jj`
/// (about `λ_min/λ_max`, for a rank test), or `None` if a pivot is not `> 0` (including NaN):
/// `G` is not positive definite.
pub fn ldl(n: usize, a: &mut [f64], inv_d: &mut [f64]) -> Option<f64> {
    at_fixed_size!(n, ldl_kernel(a, inv_d))
}

#[inline(always)]
fn ldl_kernel(n: usize, g: &mut [f64], inv_d: &mut [f64]) -> Option<f64> {
    let (g, inv_d) = (&mut g[..n * n], &mut inv_d[..n]);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..n {
        let mut d = g[j * n + j];
        for k in 0..j {
            d -= g[k * n + j] * g[j * n + k];
        }
        if !(d > 0.0) {
            return None;
        }
        lo = lo.min(d);
        hi = hi.max(d);
        inv_d[j] = 1.0 / d;
        for i in j + 1..n {
            let mut acc = g[j * n + i];
            for k in 0..j {
                acc -= g[k * n + i] * g[j * n + k];
            }
            g[i * n + j] = acc;
            g[j * n + i] = acc * inv_d[j];
        }
    }
    Some(lo / hi)
}

/// `x ← G⁻¹ x` (`n` entries) with the factors of [`ldl`]: forward substitution, scaling and
/// back substitution.
pub fn ldl_solve(n: usize, ldl: &[f64], inv_d: &[f64], x: &mut [f64]) {
    at_fixed_size!(n, ldl_solve_kernel(ldl, inv_d, x));
}

#[inline(always)]
fn ldl_solve_kernel(n: usize, ldl: &[f64], inv_d: &[f64], x: &mut [f64]) {
    let (ldl, inv_d, x) = (&ldl[..n * n], &inv_d[..n], &mut x[..n]);
    for i in 0..n {
        let mut acc = x[i];
        for k in 0..i {
            acc -= ldl[k * n + i] * x[k];
        }
        x[i] = acc;
    }
    for i in (0..n).rev() {
        let mut acc = x[i] * inv_d[i];
        for k in i + 1..n {
            acc -= ldl[i * n + k] * x[k];
        }
        x[i] = acc;
    }
}

/// The lower triangle of the Gram matrix `B Bᵀ` of the `n × m` matrix `b` into `g` (`n × n`,
/// both column-major): each entry a dot product of two rows of `b`, summed from the first
/// column on; the strict upper triangle is not written.
pub fn gram_lower(n: usize, m: usize, b: &[f64], g: &mut [f64]) {
    let (b, g) = (&b[..n * m], &mut g[..n * n]);
    for i in 0..n {
        for j in 0..=i {
            let mut acc = 0.0;
            for k in 0..m {
                acc += b[k * n + i] * b[k * n + j];
            }
            g[j * n + i] = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    type Vec6 = SVector<f64, 6>;

    #[test]
    fn determinant_matches_nalgebra() {
        let a = Mat6::from_fn(|r, c| (((r * 6 + c) * (r + 2 * c + 1)) as f64 * 0.37).sin());
        assert!((determinant6(&a) - a.determinant()).abs() < 1e-13 * a.determinant().abs());
        assert!(
            (determinant_pivoted(rows(&a)) - a.determinant()).abs() < 1e-13 * a.determinant().abs()
        );
        // Diagonally dominant (no exchange: the first path), and with a zero leading pivot
        // (the second), and with a NaN.
        let d = a + Mat6::identity() * 10.0;
        assert!((determinant6(&d) - d.determinant()).abs() < 1e-13 * d.determinant().abs());
        let mut z = d;
        z[(0, 0)] = 0.0;
        assert!((determinant6(&z) - z.determinant()).abs() < 1e-13 * z.determinant().abs());
        z[(2, 3)] = f64::NAN;
        assert!(determinant6(&z).is_nan());
        let mut singular = a;
        let r0 = singular.row(0).into_owned();
        singular.set_row(3, &(r0 * 2.0));
        assert!(determinant6(&singular).abs() < 1e-14);
        assert_eq!(determinant6(&Mat6::zeros()), 0.0);
    }

    #[test]
    fn solve_spd_matches_nalgebra_and_rejects_indefinite() {
        let r = Mat6::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.61).sin());
        let a = r * r.transpose() + Mat6::identity() * 0.1;
        let b = Vec6::from_fn(|i, _| i as f64 - 2.5);
        let x = solve_spd(&a, &b).unwrap();
        let want = a.cholesky().unwrap().solve(&b);
        assert!((x - want).amax() < 1e-12 * want.amax(), "{x} vs {want}");
        assert!((a * x - b).amax() < 1e-12);
        let mut indefinite = a;
        indefinite[(3, 3)] = -1.0;
        assert!(solve_spd(&indefinite, &b).is_none());
        assert!(solve_spd(&(a * f64::NAN), &b).is_none());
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

    /// The Cholesky kernels at the sizes compiled for (≤ 16) and past them agree with
    /// nalgebra's factorisation, and refuse a matrix that is not positive definite.
    #[test]
    fn cholesky_kernels_solve_at_every_size() {
        for n in [1, 2, 6, 9, 13, 16, 17, 21] {
            let r = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3 + n) as f64 * 0.61).sin());
            let m = &r * r.transpose() + DMatrix::identity(n, n) * 0.1;
            let b = DVector::from_fn(n, |i, _| i as f64 - 2.5);
            let mut u = vec![0.0; n * n];
            assert!(cholesky(n, m.as_slice(), &mut u), "n = {n}");
            let mut x = b.clone();
            cholesky_solve(n, &u, x.as_mut_slice());
            let want = m.clone().cholesky().expect("positive definite").solve(&b);
            assert!(
                (&x - &want).amax() < 1e-10 * want.amax(),
                "n = {n}: {x} vs {want}"
            );
            let mut indefinite = m.clone();
            indefinite[(n - 1, n - 1)] = -1.0;
            assert!(!cholesky(n, indefinite.as_slice(), &mut u), "n = {n}");
        }
    }

    /// `ldl` and `ldl_solve` on a Gram matrix at every size: `G⁻¹ y` as nalgebra's, the pivot
    /// ratio that of `D`, and `None` for a matrix that is not positive definite.
    #[test]
    fn ldl_solves_gram_matrices_at_every_size() {
        for n in [1, 3, 6, 9, 16, 17] {
            let m = n + 4;
            let b = DMatrix::from_fn(n, m, |i, j| {
                (((i * m + j) * (i + 2 * j + 1)) as f64 * 0.37).sin()
            });
            let mut g = vec![0.0; n * n];
            gram_lower(n, m, b.as_slice(), &mut g);
            let full = &b * b.transpose();
            for j in 0..n {
                for i in j..n {
                    assert!(
                        (g[j * n + i] - full[(i, j)]).abs() < 1e-14 * full.amax(),
                        "n = {n}: ({i}, {j})"
                    );
                }
            }
            let y = DVector::from_fn(n, |i, _| 1.0 - i as f64);
            let mut inv_d = vec![0.0; n];
            let ratio = ldl(n, &mut g, &mut inv_d).expect("positive definite");
            let mut x = y.clone();
            ldl_solve(n, &g, &inv_d, x.as_mut_slice());
            let want = full
                .clone()
                .cholesky()
                .expect("positive definite")
                .solve(&y);
            assert!(
                (&x - &want).amax() < 1e-9 * want.amax(),
                "n = {n}: {x} vs {want}"
            );
            let d: Vec<f64> = inv_d.iter().map(|v| 1.0 / v).collect();
            let (lo, hi) = d
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
            assert_eq!(ratio, lo / hi, "n = {n}");
            let mut indefinite = full.clone();
            indefinite[(n - 1, n - 1)] = -1.0;
            assert_eq!(
                ldl(n, indefinite.as_mut_slice(), &mut inv_d),
                None,
                "n = {n}"
            );
        }
    }
}
