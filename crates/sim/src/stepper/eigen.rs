//! The eigenvalues of a real square matrix on buffers allocated once: nalgebra's own
//! algorithm (`Matrix::complex_eigenvalues`: scaling by the largest entry, Householder
//! reduction to upper Hessenberg form, the implicit double-shift QR iteration of Francis with
//! its deflation test, the 2 × 2 blocks with real eigenvalues split by a Givens rotation —
//! Golub & Van Loan, *Matrix Computations*, §7.4–7.5), the same operations in the same order,
//! written against nalgebra's public pieces so that nothing is allocated per call. nalgebra
//! allocates its workspace, its Hessenberg coefficients and its result on every call.

use std::cmp;

use nalgebra::allocator::Allocator;
use nalgebra::geometry::Reflection;
use nalgebra::linalg::givens::GivensRotation;
use nalgebra::linalg::householder;
use nalgebra::{
    Complex, Const, DMatrix, DVector, DefaultAllocator, Dim, Dyn, OMatrix, Unit, Vector2, Vector3,
};

/// The workspace of the eigenvalues of `n × n` matrices: the matrix being reduced (`T` of
/// the real Schur form `A = Q T Qᵀ`), the reflections' work vector, the Hessenberg
/// subdiagonal and the eigenvalues.
#[derive(Debug, Clone)]
pub(crate) struct Eigenvalues {
    t: DMatrix<f64>,
    work: DVector<f64>,
    subdiag: DVector<f64>,
    values: Vec<Complex<f64>>,
}

impl Eigenvalues {
    /// The buffers for `n × n` matrices.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            t: DMatrix::zeros(n, n),
            work: DVector::zeros(n),
            subdiag: DVector::zeros(n.saturating_sub(1)),
            values: Vec::with_capacity(n),
        }
    }

    /// The eigenvalues of `a` (`n × n`), equal bit for bit to `a.complex_eigenvalues()`
    /// (complex pairs next to each other), or `None` if the QR iteration has not converged
    /// after `max_niter` sweeps (nalgebra's own call never gives up).
    ///
    /// # Panics
    /// If `a` is not `n × n`.
    pub(crate) fn compute<D: Dim>(
        &mut self,
        a: &OMatrix<f64, D, D>,
        max_niter: usize,
    ) -> Option<&[Complex<f64>]>
    where
        DefaultAllocator: Allocator<D, D>,
    {
        let n = self.t.nrows();
        assert_eq!(a.shape(), (n, n), "Eigenvalues: an {n} × {n} matrix");
        // Both column-major: the same entries in the same places.
        self.t.as_mut_slice().copy_from_slice(a.as_slice());
        self.values.clear();
        if n == 0 {
            return Some(&self.values);
        }
        if n == 2 {
            decompose_2x2(&mut self.t);
        } else if n > 2 && !self.decompose(max_niter) {
            return None;
        }
        complex_eigenvalues(&self.t, &mut self.values);
        Some(&self.values)
    }

    /// nalgebra's `Schur::do_decompose` without `Q`, for `n > 2`: `false` if `max_niter`
    /// sweeps did not reduce `T`.
    fn decompose(&mut self, max_niter: usize) -> bool {
        let eps = f64::EPSILON;
        let Self {
            t, work, subdiag, ..
        } = self;
        let dim = t.nrows();
        let amax_m = t.camax();
        // A zero matrix stays as it is (unscaling it by 0 would give NaN).
        if amax_m != 0.0 {
            t.unscale_mut(amax_m);
        }
        // Hessenberg::new_with_workspace, then unpack_h.
        for ite in 0..dim - 1 {
            subdiag[ite] = householder::clear_column_unchecked(t, ite, 1, Some(&mut *work));
        }
        t.fill_lower_triangle(0.0, 2);
        t.view_mut((1, 0), (dim - 1, dim - 1))
            .set_partial_diagonal(subdiag.iter().map(|e| e.abs()));

        // Implicit double-shift QR method.
        let mut niter = 0;
        let (mut start, mut end) = delimit_subproblem(t, eps, dim - 1);
        while end != start {
            let subdim = end - start + 1;
            if subdim > 2 {
                let m = end - 1;
                let n = end;
                let h11 = t[(start, start)];
                let h12 = t[(start, start + 1)];
                let h21 = t[(start + 1, start)];
                let h22 = t[(start + 1, start + 1)];
                let h32 = t[(start + 2, start + 1)];
                let hnn = t[(n, n)];
                let hmm = t[(m, m)];
                let hnm = t[(n, m)];
                let hmn = t[(m, n)];
                let tra = hnn + hmm;
                let det = hnn * hmm - hnm * hmn;
                let mut axis = Vector3::new(
                    h11 * h11 + h12 * h21 - tra * h11 + det,
                    h21 * (h11 + h22 - tra),
                    h21 * h32,
                );
                for k in start..n - 1 {
                    let (norm, not_zero) = householder::reflection_axis_mut(&mut axis);
                    if not_zero {
                        if k > start {
                            t[(k, k - 1)] = norm;
                            t[(k + 1, k - 1)] = 0.0;
                            t[(k + 2, k - 1)] = 0.0;
                        }
                        let refl = Reflection::new(Unit::new_unchecked(axis), 0.0);
                        let krows = cmp::min(k + 4, end + 1);
                        let mut work = work.rows_mut(0, krows);
                        refl.reflect(&mut t.generic_view_mut((k, k), (Const::<3>, Dyn(dim - k))));
                        refl.reflect_rows(
                            &mut t.generic_view_mut((0, k), (Dyn(krows), Const::<3>)),
                            &mut work,
                        );
                    }
                    axis.x = t[(k + 1, k)];
                    axis.y = t[(k + 2, k)];
                    if k < n - 2 {
                        axis.z = t[(k + 3, k)];
                    }
                }
                let mut axis = Vector2::new(axis.x, axis.y);
                let (norm, not_zero) = householder::reflection_axis_mut(&mut axis);
                if not_zero {
                    let refl = Reflection::new(Unit::new_unchecked(axis), 0.0);
                    t[(m, m - 1)] = norm;
                    t[(n, m - 1)] = 0.0;
                    let mut work = work.rows_mut(0, end + 1);
                    refl.reflect(&mut t.generic_view_mut((m, m), (Const::<2>, Dyn(dim - m))));
                    refl.reflect_rows(
                        &mut t.generic_view_mut((0, m), (Dyn(end + 1), Const::<2>)),
                        &mut work,
                    );
                }
            } else {
                // Decouple the 2 × 2 block if it has real eigenvalues.
                if let Some(rot) = compute_2x2_basis(t, start) {
                    let inv_rot = rot.inverse();
                    inv_rot.rotate(
                        &mut t.generic_view_mut((start, start), (Const::<2>, Dyn(dim - start))),
                    );
                    rot.rotate_rows(
                        &mut t.generic_view_mut((0, start), (Dyn(end + 1), Const::<2>)),
                    );
                    t[(end, start)] = 0.0;
                }
                // Check if we reached the beginning of the matrix.
                if end > 2 {
                    end -= 2;
                } else {
                    break;
                }
            }
            (start, end) = delimit_subproblem(t, eps, end);
            niter += 1;
            if niter == max_niter {
                return false;
            }
        }
        t.scale_mut(amax_m);
        true
    }
}

/// nalgebra's `decompose_2x2` without `Q`: a 2 × 2 matrix with real eigenvalues made upper
/// triangular by a Givens rotation.
fn decompose_2x2(t: &mut DMatrix<f64>) {
    if let Some(rot) = compute_2x2_basis(t, 0) {
        let mut m = t.fixed_view_mut::<2, 2>(0, 0);
        let inv_rot = rot.inverse();
        inv_rot.rotate(&mut m);
        rot.rotate_rows(&mut m);
        m[(1, 0)] = 0.0;
    }
}

/// The eigenvalues of the 2 × 2 block at `(s, s)` if they are real (nalgebra's
/// `compute_2x2_eigvals`: the discriminant `h₁₀h₀₁ + ((h₀₀ − h₁₁)/2)²`, non-negative for a
/// symmetric block).
fn eigenvalues_2x2(t: &DMatrix<f64>, s: usize) -> Option<(f64, f64)> {
    let h00 = t[(s, s)];
    let h10 = t[(s + 1, s)];
    let h01 = t[(s, s + 1)];
    let h11 = t[(s + 1, s + 1)];
    let val = (h00 - h11) * 0.5;
    let discr = h10 * h01 + val * val;
    (discr >= 0.0).then(|| {
        let sqrt_discr = discr.sqrt();
        let half_tra = (h00 + h11) * 0.5;
        (half_tra + sqrt_discr, half_tra - sqrt_discr)
    })
}

/// The rotation that upper-triangulates the 2 × 2 block at `(s, s)` (nalgebra's
/// `compute_2x2_basis`); `None` if its eigenvalues are complex or it is triangular already.
fn compute_2x2_basis(t: &DMatrix<f64>, s: usize) -> Option<GivensRotation<f64>> {
    let h10 = t[(s + 1, s)];
    if h10 == 0.0 {
        return None;
    }
    let (eigval1, eigval2) = eigenvalues_2x2(t, s)?;
    let x1 = eigval1 - t[(s + 1, s + 1)];
    let x2 = eigval2 - t[(s + 1, s + 1)];
    // The one with the larger component, for a stable normalisation.
    if x1.abs() > x2.abs() {
        Some(GivensRotation::new(x1, h10).0)
    } else {
        Some(GivensRotation::new(x2, h10).0)
    }
}

/// nalgebra's `Schur::delimit_subproblem`: zeroes the negligible subdiagonal entries below
/// `end` and returns the last unreduced block `(start, end)`.
fn delimit_subproblem(t: &mut DMatrix<f64>, eps: f64, end: usize) -> (usize, usize) {
    let mut n = end;
    // LAPACK DLAHQR's SMLNUM, approximated by eps².
    let absolute_threshold = eps * eps;
    while n > 0 {
        let m = n - 1;
        let off_diag_norm = t[(n, m)].abs();
        if off_diag_norm <= absolute_threshold
            || off_diag_norm <= eps * (t[(n, n)].abs() + t[(m, m)].abs())
        {
            t[(n, m)] = 0.0;
        } else {
            break;
        }
        n -= 1;
    }
    if n == 0 {
        return (0, 0);
    }
    let mut new_start = n - 1;
    while new_start > 0 {
        let m = new_start - 1;
        let off_diag = t[(new_start, m)];
        let off_diag_norm = off_diag.abs();
        if off_diag == 0.0
            || off_diag_norm <= absolute_threshold
            || off_diag_norm <= eps * (t[(new_start, new_start)].abs() + t[(m, m)].abs())
        {
            t[(new_start, m)] = 0.0;
            break;
        }
        new_start -= 1;
    }
    (new_start, n)
}

/// nalgebra's `Schur::do_complex_eigenvalues`: the diagonal of the quasi-triangular `T`, and
/// each 2 × 2 block's complex pair.
fn complex_eigenvalues(t: &DMatrix<f64>, out: &mut Vec<Complex<f64>>) {
    let dim = t.nrows();
    let mut m = 0;
    while m < dim - 1 {
        let n = m + 1;
        if t[(n, m)] == 0.0 {
            out.push(Complex::new(t[(m, m)], 0.0));
            m += 1;
        } else {
            let hmm = t[(m, m)];
            let hnm = t[(n, m)];
            let hmn = t[(m, n)];
            let hnn = t[(n, n)];
            let val = (hmm - hnn) * 0.5;
            let discr = hnm * hmn + val * val;
            // The blocks left have a negative discriminant: those with real eigenvalues were
            // split.
            let sqrt_discr = Complex::new(0.0, (-discr).sqrt());
            let half_tra = (hnn + hmm) * 0.5;
            out.push(Complex::new(half_tra, 0.0) + sqrt_discr);
            out.push(Complex::new(half_tra, 0.0) - sqrt_discr);
            m += 2;
        }
    }
    if m == dim - 1 {
        out.push(Complex::new(t[(m, m)], 0.0));
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// `a`'s eigenvalues from [`Eigenvalues::compute`] and from nalgebra, compared bit for bit
    /// (and a second call on the same buffers); returns how many are not real.
    fn assert_bit_identical(a: &DMatrix<f64>, what: &str) -> usize {
        let n = a.nrows();
        let mut eig = Eigenvalues::new(n);
        let got = eig.compute(a, 10_000).unwrap().to_vec();
        let want = a.complex_eigenvalues();
        assert_eq!(got.len(), n, "{what}");
        let bits = |c: &Complex<f64>| (c.re.to_bits(), c.im.to_bits());
        for (g, w) in got.iter().zip(want.iter()) {
            assert_eq!(bits(g), bits(w), "{what}: {got:?} against {want:?}");
        }
        // The buffers serve the next call as well.
        let again = eig.compute(a, 10_000).unwrap().to_vec();
        assert_eq!(
            again.iter().map(bits).collect::<Vec<_>>(),
            got.iter().map(bits).collect::<Vec<_>>(),
            "{what}"
        );
        got.iter().filter(|c| c.im != 0.0).count()
    }

    /// Bit for bit nalgebra's eigenvalues: seeded random matrices of every size to 48 (the
    /// closed loop's `3nv` at `nv = 16`), with complex pairs among their eigenvalues;
    /// symmetric ones (Hilbert-like, ill-conditioned); a triangular and a diagonal one (deflated at once); zero
    /// matrices; a rotation generator (imaginary pairs); the 1 × 1 and 2 × 2 special cases.
    #[test]
    fn eigenvalues_equal_nalgebras_bit_for_bit() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(24);
        let mut complex = 0;
        for n in 1..=48 {
            let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..=1.0));
            complex += assert_bit_identical(&a, &format!("random {n} × {n}"));
            let s = DMatrix::from_fn(n, n, |r, c| 1.0 / (1.0 + r as f64 + c as f64));
            assert_bit_identical(&(&s + s.transpose()), &format!("symmetric {n} × {n}"));
        }
        assert!(
            complex > 48,
            "too few complex pairs among the random cases: {complex}"
        );
        // Scaled as the guard's Jacobians are: entries from 1e-3 to 1e6.
        let a = DMatrix::from_fn(18, 18, |r, c| {
            rng.random_range(-1.0..=1.0) * 10f64.powi(((r + 2 * c) % 10) as i32 - 3)
        });
        assert_bit_identical(&a, "badly scaled 18 × 18");
        let upper = DMatrix::from_fn(6, 6, |r, c| if r <= c { (r + c) as f64 } else { 0.0 });
        assert_bit_identical(&upper, "upper triangular");
        let diag = DMatrix::from_diagonal(&DVector::from_fn(7, |i, _| i as f64 * 1.5 - 4.0));
        assert_bit_identical(&diag, "diagonal");
        for n in [1, 2, 3, 5] {
            assert_bit_identical(&DMatrix::zeros(n, n), &format!("zero {n} × {n}"));
        }
        let rotation = DMatrix::from_row_slice(3, 3, &[0., -2., 0., 2., 0., 0., 0., 0., -1.]);
        assert_eq!(assert_bit_identical(&rotation, "rotation generator"), 2);
        assert_bit_identical(&DMatrix::from_element(1, 1, -3.5), "1 × 1");
        let real_2x2 = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, -4.0]);
        assert_eq!(assert_bit_identical(&real_2x2, "2 × 2, real"), 0);
        let complex_2x2 = DMatrix::from_row_slice(2, 2, &[1.0, -5.0, 3.0, 0.5]);
        assert_eq!(assert_bit_identical(&complex_2x2, "2 × 2, complex"), 2);
    }

    #[test]
    fn eigenvalues_give_up_after_max_niter() {
        let a = DMatrix::from_fn(8, 8, |r, c| (((r * 8 + c) * (r + 3 * c + 1)) as f64).sin());
        assert!(Eigenvalues::new(8).compute(&a, 1).is_none());
        assert!(Eigenvalues::new(8).compute(&a, 10_000).is_some());
    }
}
