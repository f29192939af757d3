//! The structured allocation (9) of a URDF robot: `B̂⁺` formed once for a constant `B̂`,
//! or, for a planar root, the Gram matrix's block elimination at each attitude.

use nalgebra::DMatrix;

use crate::plant::RankDeficient;

/// The buffers of a planar root's allocation at one state: `R⁻¹ y₂` (nv − 2) and
/// `x = (B̂B̂ᵀ)⁻¹ y` (nv).
#[derive(Debug, Clone)]
pub(super) struct AllocationScratch {
    pub(super) w: Vec<f64>,
    pub(super) x: Vec<f64>,
}

/// The structured allocation (9) `u = B̂⁺ y` of a [`Robot`](super::Robot) for a constant `ΔB`
/// ([`Plant::structured_allocator`](crate::Plant::structured_allocator)).
///
/// Thrusters fixed on the root body and motors on the joints make `B` constant in the
/// loop's velocity coordinates for a free-flying root (its velocity is in the root frame:
/// a thruster's column is its root-frame wrench `(d, r × d)`, a motor's a unit column) and
/// for a fixed root: `B̂⁺ = B̂ᵀ(B̂B̂ᵀ)⁻¹` is formed once. A planar root's velocity is in world
/// axes: `B(θ) = T(θ) B₀` rotates the thrusters' force rows 0, 1, and the Gram matrix is
/// solved by the block elimination of the paper's robot ([`crate::PlanarAllocator`]): its
/// lower-right block `R` (rows 2 … nv − 1) is constant, and what depends on `θ` is a 2 × 2
/// Schur complement of rotated constant blocks.
#[derive(Debug, Clone)]
pub struct RobotAllocator {
    pub(super) db: DMatrix<f64>,
    pub(super) rank_tol: f64,
    /// What is formed once; `Err` holds the smallest-to-largest pivot ratio that failed the
    /// rank test at every state.
    pub(super) structure: Result<AllocationStructure, f64>,
}

/// The parts of [`RobotAllocator`] formed once.
#[derive(Debug, Clone)]
pub(super) enum AllocationStructure {
    /// `B̂⁺` (nu × nv) of a constant `B̂`.
    Constant(DMatrix<f64>),
    /// A planar root's block elimination.
    Planar(PlanarGram),
}

/// The constant blocks of a planar root's Gram matrix `G(θ) = B̂B̂ᵀ`, `B̂ = T(θ) B₀ + ΔB`,
/// split after its two force rows (`k = nv − 2`; the derivation is
/// [`crate::PlanarAllocator`]'s, at run-time size). Matrices by columns.
#[derive(Debug, Clone)]
pub(super) struct PlanarGram {
    /// `R⁻¹` (k × k).
    r_inv: Vec<f64>,
    /// `Pᵀ`, `Fᵀ` (k × 2): `G₁₂(θ) = Rot P + F`.
    p_t: Vec<f64>,
    f_t: Vec<f64>,
    /// `R⁻¹ Pᵀ`, `R⁻¹ Fᵀ` (k × 2).
    r_inv_p_t: Vec<f64>,
    r_inv_f_t: Vec<f64>,
    schur: crate::allocation::RotatedSchur,
    /// The smallest and largest pivot of `R = L D Lᵀ`.
    r_pivots: (f64, f64),
}

impl PlanarGram {
    /// The blocks of `B₀ = B(θ = 0)` (nv × nu) and `ΔB`; `Err(0)` if `R` is not positive
    /// definite (then `B̂` is rank deficient at every attitude; the rank test on `R`'s pivots
    /// is made with `S`'s, at each state).
    pub(super) fn new(b0: &DMatrix<f64>, db: &DMatrix<f64>) -> Result<Self, f64> {
        let nv = b0.nrows();
        let k = nv - 2;
        let s0 = b0 * b0.transpose();
        let kk = b0 * db.transpose();
        let s1 = db * db.transpose();
        let g0 = &s0 + &kk + kk.transpose() + &s1;
        let r = g0.view((2, 2), (k, k)).clone_owned();
        let Some(ch) = r.cholesky() else {
            return Err(0.0);
        };
        let d = ch.l().diagonal().map(|l| l * l);
        let r_inv = ch.inverse();
        let p = (&s0 + &kk).view((0, 2), (2, k)).clone_owned();
        let f = (kk.transpose() + &s1).view((0, 2), (2, k)).clone_owned();
        let (r_inv_p_t, r_inv_f_t) = (&r_inv * p.transpose(), &r_inv * f.transpose());
        let top_left = |m: &DMatrix<f64>| nalgebra::Matrix2::from_fn(|i, j| m[(i, j)]);
        let schur = crate::allocation::RotatedSchur::new(
            &(top_left(&s0) - top_left(&(&p * &r_inv_p_t))),
            &(top_left(&kk) - top_left(&(&p * &r_inv_f_t))),
            &(top_left(&s1) - top_left(&(&f * &r_inv_f_t))),
        );
        Ok(Self {
            r_inv: r_inv.as_slice().to_vec(),
            p_t: p.transpose().as_slice().to_vec(),
            f_t: f.transpose().as_slice().to_vec(),
            r_inv_p_t: r_inv_p_t.as_slice().to_vec(),
            r_inv_f_t: r_inv_f_t.as_slice().to_vec(),
            schur,
            r_pivots: (d.min(), d.max()),
        })
    }

    /// `x = G(θ)⁻¹ y` at `(sin θ, cos θ)` by block elimination, `w` (≥ k) a buffer.
    pub(super) fn solve(
        &self,
        sin_cos: (f64, f64),
        y: &[f64],
        rank_tol: f64,
        w: &mut [f64],
        x: &mut [f64],
    ) -> Result<(), RankDeficient> {
        spacemanip_linalg::at_fixed_size!(
            y.len() - 2,
            planar_gram_solve(self, sin_cos, y, rank_tol, w, x)
        )
    }
}

/// [`PlanarGram::solve`] with `k = nv − 2` given (a literal for the sizes compiled for).
#[inline(always)]
fn planar_gram_solve(
    k: usize,
    gram: &PlanarGram,
    sin_cos: (f64, f64),
    y: &[f64],
    rank_tol: f64,
    w: &mut [f64],
    x: &mut [f64],
) -> Result<(), RankDeficient> {
    let (sn, cs) = sin_cos;
    let (y, x) = (&y[..k + 2], &mut x[..k + 2]);
    let (y1, y2) = y.split_at(2);
    let w = &mut w[..k];
    // w = R⁻¹ y₂, a sum of scaled columns.
    w.fill(0.0);
    for (column, &yj) in gram.r_inv.chunks_exact(k).zip(y2) {
        for (wi, &r) in w.iter_mut().zip(column) {
            *wi += r * yj;
        }
    }
    // r₁ = y₁ − G₁₂ w, G₁₂ w = Rot (P w) + F w.
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    let (p_t0, p_t1) = gram.p_t.split_at(k);
    let (f_t0, f_t1) = gram.f_t.split_at(k);
    let pw = [dot(p_t0, w), dot(p_t1, w)];
    let fw = [dot(f_t0, w), dot(f_t1, w)];
    let r1 = [
        y1[0] - (cs * pw[0] - sn * pw[1] + fw[0]),
        y1[1] - (sn * pw[0] + cs * pw[1] + fw[1]),
    ];
    let x1 = gram.schur.solve(sin_cos, r1, gram.r_pivots, rank_tol)?;
    // x₂ = w − (R⁻¹Pᵀ)(Rotᵀ x₁) − (R⁻¹Fᵀ) x₁.
    let rx1 = [cs * x1[0] + sn * x1[1], cs * x1[1] - sn * x1[0]];
    let (a0, a1) = gram.r_inv_p_t.split_at(k);
    let (b0, b1) = gram.r_inv_f_t.split_at(k);
    x[..2].copy_from_slice(&x1);
    for (i, xi) in x[2..].iter_mut().enumerate() {
        *xi = w[i] - (a0[i] * rx1[0] + a1[i] * rx1[1]) - (b0[i] * x1[0] + b1[i] * x1[1]);
    }
    Ok(())
}
