//! The linear solvers of the Rosenbrock–W stepper: a dense LU of the iteration matrix, and the
//! closed loop's second-order structure reduced to one `n × n` system.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMul, DimProd, OMatrix, OVector, U1, U3};

/// A factorised iteration matrix `σI − W` (`σ = 1/(γh)`) of a Rosenbrock–W step.
pub trait IterationMatrix<D: Dim>: Sized
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// Factorises `σI − jac`.
    fn factor(jac: &OMatrix<f64, D, D>, sigma: f64) -> Self;
    /// `(σI − W)⁻¹ b`, or `None` if the matrix is singular.
    fn solve(&self, b: &OVector<f64, D>) -> Option<OVector<f64, D>>;
}

/// LU factorisation with partial pivoting `P A = L U` of a small dense matrix (`L` unit lower
/// and `U` stored together; `solve` runs both substitutions as column updates). `solve`
/// returns `None` if a pivot is zero or not finite. As an [`IterationMatrix`] it factorises
/// the whole matrix.
#[derive(Debug, Clone)]
pub struct DenseLu<D: Dim>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// `(L + U − I)`.
    lu: OMatrix<f64, D, D>,
    /// `1 / U[k, k]`.
    inv_pivot: OVector<f64, D>,
    perm: OVector<usize, D>,
    singular: bool,
}

impl<D: Dim> DenseLu<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// Factorises `a`.
    pub fn new(a: &OMatrix<f64, D, D>) -> Self {
        let (d, _) = a.shape_generic();
        let n = d.value();
        let mut lu = a.clone();
        let mut perm = OVector::<usize, D>::from_fn_generic(d, U1, |i, _| i);
        let mut singular = false;
        for k in 0..n {
            let mut p = k;
            for r in k + 1..n {
                if lu[(r, k)].abs() > lu[(p, k)].abs() {
                    p = r;
                }
            }
            if !(lu[(p, k)] != 0.0 && lu[(p, k)].is_finite()) {
                singular = true;
                break;
            }
            lu.swap_rows(k, p);
            perm.swap_rows(k, p);
            let inv = 1.0 / lu[(k, k)];
            for r in k + 1..n {
                let m = lu[(r, k)] * inv;
                lu[(r, k)] = m;
                if m != 0.0 {
                    for c in k + 1..n {
                        lu[(r, c)] -= m * lu[(k, c)];
                    }
                }
            }
        }
        let inv_pivot = OVector::<f64, D>::from_fn_generic(d, U1, |k, _| 1.0 / lu[(k, k)]);
        Self {
            lu,
            inv_pivot,
            perm,
            singular,
        }
    }

    /// `A⁻¹ b`, or `None` if `A` is singular.
    pub fn solve(&self, b: &OVector<f64, D>) -> Option<OVector<f64, D>> {
        if self.singular {
            return None;
        }
        let n = b.len();
        let mut x = b.clone();
        for (i, &p) in self.perm.iter().enumerate() {
            x[i] = b[p];
        }
        // L y = P b, column by column.
        for k in 0..n {
            let xk = x[k];
            let col = self.lu.column(k);
            for i in k + 1..n {
                x[i] -= col[i] * xk;
            }
        }
        // U x = y, column by column from the last.
        for k in (0..n).rev() {
            let col = self.lu.column(k);
            x[k] *= self.inv_pivot[k];
            let xk = x[k];
            for i in 0..k {
                x[i] -= col[i] * xk;
            }
        }
        Some(x)
    }
}

impl<D: Dim> IterationMatrix<D> for DenseLu<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    fn factor(jac: &OMatrix<f64, D, D>, sigma: f64) -> Self {
        let (d, _) = jac.shape_generic();
        Self::new(&(OMatrix::<f64, D, D>::identity_generic(d, d) * sigma - jac))
    }

    fn solve(&self, b: &OVector<f64, D>) -> Option<OVector<f64, D>> {
        DenseLu::solve(self, b)
    }
}

/// The iteration matrix of a second-order structure ([`crate::Structure::SecondOrder`]),
/// reduced to `n × n` (`n = nv`, the state is `3 nv`). With `u = (a, b, c)` and `r` split as
/// `x = (ξ, v, z)`, the Jacobian is `W = [[0, I, 0], [A_ξ, A_v, A_z], [Z_ξ, Z_v, 0]]`: the first
/// `n` rows of `f` are `v` itself, and `ż` does not depend on `z`. Eliminating `a` and `c`
/// from `(σI − W) u = r` leaves
/// `S b = r_b + σ⁻¹ (A_ξ r_a + A_z (r_c + σ⁻¹ Z_ξ r_a))`,
/// `S = σI − A_v − σ⁻¹ A_ξ − σ⁻¹ A_z (σ⁻¹ Z_ξ + Z_v)`,
/// then `a = (r_a + b)/σ`, `c = (r_c + Z_ξ a + Z_v b)/σ`. The first `n` rows and the block
/// `∂ż/∂z` of the given Jacobian are not read.
#[derive(Debug, Clone)]
pub struct KinematicLu<Nv: Dim>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    lu: DenseLu<Nv>,
    a_q: OMatrix<f64, Nv, Nv>,
    a_z: OMatrix<f64, Nv, Nv>,
    z_q: OMatrix<f64, Nv, Nv>,
    z_qd: OMatrix<f64, Nv, Nv>,
    inv_sigma: f64,
}

impl<Nv: DimMul<U3>> IterationMatrix<DimProd<Nv, U3>> for KinematicLu<Nv>
where
    DefaultAllocator: Allocator<Nv>
        + Allocator<Nv, Nv>
        + Allocator<DimProd<Nv, U3>>
        + Allocator<DimProd<Nv, U3>, DimProd<Nv, U3>>,
{
    fn factor(jac: &OMatrix<f64, DimProd<Nv, U3>, DimProd<Nv, U3>>, sigma: f64) -> Self {
        let nv = Nv::from_usize(jac.nrows() / 3);
        let n = nv.value();
        let inv_sigma = 1.0 / sigma;
        let block = |r: usize, c: usize| {
            OMatrix::<f64, Nv, Nv>::from_fn_generic(nv, nv, |i, j| jac[(r + i, c + j)])
        };
        let (a_q, a_z) = (block(n, 0), block(n, 2 * n));
        let (z_q, z_qd) = (block(2 * n, 0), block(2 * n, n));
        // S = σI − A_v − σ⁻¹ (A_ξ + A_z G), G = σ⁻¹ Z_ξ + Z_v, written out.
        let g = OMatrix::<f64, Nv, Nv>::from_fn_generic(nv, nv, |k, j| {
            z_q[(k, j)] * inv_sigma + z_qd[(k, j)]
        });
        let mut s = OMatrix::<f64, Nv, Nv>::zeros_generic(nv, nv);
        let mut acc = OVector::<f64, Nv>::zeros_generic(nv, U1);
        for i in 0..n {
            acc.fill(0.0);
            for k in 0..n {
                let a = a_z[(i, k)];
                for j in 0..n {
                    acc[j] += a * g[(k, j)];
                }
            }
            for j in 0..n {
                s[(i, j)] = -jac[(n + i, n + j)] - (a_q[(i, j)] + acc[j]) * inv_sigma;
            }
            s[(i, i)] += sigma;
        }
        Self {
            lu: DenseLu::new(&s),
            a_q,
            a_z,
            z_q,
            z_qd,
            inv_sigma,
        }
    }

    fn solve(&self, r: &OVector<f64, DimProd<Nv, U3>>) -> Option<OVector<f64, DimProd<Nv, U3>>> {
        let (nv, _) = self.a_q.shape_generic();
        let n = nv.value();
        let part = |k: usize| r.generic_view((k * n, 0), (nv, U1)).into_owned();
        let (r_a, r_b, r_c) = (part(0), part(1), part(2));
        let w = &r_c + &self.z_q * (&r_a * self.inv_sigma);
        let b = self
            .lu
            .solve(&(r_b + (&self.a_q * &r_a + &self.a_z * w) * self.inv_sigma))?;
        let a = (r_a + &b) * self.inv_sigma;
        let c = (r_c + &self.z_q * &a + &self.z_qd * &b) * self.inv_sigma;
        let mut u = OVector::<f64, DimProd<Nv, U3>>::zeros_generic(nv.mul(U3), U1);
        u.generic_view_mut((0, 0), (nv, U1)).copy_from(&a);
        u.generic_view_mut((n, 0), (nv, U1)).copy_from(&b);
        u.generic_view_mut((2 * n, 0), (nv, U1)).copy_from(&c);
        Some(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, SVector, U6};

    type Jac = SMatrix<f64, 18, 18>;
    type State = SVector<f64, 18>;

    #[test]
    fn dense_lu_solves_like_nalgebra_and_flags_singular() {
        let a = Jac::from_fn(|r, c| (((r * 18 + c) * (r + 3 * c + 1)) as f64 * 0.37).sin());
        let b = State::from_fn(|i, _| i as f64 - 7.0);
        let x = DenseLu::new(&a).solve(&b).unwrap();
        let want = a.lu().solve(&b).unwrap();
        assert!(
            (x - want).amax() < 1e-9 * want.amax(),
            "{}",
            (x - want).amax()
        );
        assert!((a * x - b).amax() < 1e-9);
        let mut sing = a;
        let row = sing.row(2).into_owned();
        sing.set_row(5, &row);
        let lu = DenseLu::new(&sing);
        assert!(lu.singular || lu.solve(&b).is_some_and(|x| x.amax() > 1e10));
        // Exactly singular (a zero column): refused.
        let mut zero = a;
        zero.set_column(4, &State::zeros());
        assert!(DenseLu::new(&zero).solve(&b).is_none());
    }

    #[test]
    fn kinematic_lu_solves_the_full_iteration_matrix() {
        // A Jacobian with the closed loop's structure: rows 0..6 are [0 I 0], ∂ż/∂z = 0.
        let mut w = Jac::from_fn(|r, c| (((r * 18 + c) * (r + 3 * c + 1)) as f64 * 0.37).sin());
        for r in 0..6 {
            for c in 0..18 {
                w[(r, c)] = if c == r + 6 { 1.0 } else { 0.0 };
            }
        }
        w.fixed_view_mut::<6, 6>(12, 12).fill(0.0);
        let b = State::from_fn(|i, _| i as f64 - 7.0);
        for sigma in [0.5, 3.0, 1e4] {
            let want = <DenseLu<_> as IterationMatrix<_>>::factor(&w, sigma)
                .solve(&b)
                .unwrap();
            let got = <KinematicLu<U6> as IterationMatrix<_>>::factor(&w, sigma)
                .solve(&b)
                .unwrap();
            assert!(
                (got - want).amax() < 1e-11 * want.amax(),
                "σ = {sigma}: {}",
                (got - want).amax()
            );
        }
    }
}
