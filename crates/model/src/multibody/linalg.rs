//! Joint-space linear algebra: the mass matrix's sparse `Lᵀ D L` factorisation
//! (Featherstone §6.5: the "LTDL" factorisation of Table 6.3 and the back-substitutions of Table 6.4),
//! which exploits the branches of the tree: `L` has the sparsity of the expanded parent
//! array, so no fill-in occurs and the cost is `Σ depth²` instead of `nv³ / 6`.
//!
//! On a chain (a single arm) it is the dense factorisation; on a tree it skips the
//! entries between branches, which are zero in `M`. The benchmark `joint_space` compares it
//! with nalgebra's and faer's dense Cholesky factorisations (`docs/model.md`).

use super::model::{Data, Model};

pub(crate) const NONE: usize = usize::MAX;

/// Factorises `M = Lᵀ D L` in place of a copy of `data.M` (`data.ltdl`): `D` on the
/// diagonal, `L`'s strictly lower entries `L_ki` stored transposed, at `(i, k)` above it
/// (`L` unit lower triangular, with the sparsity of the expanded parent array; column-major
/// storage makes each row of `L` contiguous there).
///
/// # Errors
/// `(index, pivot)` of the first pivot `D_kk` that is not `> 0` (M not positive definite).
pub fn ltdl_factor(model: &Model, data: &mut Data) -> Result<(), (usize, f64)> {
    let (lambda, run) = (&model.dof_parent, &model.run_start);
    let n = model.nv;
    data.ltdl.copy_from(&data.M);
    // Column-major: entry (r, c) at c n + r. M is symmetric, so the entries H_kj (j < k)
    // of row k are read and written in column k as H_jk, contiguous; the ancestors of a
    // dof come in a few runs of consecutive indices, so the inner loop is an axpy over
    // slices.
    let h = data.ltdl.as_mut_slice();
    for k in (0..n).rev() {
        let hkk = h[k * n + k];
        if !(hkk > 0.0) {
            return Err((k, hkk));
        }
        let inv = 1.0 / hkk;
        // Columns i < k come before column k in memory.
        let (head, tail) = h.split_at_mut(k * n);
        let col_k = &mut tail[..n];
        let mut i = lambda[k];
        while i != NONE {
            // a = H_ki / H_kk; row i's entries H_ij (j ≤ i, its ancestors) lose H_kj a.
            let a = col_k[i] * inv;
            let col_i = &mut head[i * n..(i + 1) * n];
            let mut hi = i;
            loop {
                let lo = run[hi];
                for (x, y) in col_i[lo..=hi].iter_mut().zip(&col_k[lo..=hi]) {
                    *x -= y * a;
                }
                hi = lambda[lo];
                if hi == NONE {
                    break;
                }
            }
            col_k[i] = a;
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
    let (lambda, run) = (&model.dof_parent, &model.run_start);
    let n = model.nv;
    // L_ij (i > j) is kept at (j, i) of the column-major array: column i, row j.
    let l = data.ltdl.as_slice();
    // Lᵀ y = b, from the leaves: b_j −= L_ij b_i for the ancestors j of i.
    for i in (0..n).rev() {
        let bi = b[i];
        let col = &l[i * n..(i + 1) * n];
        let mut hi = lambda[i];
        while hi != NONE {
            let lo = run[hi];
            for (x, y) in b[lo..=hi].iter_mut().zip(&col[lo..=hi]) {
                *x -= y * bi;
            }
            hi = lambda[lo];
        }
    }
    for i in 0..n {
        b[i] /= l[i * n + i];
    }
    // L x = y, from the root: x_i = y_i − Σ_j L_ij x_j over the ancestors j.
    for i in 0..n {
        let col = &l[i * n..(i + 1) * n];
        let mut s = b[i];
        let mut hi = lambda[i];
        while hi != NONE {
            let lo = run[hi];
            for (x, y) in col[lo..=hi].iter().zip(&b[lo..=hi]) {
                s -= x * y;
            }
            hi = lambda[lo];
        }
        b[i] = s;
    }
}

/// Solves `M X = B` for `width` right-hand sides at once with the factors `l` of
/// [`ltdl_factor`] (column-major nv × nv): `rows` holds `B` row by row (nv rows of `width`
/// contiguous entries) and is overwritten by `X`. The same sweeps as [`ltdl_solve`], each
/// step an axpy over a whole row.
pub(crate) fn solve_factored_rows(model: &Model, l: &[f64], rows: &mut [f64], width: usize) {
    let lambda = &model.dof_parent;
    let n = model.nv;
    debug_assert_eq!(rows.len(), n * width);
    // Lᵀ Y = B, from the leaves: row j −= L_ij row i for the ancestors j < i of i.
    for i in (0..n).rev() {
        let (head, tail) = rows.split_at_mut(i * width);
        let row_i = &tail[..width];
        let mut j = lambda[i];
        while j != NONE {
            let a = l[i * n + j];
            for (x, y) in head[j * width..(j + 1) * width].iter_mut().zip(row_i) {
                *x -= a * y;
            }
            j = lambda[j];
        }
    }
    for i in 0..n {
        let d = 1.0 / l[i * n + i];
        for x in &mut rows[i * width..(i + 1) * width] {
            *x *= d;
        }
    }
    // L X = Y, from the root: row i −= L_ij row j over the ancestors j.
    for i in 0..n {
        let (head, tail) = rows.split_at_mut(i * width);
        let row_i = &mut tail[..width];
        let mut j = lambda[i];
        while j != NONE {
            let a = l[i * n + j];
            for (x, y) in row_i.iter_mut().zip(&head[j * width..(j + 1) * width]) {
                *x -= a * y;
            }
            j = lambda[j];
        }
    }
}
