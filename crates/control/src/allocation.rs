//! The allocation (9) `v = B̂⁺ y`: the plant's inputs that realise a generalised force.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

use crate::Error;

/// Smallest admissible ratio of the smallest to the largest pivot `D_jj` of the
/// factorisation `B̂B̂ᵀ = L D Lᵀ` (about `λ_min/λ_max`: a squared condition number of `1e12`);
/// below it the allocation (9) reports [`Error::RankDeficient`].
pub const RANK_TOL: f64 = 1e-12;

/// Allocation (9): `v = B̂⁺ y` with the Moore–Penrose pseudo-inverse of the full-row-rank
/// `B̂` (N × M, M ≥ N), `B̂⁺ = B̂ᵀ (B̂ B̂ᵀ)⁻¹`, via a factorisation of the Gram matrix `B̂B̂ᵀ`.
/// For the paper's law `y = Ĵᵀ u`.
///
/// # Errors
/// [`Error::RankDeficient`] if `B̂B̂ᵀ` is not positive definite or its pivots span more
/// than twelve orders of magnitude.
pub fn allocate<N: Dim, M: Dim>(
    b_hat: &OMatrix<f64, N, M>,
    y: &OVector<f64, N>,
) -> Result<OVector<f64, M>, Error>
where
    DefaultAllocator: Allocator<N> + Allocator<M> + Allocator<N, N> + Allocator<N, M>,
{
    Ok(b_hat.tr_mul(&GramLdl::new(&gram(b_hat))?.solve(y)))
}

/// The lower triangle of the Gram matrix `B̂B̂ᵀ` (`N(N+1)/2` dot products of rows of `B̂`;
/// the strict upper triangle is left zero).
fn gram<N: Dim, M: Dim>(b_hat: &OMatrix<f64, N, M>) -> OMatrix<f64, N, N>
where
    DefaultAllocator: Allocator<N, N> + Allocator<N, M>,
{
    let (n, m) = b_hat.shape_generic();
    let mut g = OMatrix::<f64, N, N>::zeros_generic(n, n);
    spacemanip_linalg::gram_lower(n.value(), m.value(), b_hat.as_slice(), g.as_mut_slice());
    g
}

/// The Moore–Penrose pseudo-inverse `B̂⁺ = B̂ᵀ (B̂B̂ᵀ)⁻¹` (M × N) of a full-row-rank `B̂`.
///
/// # Errors
/// As [`allocate`].
pub fn pseudo_inverse<N: Dim, M: Dim>(
    b_hat: &OMatrix<f64, N, M>,
) -> Result<OMatrix<f64, M, N>, Error>
where
    DefaultAllocator:
        Allocator<N> + Allocator<M> + Allocator<N, N> + Allocator<N, M> + Allocator<M, N>,
{
    let (n, _) = b_hat.shape_generic();
    let ldl = GramLdl::new(&gram(b_hat))?;
    let mut inv = OMatrix::<f64, N, N>::zeros_generic(n, n);
    for c in 0..n.value() {
        let mut e = OVector::<f64, N>::zeros_generic(n, nalgebra::U1);
        e[c] = 1.0;
        inv.set_column(c, &ldl.solve(&e));
    }
    Ok(b_hat.transpose() * inv)
}

/// The square-root-free Cholesky factorisation `B̂B̂ᵀ = L D Lᵀ` of a Gram matrix
/// ([`spacemanip_linalg::ldl`]).
struct GramLdl<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// `L` (unit lower, strict part) below the diagonal, `L D` above it (the diagonal is
    /// `G`'s, unread).
    l: OMatrix<f64, N, N>,
    inv_d: OVector<f64, N>,
}

impl<N: Dim> GramLdl<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// # Errors
    /// [`Error::RankDeficient`] if the Gram matrix is not positive definite or its pivots
    /// `D_jj` (the squared pivots of `L Lᵀ`) span more than twelve orders of magnitude.
    fn new(g: &OMatrix<f64, N, N>) -> Result<Self, Error> {
        let (n, _) = g.shape_generic();
        let mut l = g.clone();
        let mut inv_d = OVector::<f64, N>::zeros_generic(n, nalgebra::U1);
        let ratio = spacemanip_linalg::ldl(n.value(), l.as_mut_slice(), inv_d.as_mut_slice())
            .unwrap_or(0.0);
        if !(ratio > RANK_TOL) {
            return Err(Error::RankDeficient {
                ratio,
                tol: RANK_TOL,
            });
        }
        Ok(Self { l, inv_d })
    }

    /// `(B̂B̂ᵀ)⁻¹ y` by forward substitution, scaling and back substitution.
    fn solve(&self, y: &OVector<f64, N>) -> OVector<f64, N> {
        let mut x = y.clone();
        spacemanip_linalg::ldl_solve(
            y.len(),
            self.l.as_slice(),
            self.inv_d.as_slice(),
            x.as_mut_slice(),
        );
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, DVector, SMatrix, SVector};

    #[test]
    fn allocate_matches_the_normal_equations_solved_by_nalgebra() {
        let b = SMatrix::<f64, 6, 11>::from_fn(|r, c| {
            (((r * 11 + c) * (r * 11 + c)) as f64 * 0.73).sin()
        });
        let y = SVector::<f64, 6>::from_fn(|r, _| r as f64 - 2.0);
        let v = allocate(&b, &y).unwrap();
        let want = b.transpose() * (b * b.transpose()).cholesky().unwrap().solve(&y);
        assert_relative_eq!(v, want, epsilon = 1e-12);
        // The same numbers at run-time size.
        let bd = DMatrix::from_fn(6, 11, |r, c| b[(r, c)]);
        let vd = allocate(&bd, &DVector::from_column_slice(y.as_slice())).unwrap();
        assert_eq!(vd.as_slice(), v.as_slice());
    }

    #[test]
    fn pseudo_inverse_is_a_right_inverse_and_rank_deficiency_is_named() {
        let b = SMatrix::<f64, 2, 3>::new(1.0, 2.0, 0.0, 0.0, 1.0, 1.0);
        let pinv = pseudo_inverse(&b).unwrap();
        assert_relative_eq!(b * pinv, SMatrix::<f64, 2, 2>::identity(), epsilon = 1e-12);
        // Moore–Penrose: B⁺ B is symmetric.
        let p = pinv * b;
        assert_relative_eq!(p, p.transpose(), epsilon = 1e-12);
        let singular = SMatrix::<f64, 2, 3>::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0);
        assert!(matches!(
            pseudo_inverse(&singular),
            Err(Error::RankDeficient { .. })
        ));
        // Nearly singular: the pivot ratio is named.
        let near = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1e-7, 0.0);
        match allocate(&near, &SVector::<f64, 2>::repeat(1.0)) {
            Err(Error::RankDeficient { ratio, tol }) => {
                assert!((ratio - 1e-14).abs() < 1e-20 && tol == RANK_TOL, "{ratio}")
            }
            other => panic!("{other:?}"),
        }
    }
}
