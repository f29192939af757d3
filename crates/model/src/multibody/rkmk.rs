//! A fourth-order Lie-group integrator for the free motion `(q, v)`: Runge–Kutta–Munthe-Kaas
//! (RKMK-4; H. Munthe-Kaas, "High order Runge–Kutta methods on manifolds", Applied
//! Numerical Mathematics 29, 1999), the classical RK4 tableau applied in the Lie algebra.
//!
//! The configuration lives on SE(3) × ℝⁿ (free-flyer) or ℝⁿ (planar, fixed) and moves by
//! `q ⊕ Θ` ([`super::integrate`]); the velocity on ℝⁿᵛ. Each stage's derivative `(v, q̈)`
//! is pulled back to the algebra at the step's start with the left-trivialised `dexp⁻¹`
//! (truncated after the double bracket, exact to the order needed). Plain RK4 with `q ⊕
//! v dt` inside is only second order on the rotation; this is fourth order (tested: the
//! error falls as `dt⁴`).

use super::algorithms::aba;
use super::configuration::{dexp_inv_left, integrate};
use super::model::{Data, Model, RootJoint};

/// Advances `(q, v)` by one step `dt` `[s]` of RKMK-4 under the constant generalised force
/// `tau` (dim nv), with the accelerations of [`aba`]. `q` (dim nq) and `v` (dim nv) are
/// updated in place. Allocation-free (the stages live in `data`).
///
/// # Panics
/// On wrong lengths.
pub fn integrate_rkmk4(
    model: &Model,
    data: &mut Data,
    q: &mut [f64],
    v: &mut [f64],
    tau: &[f64],
    dt: f64,
) {
    let nv = model.nv();
    assert_eq!(v.len(), nv, "v has {} entries, expected nv", v.len());
    let lie = model.root() == RootJoint::FreeFlyer;
    // Stage k: Θ = c_k dt k_{k-1}; (q_k, v_k) = (q ⊕ Θ_q, v + Θ_v); k_k = dexp⁻¹(Θ, f(q_k, v_k)).
    let coeffs = [0.0, 0.5, 0.5, 1.0];
    for stage in 0..4 {
        let mut theta = std::mem::take(&mut data.rk_theta);
        let mut qs = std::mem::take(&mut data.rk_q);
        let mut vs = std::mem::take(&mut data.rk_v);
        if stage == 0 {
            theta.fill(0.0);
        } else {
            let c = coeffs[stage] * dt;
            for (t, k) in theta.iter_mut().zip(data.rk_k[stage - 1].iter()) {
                *t = c * k;
            }
        }
        integrate(model, q, &theta.as_slice()[..nv], 1.0, qs.as_mut_slice());
        for k in 0..nv {
            vs[k] = v[k] + theta[nv + k];
        }
        aba(model, data, qs.as_slice(), vs.as_slice(), tau);
        let out = &mut data.rk_k[stage];
        for k in 0..nv {
            out[k] = vs[k];
            out[nv + k] = data.ddq[k];
        }
        if lie && stage > 0 {
            dexp_inv_left(&theta.as_slice()[..6], &mut out.as_mut_slice()[..6]);
        }
        data.rk_theta = theta;
        data.rk_q = qs;
        data.rk_v = vs;
    }
    let mut theta = std::mem::take(&mut data.rk_theta);
    for k in 0..2 * nv {
        theta[k] = dt / 6.0
            * (data.rk_k[0][k] + 2.0 * data.rk_k[1][k] + 2.0 * data.rk_k[2][k] + data.rk_k[3][k]);
    }
    let mut qs = std::mem::take(&mut data.rk_q);
    integrate(model, q, &theta.as_slice()[..nv], 1.0, qs.as_mut_slice());
    q.copy_from_slice(qs.as_slice());
    for k in 0..nv {
        v[k] += theta[nv + k];
    }
    data.rk_theta = theta;
    data.rk_q = qs;
}
