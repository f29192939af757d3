//! The linear solvers of the Rosenbrock–W stepper: a dense LU of the iteration matrix, and the
//! closed loop's second-order structure reduced to one `n × n` system.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMul, DimProd, OMatrix, OVector, U1, U3};

/// A factorised iteration matrix `σI − W` (`σ = 1/(γh)`) of a Rosenbrock–W step, with every
/// buffer allocated once ([`IterationMatrix::new`]): factorising and solving allocate nothing.
pub trait IterationMatrix<D: Dim>: Sized
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// The buffers for a system of dimension `n` (not yet factorised: singular).
    fn new(n: D) -> Self;
    /// Factorises `σI − jac`.
    fn factor(&mut self, jac: &OMatrix<f64, D, D>, sigma: f64);
    /// `b ← (σI − W)⁻¹ b`; `false` if the matrix is singular.
    fn solve(&mut self, b: &mut OVector<f64, D>) -> bool;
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
    /// The permuted right-hand side of an in-place solve.
    work: OVector<f64, D>,
}

impl<D: Dim> DenseLu<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// Factorises `a`.
    pub fn new(a: &OMatrix<f64, D, D>) -> Self {
        let (d, _) = a.shape_generic();
        let mut lu = Self::buffers(d);
        lu.factor_matrix(a);
        lu
    }

    /// The buffers of dimension `d`, not factorised.
    fn buffers(d: D) -> Self {
        Self {
            lu: OMatrix::<f64, D, D>::zeros_generic(d, d),
            inv_pivot: OVector::<f64, D>::zeros_generic(d, U1),
            perm: OVector::<usize, D>::from_fn_generic(d, U1, |i, _| i),
            singular: true,
            work: OVector::<f64, D>::zeros_generic(d, U1),
        }
    }

    /// Factorises `a` into the buffers.
    fn factor_matrix(&mut self, a: &OMatrix<f64, D, D>) {
        self.lu.copy_from(a);
        self.factor_in_place();
    }

    /// Factorises the matrix in `self.lu`.
    fn factor_in_place(&mut self) {
        let lu = &mut self.lu;
        let n = lu.nrows();
        for (i, p) in self.perm.iter_mut().enumerate() {
            *p = i;
        }
        self.singular = false;
        for k in 0..n {
            let mut p = k;
            for r in k + 1..n {
                if lu[(r, k)].abs() > lu[(p, k)].abs() {
                    p = r;
                }
            }
            if !(lu[(p, k)] != 0.0 && lu[(p, k)].is_finite()) {
                self.singular = true;
                break;
            }
            lu.swap_rows(k, p);
            self.perm.swap_rows(k, p);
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
        for k in 0..n {
            self.inv_pivot[k] = 1.0 / lu[(k, k)];
        }
    }

    /// `A⁻¹ b`, or `None` if `A` is singular.
    pub fn solve(&self, b: &OVector<f64, D>) -> Option<OVector<f64, D>> {
        let mut x = b.clone();
        let mut work = b.clone();
        substitute(
            &self.lu,
            &self.inv_pivot,
            &self.perm,
            self.singular,
            &mut x,
            &mut work,
        )
        .then_some(x)
    }

    /// `x ← A⁻¹ x`; `false` if `A` is singular.
    pub fn solve_in_place(&mut self, x: &mut OVector<f64, D>) -> bool {
        let Self {
            lu,
            inv_pivot,
            perm,
            singular,
            work,
        } = self;
        substitute(lu, inv_pivot, perm, *singular, x, work)
    }
}

/// The two substitutions of [`DenseLu`] on `x`, with `work` for the permuted copy.
fn substitute<D: Dim>(
    lu: &OMatrix<f64, D, D>,
    inv_pivot: &OVector<f64, D>,
    perm: &OVector<usize, D>,
    singular: bool,
    x: &mut OVector<f64, D>,
    work: &mut OVector<f64, D>,
) -> bool
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    if singular {
        return false;
    }
    let n = x.len();
    work.copy_from(x);
    for (i, &p) in perm.iter().enumerate() {
        x[i] = work[p];
    }
    // L y = P b, column by column.
    for k in 0..n {
        let xk = x[k];
        let col = lu.column(k);
        for i in k + 1..n {
            x[i] -= col[i] * xk;
        }
    }
    // U x = y, column by column from the last.
    for k in (0..n).rev() {
        let col = lu.column(k);
        x[k] *= inv_pivot[k];
        let xk = x[k];
        for i in 0..k {
            x[i] -= col[i] * xk;
        }
    }
    true
}

/// Row `i` of the product `m v`, summed as nalgebra's `gemv` does (the first column's term,
/// then each next one added), so that the result equals `(m * v)[i]` bit for bit.
#[inline(always)]
fn row_times<Nv: Dim>(m: &OMatrix<f64, Nv, Nv>, i: usize, v: impl Fn(usize) -> f64) -> f64
where
    DefaultAllocator: Allocator<Nv, Nv>,
{
    let mut acc = m[(i, 0)] * v(0);
    for k in 1..m.ncols() {
        acc += m[(i, k)] * v(k);
    }
    acc
}

impl<D: Dim> IterationMatrix<D> for DenseLu<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    fn new(n: D) -> Self {
        Self::buffers(n)
    }

    fn factor(&mut self, jac: &OMatrix<f64, D, D>, sigma: f64) {
        self.lu.zip_apply(jac, |a, j| *a = 0.0 - j);
        for k in 0..self.lu.nrows() {
            self.lu[(k, k)] += sigma;
        }
        self.factor_in_place();
    }

    fn solve(&mut self, b: &mut OVector<f64, D>) -> bool {
        self.solve_in_place(b)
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
/// `∂ż/∂z` of the given Jacobian are not read. Every buffer is allocated once.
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
    /// `G = σ⁻¹ Z_ξ + Z_v` while factorising.
    g: OMatrix<f64, Nv, Nv>,
    /// Blocks `(r_a, b, r_c)` of a solve, then `(a, b, c)`.
    parts: [OVector<f64, Nv>; 3],
    /// A product of a solve.
    tmp: OVector<f64, Nv>,
    inv_sigma: f64,
}

impl<Nv: DimMul<U3>> IterationMatrix<DimProd<Nv, U3>> for KinematicLu<Nv>
where
    DefaultAllocator: Allocator<Nv>
        + Allocator<Nv, Nv>
        + Allocator<DimProd<Nv, U3>>
        + Allocator<DimProd<Nv, U3>, DimProd<Nv, U3>>,
{
    fn new(n: DimProd<Nv, U3>) -> Self {
        let nv = Nv::from_usize(n.value() / 3);
        let zeros = || OMatrix::<f64, Nv, Nv>::zeros_generic(nv, nv);
        let zero = || OVector::<f64, Nv>::zeros_generic(nv, U1);
        Self {
            lu: DenseLu::buffers(nv),
            a_q: zeros(),
            a_z: zeros(),
            z_q: zeros(),
            z_qd: zeros(),
            g: zeros(),
            parts: [zero(), zero(), zero()],
            tmp: zero(),
            inv_sigma: 0.0,
        }
    }

    fn factor(&mut self, jac: &OMatrix<f64, DimProd<Nv, U3>, DimProd<Nv, U3>>, sigma: f64) {
        let n = self.a_q.nrows();
        let inv_sigma = 1.0 / sigma;
        let block = |m: &mut OMatrix<f64, Nv, Nv>, r: usize, c: usize| {
            for j in 0..n {
                for i in 0..n {
                    m[(i, j)] = jac[(r + i, c + j)];
                }
            }
        };
        block(&mut self.a_q, n, 0);
        block(&mut self.a_z, n, 2 * n);
        block(&mut self.z_q, 2 * n, 0);
        block(&mut self.z_qd, 2 * n, n);
        // S = σI − A_v − σ⁻¹ (A_ξ + A_z G), G = σ⁻¹ Z_ξ + Z_v, written out.
        let g = &mut self.g;
        g.zip_zip_apply(&self.z_q, &self.z_qd, |g, q, qd| *g = q * inv_sigma + qd);
        let s = &mut self.lu.lu;
        let acc = &mut self.tmp;
        for i in 0..n {
            acc.fill(0.0);
            for k in 0..n {
                let a = self.a_z[(i, k)];
                for j in 0..n {
                    acc[j] += a * g[(k, j)];
                }
            }
            for j in 0..n {
                s[(i, j)] = -jac[(n + i, n + j)] - (self.a_q[(i, j)] + acc[j]) * inv_sigma;
            }
            s[(i, i)] += sigma;
        }
        self.lu.factor_in_place();
        self.inv_sigma = inv_sigma;
    }

    fn solve(&mut self, r: &mut OVector<f64, DimProd<Nv, U3>>) -> bool {
        let n = self.a_q.nrows();
        let inv_sigma = self.inv_sigma;
        let [r_a, b, r_c] = &mut self.parts;
        for i in 0..n {
            r_a[i] = r[i];
            b[i] = r[n + i];
            r_c[i] = r[2 * n + i];
        }
        let tmp = &mut self.tmp;
        // w = r_c + Z_ξ (r_a σ⁻¹); b ← r_b + (A_ξ r_a + A_z w) σ⁻¹.
        for i in 0..n {
            tmp[i] = r_c[i] + row_times(&self.z_q, i, |k| r_a[k] * inv_sigma);
        }
        for i in 0..n {
            let aq = row_times(&self.a_q, i, |k| r_a[k]);
            let az = row_times(&self.a_z, i, |k| tmp[k]);
            b[i] += (aq + az) * inv_sigma;
        }
        if !self.lu.solve_in_place(b) {
            return false;
        }
        // a = (r_a + b) σ⁻¹; c = (r_c + Z_ξ a + Z_v b) σ⁻¹.
        for i in 0..n {
            r_a[i] = (r_a[i] + b[i]) * inv_sigma;
        }
        for i in 0..n {
            let zq = row_times(&self.z_q, i, |k| r_a[k]);
            let zqd = row_times(&self.z_qd, i, |k| b[k]);
            r_c[i] = (r_c[i] + zq) + zqd;
            r_c[i] *= inv_sigma;
        }
        for i in 0..n {
            r[i] = r_a[i];
            r[n + i] = b[i];
            r[2 * n + i] = r_c[i];
        }
        true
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
            let mut dense = <DenseLu<_> as IterationMatrix<_>>::new(nalgebra::U18);
            dense.factor(&w, sigma);
            let mut want = b;
            assert!(IterationMatrix::solve(&mut dense, &mut want));
            let mut kin = <KinematicLu<U6> as IterationMatrix<_>>::new(nalgebra::U18);
            kin.factor(&w, sigma);
            let mut got = b;
            assert!(kin.solve(&mut got));
            assert!(
                (got - want).amax() < 1e-11 * want.amax(),
                "σ = {sigma}: {}",
                (got - want).amax()
            );
        }
    }
}
