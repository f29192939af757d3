//! Joint-space linear algebra: the mass matrix's sparse `Lᵀ D L` factorisation
//! (Featherstone §6.5, Algorithm 6.3 "LTDL" and the back-substitutions of Table 6.4),
//! which exploits the branches of the tree: `L` has the sparsity of the expanded parent
//! array, so no fill-in occurs and the cost is `Σ depth²` instead of `nv³ / 6`.
//!
//! On a chain (a single arm) it is the dense factorisation; on a tree it skips the
//! entries between branches, which are zero in `M`. The benchmark `joint_space` compares it
//! with nalgebra's and faer's dense Cholesky factorisations (`docs/model.md`).

use super::model::{Data, Model};

const NONE: usize = usize::MAX;

/// Factorises `M = Lᵀ D L` in place of a copy of `data.M` (`data.ltdl`): `D` on the
/// diagonal, `L`'s strictly lower entries `L_ki` stored transposed, at `(i, k)` above it
/// (`L` unit lower triangular, with the sparsity of the expanded parent array; column-major
/// storage makes each row of `L` contiguous there).
///
/// # Errors
/// `(index, pivot)` of the first pivot `D_kk` that is not `> 0` (M not positive definite).
pub fn ltdl_factor(model: &Model, data: &mut Data) -> Result<(), (usize, f64)> {
    let lambda = &model.dof_parent;
    let n = model.nv;
    data.ltdl.copy_from(&data.M);
    // Column-major: entry (r, c) at c n + r. M is symmetric, so the row-k entries H_kj of
    // the lower triangle can be read and written in column k as H_jk (contiguous).
    let h = data.ltdl.as_mut_slice();
    for k in (0..n).rev() {
        let col_k = k * n;
        let hkk = h[col_k + k];
        if !(hkk > 0.0) {
            return Err((k, hkk));
        }
        let inv = 1.0 / hkk;
        let mut i = lambda[k];
        while i != NONE {
            // a = H_ki / H_kk, kept in the upper triangle H_ik (= H_ki by symmetry).
            let a = h[col_k + i] * inv;
            let mut j = i;
            while j != NONE {
                h[i * n + j] -= h[col_k + j] * a;
                j = lambda[j];
            }
            h[col_k + i] = a;
            i = lambda[i];
        }
    }
    Ok(())
}

/// Solves `M x = b` with the factors of [`ltdl_factor`]; `x` overwrites `b`.
///
/// # Panics
/// If `b.len() != model.nv()`.
pub fn ltdl_solve(model: &Model, data: &Data, b: &mut [f64]) {
    assert_eq!(b.len(), model.nv, "b has {} entries, expected nv", b.len());
    let lambda = &model.dof_parent;
    let n = model.nv;
    // L_ij (i > j) is kept at (j, i) of the column-major array: column i, row j.
    let l = data.ltdl.as_slice();
    // Lᵀ y = b, from the leaves.
    for i in (0..n).rev() {
        let mut j = lambda[i];
        let bi = b[i];
        while j != NONE {
            b[j] -= l[i * n + j] * bi;
            j = lambda[j];
        }
    }
    for i in 0..n {
        b[i] /= l[i * n + i];
    }
    // L x = y, from the root.
    for i in 0..n {
        let mut j = lambda[i];
        let mut s = b[i];
        while j != NONE {
            s -= l[i * n + j] * b[j];
            j = lambda[j];
        }
        b[i] = s;
    }
}
