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

/// The iteration matrix of a closed loop's second-order structure,
/// reduced to `n × n` (`n = nv`, the state is `3 nv`). With `u = (a, b, c)` and `r` split as
/// `x = (ξ, v, z)`, the Jacobian is `W = [[0, I, 0], [A_ξ, A_v, A_z], [Z_ξ, Z_v, 0]]`: the first
/// `n` rows of `f` are `v` itself, and `ż` does not depend on `z`. Eliminating `a` and `c`
/// from `(σI − W) u = r` leaves
/// `S b = r_b + σ⁻¹ (A_ξ r_a + A_z (r_c + σ⁻¹ Z_ξ r_a))`,
/// `S = σI − A_v − σ⁻¹ A_ξ − σ⁻¹ A_z (σ⁻¹ Z_ξ + Z_v)`,
/// then `a = (r_a + b)/σ`, `c = (r_c + Z_ξ a + Z_v b)/σ`. The first `n` rows and the block
/// `∂ż/∂z` of the given Jacobian are not read. Every buffer is allocated once.
///
/// A robot sized at run time (`Nv = Dyn`) with `nv ≤ 16` is served by kernels
/// compiled for its `nv` (chosen once, in [`IterationMatrix::new`]), which do the same
/// floating-point operations in the same order as the run-time-size code: each product's
/// terms are summed in the same order, each factorisation step is the same, so the results
/// are equal bit for bit. Compile-time sizes keep the generic code.
#[derive(Debug)]
pub struct KinematicLu<Nv: Dim>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    kind: Kind<Nv>,
}

/// The largest `nv` with a kernel of its own size (larger run-time sizes take the generic
/// code): the largest size the factorisation module compiles on its own.
const FIXED_NV_MAX: usize = spacemanip_linalg::FIXED_SIZE_MAX;

/// The generic storage of a [`KinematicLu`], or a kernel of fixed size.
#[derive(Debug)]
enum Kind<Nv: Dim>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    General(General<Nv>),
    Fixed(Box<dyn Kernel>),
}

impl<Nv: Dim> Clone for KinematicLu<Nv>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    fn clone(&self) -> Self {
        Self {
            kind: match &self.kind {
                Kind::General(g) => Kind::General(g.clone()),
                Kind::Fixed(k) => Kind::Fixed(k.boxed_clone()),
            },
        }
    }
}

/// [`KinematicLu`] on matrices of the plant's dimension type.
#[derive(Debug, Clone)]
struct General<Nv: Dim>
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

impl<Nv: Dim> KinematicLu<Nv>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    /// The buffers for `nv`, on the generic code whatever the size.
    fn general(nv: Nv) -> Self {
        let zeros = || OMatrix::<f64, Nv, Nv>::zeros_generic(nv, nv);
        let zero = || OVector::<f64, Nv>::zeros_generic(nv, U1);
        Self {
            kind: Kind::General(General {
                lu: DenseLu::buffers(nv),
                a_q: zeros(),
                a_z: zeros(),
                z_q: zeros(),
                z_qd: zeros(),
                g: zeros(),
                parts: [zero(), zero(), zero()],
                tmp: zero(),
                inv_sigma: 0.0,
            }),
        }
    }

    /// Whether a kernel of fixed size serves this matrix.
    #[cfg(test)]
    fn is_fixed_size(&self) -> bool {
        matches!(self.kind, Kind::Fixed(_))
    }
}

impl<Nv: DimMul<U3>> IterationMatrix<DimProd<Nv, U3>> for KinematicLu<Nv>
where
    DefaultAllocator: Allocator<Nv>
        + Allocator<Nv, Nv>
        + Allocator<DimProd<Nv, U3>>
        + Allocator<DimProd<Nv, U3>, DimProd<Nv, U3>>,
{
    fn new(n: DimProd<Nv, U3>) -> Self {
        let nv = n.value() / 3;
        // Compile-time sizes are already fixed; a run-time size gets its kernel if it has one.
        if Nv::try_to_usize().is_none()
            && let Some(kernel) = fixed_kernel(nv)
        {
            return Self {
                kind: Kind::Fixed(kernel),
            };
        }
        Self::general(Nv::from_usize(nv))
    }

    fn factor(&mut self, jac: &OMatrix<f64, DimProd<Nv, U3>, DimProd<Nv, U3>>, sigma: f64) {
        match &mut self.kind {
            Kind::General(g) => g.factor(jac, sigma),
            Kind::Fixed(k) => k.factor(jac.as_slice(), sigma),
        }
    }

    fn solve(&mut self, r: &mut OVector<f64, DimProd<Nv, U3>>) -> bool {
        match &mut self.kind {
            Kind::General(g) => g.solve(r),
            Kind::Fixed(k) => k.solve(r.as_mut_slice()),
        }
    }
}

impl<Nv: Dim> General<Nv>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    fn factor<D: Dim>(&mut self, jac: &OMatrix<f64, D, D>, sigma: f64)
    where
        DefaultAllocator: Allocator<D, D>,
    {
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

    fn solve<D: Dim>(&mut self, r: &mut OVector<f64, D>) -> bool
    where
        DefaultAllocator: Allocator<D>,
    {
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

/// [`KinematicLu`]'s factorisation and solve at one fixed `nv`, on the column-major storage
/// of the `3nv × 3nv` Jacobian and the `3nv` right-hand side.
trait Kernel: std::fmt::Debug + Send + Sync {
    /// Factorises `S` of `jac` (column-major, `3nv × 3nv`) at `σ`.
    fn factor(&mut self, jac: &[f64], sigma: f64);
    /// `r ← (σI − W)⁻¹ r` (`3nv` values); `false` if `S` is singular.
    fn solve(&mut self, r: &mut [f64]) -> bool;
    /// A copy in a box of its own.
    fn boxed_clone(&self) -> Box<dyn Kernel>;
}

/// The kernel for `nv` if there is one (`1 ≤ nv ≤` [`FIXED_NV_MAX`]).
fn fixed_kernel(nv: usize) -> Option<Box<dyn Kernel>> {
    macro_rules! sizes {
        ($($n:literal)*) => {
            match nv {
                $($n => Some(Box::new(Fixed::<$n>::new()) as Box<dyn Kernel>),)*
                _ => None,
            }
        };
    }
    let kernel = sizes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    debug_assert_eq!(kernel.is_some(), (1..=FIXED_NV_MAX).contains(&nv));
    kernel
}

/// A square matrix of fixed size `N`, column-major: `m[j][i]` is row `i` of column `j`.
type Columns<const N: usize> = [[f64; N]; N];

/// [`KinematicLu`] at `nv = N` on arrays: the blocks of the Jacobian (column-major, so that
/// each product is a sum of columns), `S` factorised in place as [`DenseLu`] does (Gaussian
/// elimination with partial pivoting, Golub & Van Loan, *Matrix Computations*, Alg. 3.4.1,
/// its updates ordered column by column instead of row by row: each entry receives the same
/// updates in the same order).
#[derive(Debug, Clone)]
struct Fixed<const N: usize> {
    /// `(L + U − I)` of `P S = L U`.
    lu: Columns<N>,
    /// `1 / U[k, k]`.
    inv_pivot: [f64; N],
    perm: [usize; N],
    singular: bool,
    a_q: Columns<N>,
    a_z: Columns<N>,
    z_q: Columns<N>,
    z_qd: Columns<N>,
    /// `G = σ⁻¹ Z_ξ + Z_v` while factorising.
    g: Columns<N>,
    inv_sigma: f64,
}

/// `y = m v`, each row's terms summed from the first column on, as [`row_times`] does.
#[inline(always)]
fn times<const N: usize>(m: &Columns<N>, v: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..N {
        y[i] = m[0][i] * v[0];
    }
    for k in 1..N {
        let (col, vk) = (&m[k], v[k]);
        for i in 0..N {
            y[i] += col[i] * vk;
        }
    }
    y
}

impl<const N: usize> Fixed<N> {
    fn new() -> Self {
        Self {
            lu: [[0.0; N]; N],
            inv_pivot: [0.0; N],
            perm: std::array::from_fn(|i| i),
            singular: true,
            a_q: [[0.0; N]; N],
            a_z: [[0.0; N]; N],
            z_q: [[0.0; N]; N],
            z_qd: [[0.0; N]; N],
            g: [[0.0; N]; N],
            inv_sigma: 0.0,
        }
    }

    /// [`DenseLu::factor_in_place`] on `self.lu`.
    fn factor_in_place(&mut self) {
        let lu = &mut self.lu;
        for (i, p) in self.perm.iter_mut().enumerate() {
            *p = i;
        }
        self.singular = false;
        for k in 0..N {
            let mut p = k;
            for r in k + 1..N {
                if lu[k][r].abs() > lu[k][p].abs() {
                    p = r;
                }
            }
            if !(lu[k][p] != 0.0 && lu[k][p].is_finite()) {
                self.singular = true;
                break;
            }
            if p != k {
                for col in lu.iter_mut() {
                    col.swap(k, p);
                }
                self.perm.swap(k, p);
            }
            let inv = 1.0 / lu[k][k];
            for r in k + 1..N {
                lu[k][r] *= inv;
            }
            // Each entry below and right of the pivot gets the update DenseLu gives it (none
            // where the multiplier is zero), column by column.
            let (left, right) = lu.split_at_mut(k + 1);
            let pivot_col = &left[k];
            for col in right.iter_mut() {
                let u = col[k];
                for r in k + 1..N {
                    let m = pivot_col[r];
                    if m != 0.0 {
                        col[r] -= m * u;
                    }
                }
            }
        }
        for k in 0..N {
            self.inv_pivot[k] = 1.0 / lu[k][k];
        }
    }

    /// [`substitute`] on `x`.
    fn substitute(&self, x: &mut [f64; N]) -> bool {
        if self.singular {
            return false;
        }
        let work = *x;
        for (xi, &p) in x.iter_mut().zip(&self.perm) {
            *xi = work[p];
        }
        for k in 0..N {
            let (xk, col) = (x[k], &self.lu[k]);
            for i in k + 1..N {
                x[i] -= col[i] * xk;
            }
        }
        for k in (0..N).rev() {
            let col = &self.lu[k];
            x[k] *= self.inv_pivot[k];
            let xk = x[k];
            for i in 0..k {
                x[i] -= col[i] * xk;
            }
        }
        true
    }
}

impl<const N: usize> Kernel for Fixed<N> {
    fn factor(&mut self, jac: &[f64], sigma: f64) {
        let ld = 3 * N;
        assert_eq!(jac.len(), ld * ld, "KinematicLu: a 3nv × 3nv Jacobian");
        let inv_sigma = 1.0 / sigma;
        let block = |m: &mut Columns<N>, r: usize, c: usize| {
            for (j, col) in m.iter_mut().enumerate() {
                col.copy_from_slice(&jac[(c + j) * ld + r..][..N]);
            }
        };
        block(&mut self.a_q, N, 0);
        block(&mut self.a_z, N, 2 * N);
        block(&mut self.z_q, 2 * N, 0);
        block(&mut self.z_qd, 2 * N, N);
        for j in 0..N {
            for i in 0..N {
                self.g[j][i] = self.z_q[j][i] * inv_sigma + self.z_qd[j][i];
            }
        }
        // S = σI − A_v − σ⁻¹ (A_ξ + A_z G), column by column; (A_z G)[i, j] summed over k
        // from 0 on, as General::factor sums it.
        for j in 0..N {
            let mut acc = [0.0; N];
            for k in 0..N {
                let (col, gkj) = (&self.a_z[k], self.g[j][k]);
                for i in 0..N {
                    acc[i] += col[i] * gkj;
                }
            }
            let a_v = &jac[(N + j) * ld + N..][..N];
            let s = &mut self.lu[j];
            for i in 0..N {
                s[i] = -a_v[i] - (self.a_q[j][i] + acc[i]) * inv_sigma;
            }
            s[j] += sigma;
        }
        self.factor_in_place();
        self.inv_sigma = inv_sigma;
    }

    fn solve(&mut self, r: &mut [f64]) -> bool {
        assert_eq!(r.len(), 3 * N, "KinematicLu: a 3nv right-hand side");
        let inv_sigma = self.inv_sigma;
        let part = |r: &[f64], k: usize| -> [f64; N] { std::array::from_fn(|i| r[k * N + i]) };
        let (mut r_a, mut b, mut r_c) = (part(r, 0), part(r, 1), part(r, 2));
        // w = r_c + Z_ξ (r_a σ⁻¹); b ← r_b + (A_ξ r_a + A_z w) σ⁻¹.
        let scaled = r_a.map(|x| x * inv_sigma);
        let zq = times(&self.z_q, &scaled);
        let w: [f64; N] = std::array::from_fn(|i| r_c[i] + zq[i]);
        let aq = times(&self.a_q, &r_a);
        let az = times(&self.a_z, &w);
        for i in 0..N {
            b[i] += (aq[i] + az[i]) * inv_sigma;
        }
        if !self.substitute(&mut b) {
            return false;
        }
        // a = (r_a + b) σ⁻¹; c = (r_c + Z_ξ a + Z_v b) σ⁻¹.
        for i in 0..N {
            r_a[i] = (r_a[i] + b[i]) * inv_sigma;
        }
        let zq = times(&self.z_q, &r_a);
        let zqd = times(&self.z_qd, &b);
        for i in 0..N {
            r_c[i] = ((r_c[i] + zq[i]) + zqd[i]) * inv_sigma;
        }
        r[..N].copy_from_slice(&r_a);
        r[N..2 * N].copy_from_slice(&b);
        r[2 * N..].copy_from_slice(&r_c);
        true
    }

    fn boxed_clone(&self) -> Box<dyn Kernel> {
        Box::new(self.clone())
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

    /// A Jacobian with the closed loop's structure at `nv` (rows `0..nv` are `[0 I 0]`,
    /// `∂ż/∂z = 0`), some of its entries zero so that elimination meets zero multipliers.
    fn structured(nv: usize) -> nalgebra::DMatrix<f64> {
        let n = 3 * nv;
        let mut w = nalgebra::DMatrix::from_fn(n, n, |r, c| {
            let x = (((r * n + c) * (r + 3 * c + 1)) as f64 * 0.37).sin();
            if (r + 2 * c) % 7 == 3 { 0.0 } else { x }
        });
        for r in 0..nv {
            for c in 0..n {
                w[(r, c)] = if c == r + nv { 1.0 } else { 0.0 };
            }
        }
        w.view_mut((2 * nv, 2 * nv), (nv, nv)).fill(0.0);
        w
    }

    #[test]
    fn fixed_size_kernels_equal_the_run_time_size_code_bit_for_bit() {
        for nv in 1..=FIXED_NV_MAX + 1 {
            let w = structured(nv);
            let n = nalgebra::Dyn(3 * nv);
            let mut fixed = <KinematicLu<nalgebra::Dyn> as IterationMatrix<_>>::new(n);
            assert_eq!(fixed.is_fixed_size(), nv <= FIXED_NV_MAX, "nv = {nv}");
            let mut general = KinematicLu::general(nalgebra::Dyn(nv));
            let b = nalgebra::DVector::from_fn(3 * nv, |i, _| (i as f64 * 1.3).cos() - 0.2);
            for sigma in [0.5, 3.0, 1e4] {
                fixed.factor(&w, sigma);
                general.factor(&w, sigma);
                for rhs in [b.clone(), b.map(|x| -x * 1e-3)] {
                    let (mut got, mut want) = (rhs.clone(), rhs);
                    assert!(fixed.solve(&mut got) && general.solve(&mut want));
                    let bits = |v: &nalgebra::DVector<f64>| v.map(f64::to_bits);
                    assert_eq!(bits(&got), bits(&want), "nv = {nv}, σ = {sigma}");
                }
            }
            // A zero column of S (σ cancelling A_v's diagonal where the rest is zero): both
            // refuse the solve.
            let mut sing = w.clone();
            for r in nv..3 * nv {
                sing[(r, 0)] = 0.0;
                sing[(r, nv)] = if r == nv { 2.0 } else { 0.0 };
            }
            fixed.factor(&sing, 2.0);
            general.factor(&sing, 2.0);
            let (mut x, mut y) = (b.clone(), b.clone());
            assert!(!fixed.solve(&mut x) && !general.solve(&mut y), "nv = {nv}");
        }
    }
}
