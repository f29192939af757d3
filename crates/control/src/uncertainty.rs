//! Uncertainty injection, eq. (27).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimName, OMatrix};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Constant model errors `ΔJ` (N × N) and `ΔB` (N × M) of eq. (27): the controller uses
/// `Ĵ = J(q) + ΔJ` and `B̂ = B(q) + ΔB` in place of the true matrices.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty<N: Dim, M: Dim>
where
    DefaultAllocator: Allocator<N, N> + Allocator<N, M>,
{
    /// Jacobian error `ΔJ`.
    pub dj: OMatrix<f64, N, N>,
    /// Control-matrix error `ΔB`.
    pub db: OMatrix<f64, N, M>,
}

/// No model error, for dimensions known at compile time (the paper's robot: `N = 6`,
/// `M = 11`).
impl<N: DimName, M: DimName> Default for Uncertainty<N, M>
where
    DefaultAllocator: Allocator<N, N> + Allocator<N, M>,
{
    fn default() -> Self {
        Self::zero(N::name(), M::name())
    }
}

impl<N: Dim, M: Dim> Uncertainty<N, M>
where
    DefaultAllocator: Allocator<N, N> + Allocator<N, M>,
{
    /// No model error (`Ĵ = J`, `B̂ = B`) for `n` task coordinates and `m` inputs.
    pub fn zero(n: N, m: M) -> Self {
        Self {
            dj: OMatrix::zeros_generic(n, n),
            db: OMatrix::zeros_generic(n, m),
        }
    }

    /// Draws every element as `sigma · N(0, 1)` (the paper: `sigma = 0.1`), `ΔJ` first, then
    /// `ΔB`, each row by row. The draw order is part of the value-stability contract.
    pub fn draw<R: Rng + ?Sized>(sigma: f64, n: N, m: M, rng: &mut R) -> Self {
        let mut normal = || -> f64 {
            let x: f64 = StandardNormal.sample(rng);
            sigma * x
        };
        let mut dj = OMatrix::<f64, N, N>::zeros_generic(n, n);
        for r in 0..n.value() {
            for c in 0..n.value() {
                dj[(r, c)] = normal();
            }
        }
        let mut db = OMatrix::<f64, N, M>::zeros_generic(n, m);
        for r in 0..n.value() {
            for c in 0..m.value() {
                db[(r, c)] = normal();
            }
        }
        Self { dj, db }
    }

    /// `Ĵ = J + ΔJ`.
    pub fn jacobian_estimate(&self, j: &OMatrix<f64, N, N>) -> OMatrix<f64, N, N> {
        j + &self.dj
    }

    /// [`Uncertainty::jacobian_estimate`] into `out` (N × N).
    pub fn jacobian_estimate_into(&self, j: &OMatrix<f64, N, N>, out: &mut OMatrix<f64, N, N>) {
        out.zip_zip_apply(j, &self.dj, |o, a, d| *o = a + d);
    }

    /// `B̂ = B + ΔB`.
    pub fn control_matrix_estimate(&self, b: &OMatrix<f64, N, M>) -> OMatrix<f64, N, M> {
        b + &self.db
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Const, Dyn};
    use rand::SeedableRng;

    /// (27) by hand: `Ĵ = J + ΔJ`, `B̂ = B + ΔB`.
    #[test]
    fn estimates_add_the_errors() {
        use nalgebra::{Matrix2, Matrix2x3};
        let u = Uncertainty {
            dj: Matrix2::new(0.5, -1.0, 2.0, 0.25),
            db: Matrix2x3::new(1.0, 0.0, -2.0, 0.5, 3.0, 1.0),
        };
        let j = Matrix2::new(2.0, 3.0, -1.0, 4.0);
        let b = Matrix2x3::new(2.0, 1.0, 1.0, -1.0, 2.0, 4.0);
        assert_eq!(u.jacobian_estimate(&j), Matrix2::new(2.5, 2.0, 1.0, 4.25));
        assert_eq!(
            u.control_matrix_estimate(&b),
            Matrix2x3::new(3.0, 1.0, -1.0, -0.5, 5.0, 5.0)
        );
    }

    #[test]
    fn draw_has_the_requested_spread_and_order() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let u = Uncertainty::draw(0.1, Const::<6>, Const::<11>, &mut rng);
        let all: Vec<f64> =
            u.dj.transpose()
                .iter()
                .chain(u.db.transpose().iter())
                .copied()
                .collect();
        let n = all.len() as f64;
        let mean = all.iter().sum::<f64>() / n;
        let sd = (all.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((sd - 0.1).abs() < 0.03, "sd = {sd}");
        // Row-major draw order: the first draw is ΔJ[0,0], the second ΔJ[0,1].
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let x0: f64 = StandardNormal.sample(&mut rng);
        let x1: f64 = StandardNormal.sample(&mut rng);
        assert_eq!(u.dj[(0, 0)], 0.1 * x0);
        assert_eq!(u.dj[(0, 1)], 0.1 * x1);
        // Sized at run time: the same draws.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let d = Uncertainty::draw(0.1, Dyn(6), Dyn(11), &mut rng);
        assert_eq!(d.dj.as_slice(), u.dj.as_slice());
        assert_eq!(d.db.as_slice(), u.db.as_slice());
    }
}
