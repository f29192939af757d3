//! The structured allocation (9) of the paper's robot: `B̂B̂ᵀ` by block elimination.

use nalgebra::{Matrix2, Matrix4, SMatrix};

use crate::planar::ControlMatrix;
use crate::{Mat6, Mat6x11, Model, RankDeficient, Vec6, Vec11};
use spacemanip_linalg::rows;

/// The allocation (9) `v = B̂⁺ y`, `B̂⁺ = B̂ᵀ (B̂B̂ᵀ)⁻¹`, for this plant's estimate
/// `B̂(θ) = T(θ) B₀ + ΔB` (`y = Ĵᵀ u`).
///
/// `B(q) = T(θ) B₀` (25), where `T(θ) = blockdiag(Rot θ, I₄)` rotates the world-frame force
/// rows 0, 1 by the attitude `θ = q₂` and `B₀ = B(θ = 0)`, and `ΔB` is constant (27). With
/// `S₀ = B₀B₀ᵀ`, `K = B₀ΔBᵀ`, `S₁ = ΔBΔBᵀ`, the Gram matrix in blocks of rows 0–1 and 2–5 is
///
/// ```text
/// G = B̂B̂ᵀ = [ G₁₁(θ)  G₁₂(θ) ]    G₁₁ = Rot S₀₁₁ Rotᵀ + Rot K₁₁ + (Rot K₁₁)ᵀ + S₁₁₁
///            [ G₁₂ᵀ    R      ]    G₁₂ = Rot P + F,  P = (S₀ + K)₁₂,  F = (Kᵀ + S₁)₁₂
/// ```
///
/// with a constant `R`, so its Schur complement is a rotation of constant 2×2 blocks,
/// `S = G₁₁ − G₁₂ R⁻¹ G₁₂ᵀ = Rot S_a Rotᵀ + Rot S_b + (Rot S_b)ᵀ + S_c` (`S_a = S₀₁₁ − P R⁻¹ Pᵀ`,
/// `S_b = K₁₁ − P R⁻¹ Fᵀ`, `S_c = S₁₁₁ − F R⁻¹ Fᵀ`), and `G x = y` is block elimination
/// with the precomputed `R⁻¹`: a 2×2 solve and some 70 multiplications instead of a 6×6
/// factorisation. `B̂ᵀ x = B(θ)ᵀ x + ΔBᵀ x` uses the sign pattern of `B`
/// ([`ControlMatrix::tr_mul`]). The rank test is the general allocation's (the control
/// crate's `allocate`) on the pivots of this elimination order (those of `R`, then of `S`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarAllocator {
    /// `R⁻¹`, by columns (the hot path works on arrays, which the compiler unrolls and
    /// vectorises: a product is a sum of scaled columns).
    r_inv: [[f64; 4]; 4],
    /// `R⁻¹ Pᵀ`, `R⁻¹ Fᵀ`, by columns.
    r_inv_pt: [[f64; 4]; 2],
    r_inv_ft: [[f64; 4]; 2],
    /// `P`, `F`, by columns.
    p: [[f64; 2]; 4],
    f: [[f64; 2]; 4],
    /// The Schur complement's constant blocks.
    schur: RotatedSchur,
    /// Smallest and largest pivot of `R = L D Lᵀ`; `None` if `R` is not positive definite
    /// (then `B̂` is rank deficient at every attitude).
    r_pivots: Option<(f64, f64)>,
    /// `ΔB`, row-major.
    db: [[f64; 11]; 6],
    /// The rank test's threshold on the pivot ratio.
    rank_tol: f64,
}

/// `A x` for an `A` stored by columns: `Σ_j x_j a_j`.
#[inline(always)]
fn mat_vec<const R: usize, const C: usize>(columns: &[[f64; R]; C], x: &[f64; C]) -> [f64; R] {
    let mut y = [0.0; R];
    for (column, &xj) in columns.iter().zip(x) {
        for i in 0..R {
            y[i] += column[i] * xj;
        }
    }
    y
}

/// The Schur complement `S = Rot S_a Rotᵀ + Rot S_b + (Rot S_b)ᵀ + S_c` of a planar root's
/// Gram matrix (see [`PlanarAllocator`]), from its constant 2 × 2 blocks; shared with the
/// URDF robot's planar root ([`crate::Robot`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RotatedSchur {
    /// `S_a`, `S_c` (symmetric: `(0,0), (1,0), (1,1)`) and `S_b` (by rows).
    s_a: [f64; 3],
    s_b: [[f64; 2]; 2],
    s_c: [f64; 3],
}

impl RotatedSchur {
    /// The blocks `S_a`, `S_b`, `S_c` (`S_a`, `S_c` symmetrised).
    pub(crate) fn new(s_a: &Matrix2<f64>, s_b: &Matrix2<f64>, s_c: &Matrix2<f64>) -> Self {
        let sym = |m: &Matrix2<f64>| [m[(0, 0)], 0.5 * (m[(1, 0)] + m[(0, 1)]), m[(1, 1)]];
        Self {
            s_a: sym(s_a),
            s_b: rows(s_b),
            s_c: sym(s_c),
        }
    }

    /// `x₁ = S⁻¹ r₁` at the attitude `(sin θ, cos θ)`, by `S = L D Lᵀ`; the rank test on the
    /// pivots of the whole elimination, those of `R` (`r_pivots`: smallest, largest) and of
    /// `S`.
    ///
    /// # Errors
    /// [`RankDeficient`] if a pivot of `S` is not positive or the smallest to largest pivot
    /// ratio is not above `rank_tol`.
    #[inline]
    pub(crate) fn solve(
        &self,
        (sn, cs): (f64, f64),
        r1: [f64; 2],
        (r_lo, r_hi): (f64, f64),
        rank_tol: f64,
    ) -> Result<[f64; 2], RankDeficient> {
        let deficient = |ratio| RankDeficient { ratio };
        // S written out (S_a, S_c symmetric).
        let [a, ab, ad] = self.s_a;
        let [[p, q], [r, t]] = self.s_b;
        let (cc, ss, cs2) = (cs * cs, sn * sn, cs * sn);
        let s00 = cc * a - 2.0 * cs2 * ab + ss * ad + 2.0 * (cs * p - sn * r) + self.s_c[0];
        let s10 =
            cs2 * (a - ad) + (cc - ss) * ab + (sn * p + cs * r) + (cs * q - sn * t) + self.s_c[1];
        let s11 = ss * a + 2.0 * cs2 * ab + cc * ad + 2.0 * (sn * q + cs * t) + self.s_c[2];
        // S = L D Lᵀ, 2×2.
        let (d0, l) = (s00, s10 / s00);
        let d1 = s11 - l * s10;
        if !(d0 > 0.0 && d1 > 0.0) {
            return Err(deficient(0.0));
        }
        let ratio = r_lo.min(d0).min(d1) / r_hi.max(d0).max(d1);
        if !(ratio > rank_tol) {
            return Err(deficient(ratio));
        }
        let x1_1 = (r1[1] - l * r1[0]) / d1;
        Ok([r1[0] / d0 - l * x1_1, x1_1])
    }
}

/// A matrix as arrays of its columns.
fn columns<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> [[f64; R]; C] {
    let mut a = [[0.0; R]; C];
    for j in 0..C {
        for i in 0..R {
            a[j][i] = m[(i, j)];
        }
    }
    a
}

impl PlanarAllocator {
    /// The allocator of `B̂(θ) = B(θ) + ΔB` for the constant `db = ΔB` (6 × 11), with the
    /// rank test at `rank_tol` (the smallest admissible ratio of the smallest to the largest
    /// pivot of `B̂B̂ᵀ = L D Lᵀ`).
    pub fn new(model: &Model, db: &Mat6x11, rank_tol: f64) -> Self {
        let b0 = model.control_matrix(&Vec6::zeros());
        let db = *db;
        let s0 = b0 * b0.transpose();
        let k = b0 * db.transpose();
        let s1 = db * db.transpose();
        let g0 = s0 + k + k.transpose() + s1;
        let r: Matrix4<f64> = g0.fixed_view::<4, 4>(2, 2).into();
        let p: SMatrix<f64, 2, 4> = (s0 + k).fixed_view::<2, 4>(0, 2).into();
        let f: SMatrix<f64, 2, 4> = (k.transpose() + s1).fixed_view::<2, 4>(0, 2).into();
        let tl = |m: &Mat6| -> Matrix2<f64> { m.fixed_view::<2, 2>(0, 0).into() };
        let (r_inv, r_pivots) = match r.cholesky() {
            Some(ch) => {
                let d = ch.l().diagonal().map(|l| l * l);
                (ch.inverse(), Some((d.min(), d.max())))
            }
            None => (Matrix4::zeros(), None),
        };
        let (r_inv_pt, r_inv_ft) = (r_inv * p.transpose(), r_inv * f.transpose());
        Self {
            schur: RotatedSchur::new(
                &(tl(&s0) - p * r_inv_pt),
                &(tl(&k) - p * r_inv_ft),
                &(tl(&s1) - f * r_inv_ft),
            ),
            r_inv: columns(&r_inv),
            r_inv_pt: columns(&r_inv_pt),
            r_inv_ft: columns(&r_inv_ft),
            p: columns(&p),
            f: columns(&f),
            r_pivots,
            db: rows(&db),
            rank_tol,
        }
    }

    /// `v = B̂⁺ y` at the attitude of `b = B(q)`.
    ///
    /// # Errors
    /// [`RankDeficient`] if `B̂B̂ᵀ` is not positive definite or its pivot ratio is not above
    /// the rank tolerance.
    #[inline]
    pub fn allocate(&self, b: &ControlMatrix, y: &Vec6) -> Result<Vec11, RankDeficient> {
        let Some(r_pivots) = self.r_pivots else {
            return Err(RankDeficient { ratio: 0.0 });
        };
        let (sn, cs) = b.sin_cos;
        // w = R⁻¹ y₂; r₁ = y₁ − G₁₂ w, G₁₂ w = Rot (P w) + F w.
        let w = mat_vec(&self.r_inv, &[y[2], y[3], y[4], y[5]]);
        let (pw, fw) = (mat_vec(&self.p, &w), mat_vec(&self.f, &w));
        let r1 = [
            y[0] - (cs * pw[0] - sn * pw[1] + fw[0]),
            y[1] - (sn * pw[0] + cs * pw[1] + fw[1]),
        ];
        // x₁ = S⁻¹ r₁.
        let x1 = self.schur.solve((sn, cs), r1, r_pivots, self.rank_tol)?;
        // x₂ = w − R⁻¹ G₁₂ᵀ x₁ = w − (R⁻¹Pᵀ)(Rotᵀ x₁) − (R⁻¹Fᵀ) x₁.
        let rx1 = [cs * x1[0] + sn * x1[1], cs * x1[1] - sn * x1[0]];
        let (a2, b2) = (mat_vec(&self.r_inv_pt, &rx1), mat_vec(&self.r_inv_ft, &x1));
        let x = [
            x1[0],
            x1[1],
            w[0] - a2[0] - b2[0],
            w[1] - a2[1] - b2[1],
            w[2] - a2[2] - b2[2],
            w[3] - a2[3] - b2[3],
        ];
        // B̂ᵀ x = B(θ)ᵀ x + ΔBᵀ x.
        let mut v: [f64; 11] = b.tr_mul(&Vec6::from(x)).into();
        for (r, row) in self.db.iter().enumerate() {
            for c in 0..11 {
                v[c] += row[c] * x[r];
            }
        }
        Ok(Vec11::from(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacemanip_linalg::solve_spd as cholesky_solve;

    /// The general allocation `v = B̂ᵀ (B̂B̂ᵀ)⁻¹ y` by a dense factorisation.
    fn dense(b_hat: &Mat6x11, y: &Vec6) -> Vec11 {
        b_hat.transpose() * cholesky_solve(&(b_hat * b_hat.transpose()), y).unwrap()
    }

    /// A deterministic `ΔB` of spread `sigma`.
    fn db(seed: u64, sigma: f64) -> Mat6x11 {
        Mat6x11::from_fn(|r, c| {
            sigma * (((r * 11 + c) as u64 * 7919 + seed * 104_729) as f64 * 0.618).sin()
        })
    }

    #[test]
    fn structured_allocation_matches_the_pseudo_inverse() {
        let model = Model::new(crate::Params::default()).unwrap();
        let y = Vec6::from_fn(|i, _| (i as f64 * 0.9).sin() + 0.3);
        for seed in [7, 8, 9] {
            let db = db(seed, 0.3);
            let alloc = PlanarAllocator::new(&model, &db, 1e-12);
            for &theta in &[0.0, 0.3, -1.7, 2.9, 12.0] {
                let q = Vec6::new(0.0, 0.0, theta, 0.0, 0.0, 0.0);
                let b = model.evaluate(&q, &Vec6::zeros()).B;
                let want = dense(&(b.matrix() + db), &y);
                let got = alloc.allocate(&b, &y).unwrap();
                assert!(
                    (got - want).amax() < 1e-12 * want.amax(),
                    "seed {seed}, θ = {theta}: {got} vs {want}"
                );
            }
        }
        // B̂ rank deficient at every attitude (a row of zeros in the constant block R)...
        let b0 = model.control_matrix(&Vec6::zeros());
        let mut db = Mat6x11::zeros();
        db.set_row(4, &(-b0.row(4)));
        let b = model.evaluate(&Vec6::zeros(), &Vec6::zeros()).B;
        assert!(
            PlanarAllocator::new(&model, &db, 1e-12)
                .allocate(&b, &y)
                .is_err()
        );
        // ...or only at θ = 0 (the force rows equal there): the Schur complement's pivot.
        let mut db = Mat6x11::zeros();
        db.set_row(1, &(b0.row(0) - b0.row(1)));
        let alloc = PlanarAllocator::new(&model, &db, 1e-12);
        assert!(alloc.allocate(&b, &y).is_err());
        let b1 = model
            .evaluate(&Vec6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0), &Vec6::zeros())
            .B;
        assert!(alloc.allocate(&b1, &y).is_ok());
        // The tolerance is the caller's: a ratio just under it is refused.
        let mut db = Mat6x11::zeros();
        db.set_row(5, &(b0.row(5) * (-1.0 + 1e-7)));
        let err = PlanarAllocator::new(&model, &db, 1e-12).allocate(&b, &y);
        assert!(
            err.is_err()
                && PlanarAllocator::new(&model, &db, 1e-15)
                    .allocate(&b, &y)
                    .is_ok()
        );
    }
}
