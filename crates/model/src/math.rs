//! Fixed-size linear-algebra aliases used on the hot path (no allocation).

use nalgebra::{SMatrix, SVector};

/// Number of generalised coordinates, `n = 6`: `q = (x_c, y_c, θ, y1, y2, y3)`.
pub const N: usize = 6;
/// Number of controls, `m = 11`: eight thruster forces and three joint torques.
pub const M: usize = 11;

/// A 2-vector (planar position, velocity or force).
pub type Vec2 = SVector<f64, 2>;
/// A vector of generalised coordinates or forces, dimension `n = 6`.
pub type Vec6 = SVector<f64, N>;
/// A control vector, dimension `m = 11`.
pub type Vec11 = SVector<f64, M>;
/// An `n × n` matrix (mass matrix, extended Jacobian).
pub type Mat6 = SMatrix<f64, N, N>;
/// The `n × m` control matrix `B(q)`.
pub type Mat6x11 = SMatrix<f64, N, M>;
/// A `2 × n` point Jacobian.
pub type Mat2x6 = SMatrix<f64, 2, N>;

/// Solves `A x = b` for a symmetric positive definite `A` (only its lower triangle is read)
/// by the square-root-free Cholesky factorisation `A = L D Lᵀ` (`L` unit lower, `D`
/// diagonal); `None` if a pivot `D_jj` is not `> 0` (including NaN), i.e. exactly when the
/// classic `L Lᵀ` factorisation fails (`D_jj` is the square of its pivot). For the small
/// fixed sizes of the hot path this is several times cheaper than the general
/// factorisation object, and it keeps the `K` square roots off the critical path.
pub fn cholesky_solve<const K: usize>(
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
        for k in 0..K {
            if k > i {
                s -= l[k][i] * x[k];
            }
        }
        x[i] = s;
    }
    Some(SVector::from(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solve_matches_nalgebra_and_rejects_indefinite() {
        let r = Mat6::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.61).sin());
        let a = r * r.transpose() + Mat6::identity() * 0.1;
        let b = Vec6::from_fn(|i, _| i as f64 - 2.5);
        let x = cholesky_solve(&a, &b).unwrap();
        let want = a.cholesky().unwrap().solve(&b);
        assert!((x - want).amax() < 1e-12 * want.amax(), "{x} vs {want}");
        assert!((a * x - b).amax() < 1e-12);
        let mut indefinite = a;
        indefinite[(3, 3)] = -1.0;
        assert!(cholesky_solve(&indefinite, &b).is_none());
        assert!(cholesky_solve(&(a * f64::NAN), &b).is_none());
    }
}
