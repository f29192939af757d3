//! Uncertainty injection, eq. (27).

use nalgebra::SMatrix;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Constant model errors `ΔJ` (N×N) and `ΔB` (N×M) of eq. (27): the controller uses
/// `Ĵ = J(q) + ΔJ` and `B̂ = B(q) + ΔB` in place of the true matrices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty<const N: usize, const M: usize> {
    /// Jacobian error `ΔJ`.
    pub dj: SMatrix<f64, N, N>,
    /// Control-matrix error `ΔB`.
    pub db: SMatrix<f64, N, M>,
}

impl<const N: usize, const M: usize> Uncertainty<N, M> {
    /// No model error (`Ĵ = J`, `B̂ = B`).
    pub fn zero() -> Self {
        Self {
            dj: SMatrix::zeros(),
            db: SMatrix::zeros(),
        }
    }

    /// Draws every element as `sigma · N(0, 1)` (the paper: `sigma = 0.1`), `ΔJ` first, then
    /// `ΔB`, each row by row. The draw order is part of the value-stability contract.
    pub fn draw<R: Rng + ?Sized>(sigma: f64, rng: &mut R) -> Self {
        let mut normal = || -> f64 {
            let x: f64 = StandardNormal.sample(rng);
            sigma * x
        };
        let mut dj = SMatrix::<f64, N, N>::zeros();
        for r in 0..N {
            for c in 0..N {
                dj[(r, c)] = normal();
            }
        }
        let mut db = SMatrix::<f64, N, M>::zeros();
        for r in 0..N {
            for c in 0..M {
                db[(r, c)] = normal();
            }
        }
        Self { dj, db }
    }

    /// `Ĵ = J + ΔJ`.
    pub fn jacobian_estimate(&self, j: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        j + self.dj
    }

    /// `B̂ = B + ΔB`.
    pub fn control_matrix_estimate(&self, b: &SMatrix<f64, N, M>) -> SMatrix<f64, N, M> {
        b + self.db
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn draw_has_the_requested_spread_and_order() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let u: Uncertainty<6, 11> = Uncertainty::draw(0.1, &mut rng);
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
    }
}
