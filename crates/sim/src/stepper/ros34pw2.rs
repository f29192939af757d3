//! ROS34PW2 (Rang & Angermann 2005), the L-stable, stiffly accurate four-stage
//! Rosenbrock–W method of order 3 with an embedded order-2 error estimate, for
//! `ẋ = f(t, x)`, `x ∈ R^D` ([`Ros34pw2`]); a W-method: its order holds for any Jacobian
//! approximation `W`.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

use super::linear::{DenseLu, IterationMatrix};

/// ROS34PW2 (Rang & Angermann 2005): four stages, order 3, embedded order 2, L-stable,
/// stiffly accurate, a W-method (order kept with an approximate Jacobian). In the form
/// `(I − γhW) k_i = h f(t + c_i h, x + Σ a_ij k_j) + hW Σ g_ij k_j + γ_i h² f_t`,
/// `x₁ = x + Σ b_i k_i`, error estimate `Σ (b_i − b̂_i) k_i`.
pub(crate) const W_GAMMA: f64 = 4.358_665_215_084_590_0e-1;
const W_A: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [8.717_330_430_169_180_1e-1, 0.0, 0.0],
    [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0],
    [0.0, 0.0, 1.0],
];
const W_G: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-8.717_330_430_169_180_1e-1, 0.0, 0.0],
    [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, 0.0],
    [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        5.452_602_553_351_021_4e-1,
    ],
];
const W_B: [f64; 4] = [
    2.421_238_070_609_534_6e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102_0,
    4.358_665_215_084_590_0e-1,
];
const W_BHAT: [f64; 4] = [
    3.781_090_314_581_936_9e-1,
    -9.604_229_221_242_317_8e-2,
    0.5,
    2.179_332_607_542_295_0e-1,
];

/// The coefficients of the matrix-vector-free form of ROS34PW2 (Hairer & Wanner, *Solving
/// ODEs II*, IV.7): with `u_i = Σ_{j≤i} Γ_ij k_j`, `Γ = γI + (g_ij)`, a stage reads
/// `(I/(γh) − W) u_i = f(t + c_i h, x + Σ_j α̃_ij u_j) + Σ_j (μ_ij/h) u_j + γ_i h f_t`,
/// so that no product with `W` is formed; `x₁ = x + Σ m_i u_i` and the embedded error is
/// `Σ ê_i u_i`.
struct Transformed {
    /// `α̃ = A Γ⁻¹` (strictly lower).
    alpha: [[f64; 4]; 4],
    /// `μ = −(Γ⁻¹ − I/γ)` (strictly lower).
    mu: [[f64; 4]; 4],
    /// `c_i = Σ_j a_ij`.
    c: [f64; 4],
    /// `γ_i = γ + Σ_j g_ij`.
    gamma: [f64; 4],
    /// `m = bᵀ Γ⁻¹`.
    m: [f64; 4],
    /// `ê = (b − b̂)ᵀ Γ⁻¹`.
    e: [f64; 4],
}

const fn transformed() -> Transformed {
    // Γ⁻¹ of the lower-triangular Γ by forward substitution, column by column.
    let mut gamma_full = [[0.0; 4]; 4];
    let mut i = 0;
    while i < 4 {
        let mut j = 0;
        while j < i {
            gamma_full[i][j] = W_G[i][j];
            j += 1;
        }
        gamma_full[i][i] = W_GAMMA;
        i += 1;
    }
    let mut inv = [[0.0; 4]; 4];
    let mut col = 0;
    while col < 4 {
        let mut r = col;
        while r < 4 {
            let mut acc = if r == col { 1.0 } else { 0.0 };
            let mut k = col;
            while k < r {
                acc -= gamma_full[r][k] * inv[k][col];
                k += 1;
            }
            inv[r][col] = acc / gamma_full[r][r];
            r += 1;
        }
        col += 1;
    }
    let mut t = Transformed {
        alpha: [[0.0; 4]; 4],
        mu: [[0.0; 4]; 4],
        c: [0.0; 4],
        gamma: [0.0; 4],
        m: [0.0; 4],
        e: [0.0; 4],
    };
    let mut i = 0;
    while i < 4 {
        let mut j = 0;
        while j < 4 {
            let mut acc = 0.0;
            let mut k = 0;
            while k < 3 {
                acc += W_A[i][k] * inv[k][j];
                k += 1;
            }
            t.alpha[i][j] = acc;
            if j < i {
                t.mu[i][j] = -inv[i][j];
            }
            t.m[j] += W_B[i] * inv[i][j];
            t.e[j] += (W_B[i] - W_BHAT[i]) * inv[i][j];
            j += 1;
        }
        let mut k = 0;
        t.gamma[i] = W_GAMMA;
        while k < 3 {
            t.c[i] += W_A[i][k];
            t.gamma[i] += W_G[i][k];
            k += 1;
        }
        i += 1;
    }
    t
}

const ROS: Transformed = transformed();

/// The result of one [`Ros34pw2::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct RosStep<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    /// The third-order solution `x₁ = x + Σ b_i k_i`.
    pub x: OVector<f64, D>,
    /// The filtered embedded error estimate `(I − γhW)⁻¹ Σ (b_i − b̂_i) k_i`: `O(h³)` on
    /// the non-stiff components, damped by `1/(γh|λ|)` on the stiff ones.
    pub error: OVector<f64, D>,
}

/// How many iteration matrices `σI − W` a [`Ros34pw2`] keeps factorised.
const LU_CACHE: usize = 4;

/// The ROS34PW2 Rosenbrock–W stepper for `ẋ = f(t, x)`, `x ∈ R^D`, with its Jacobian
/// approximation `W ≈ ∂f/∂x`, `f_t ≈ ∂f/∂t`, and a small cache of factorised iteration
/// matrices (of type `S`: dense by default, [`KinematicLu`](super::linear::KinematicLu) for the closed loop). Its stage
/// buffers and factorisations are allocated once, at construction.
///
/// The cache is keyed by the step: a step `h` within a relative `1e-9` of a cached `h_c`
/// reuses `(I − γ h_c W)`, i.e. takes the W-method step with the matrix `(h_c/h) W` —
/// legitimate, since ROS34PW2 keeps its order for any `W` — so equal sub-steps of a force
/// cell that differ only by rounding never refactorise.
#[derive(Debug, Clone)]
pub struct Ros34pw2<D: Dim, S = DenseLu<D>>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    jac: OMatrix<f64, D, D>,
    f_t: OVector<f64, D>,
    /// `(h_c, slot)` of the cached factorisations, oldest first.
    keys: Vec<(f64, usize)>,
    /// [`LU_CACHE`] factorisations, in use as `keys` says.
    slots: Vec<S>,
    factorisations: u64,
    /// The stages `u_i`.
    u: [OVector<f64, D>; 4],
    /// A stage's argument `x + Σ α̃_ij u_j`.
    xi: OVector<f64, D>,
    /// A stage's value `f(t + c_i h, x_i)`.
    fi: OVector<f64, D>,
    /// The last step's result.
    out: RosStep<D>,
    /// A rank-one term `W = W₀ + u vᵀ` applied by Sherman–Morrison–Woodbury at each solve,
    /// the cached factorisations being of `σI − W₀`: `(u, v)`, if any.
    rank_one: Option<RankOne<D>>,
}

/// The rank-one term of [`Ros34pw2::set_rank_one`] and its solve `(σ_c I − W₀)⁻¹ u`.
#[derive(Debug, Clone)]
struct RankOne<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    u: OVector<f64, D>,
    v: OVector<f64, D>,
    /// Its share `u v_t` of `∂f/∂t`.
    v_t: f64,
    /// `(σ_c I − W₀)⁻¹ u` for the factorisation of the current attempt.
    z: OVector<f64, D>,
    /// Whether `(u, v)` is in force.
    active: bool,
}

impl<D: Dim> Ros34pw2<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// A stepper with Jacobian approximation `jac` (D×D) and time derivative `f_t`, and
    /// dense factorisations.
    pub fn new(jac: OMatrix<f64, D, D>, f_t: OVector<f64, D>) -> Self {
        Self::with_solver(jac, f_t)
    }
}

impl<D: Dim, S: IterationMatrix<D>> Ros34pw2<D, S>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    /// A stepper with Jacobian approximation `jac`, time derivative `f_t` and the
    /// iteration-matrix type `S`.
    pub fn with_solver(jac: OMatrix<f64, D, D>, f_t: OVector<f64, D>) -> Self {
        let (d, _) = f_t.shape_generic();
        let zero = || OVector::<f64, D>::zeros_generic(d, nalgebra::U1);
        Self {
            jac,
            f_t,
            keys: Vec::with_capacity(LU_CACHE),
            slots: (0..LU_CACHE).map(|_| S::new(d)).collect(),
            factorisations: 0,
            u: [zero(), zero(), zero(), zero()],
            xi: zero(),
            fi: zero(),
            out: RosStep {
                x: zero(),
                error: zero(),
            },
            rank_one: None,
        }
    }

    /// Replaces the Jacobian approximation (and drops the factorisations).
    pub fn set_jacobian(&mut self, jac: OMatrix<f64, D, D>, f_t: OVector<f64, D>) {
        self.jac = jac;
        self.f_t = f_t;
        self.keys.clear();
    }

    /// The Jacobian approximation and `∂f/∂t`, to edit in place (drops the factorisations).
    pub fn jacobian_mut(&mut self) -> (&mut OMatrix<f64, D, D>, &mut OVector<f64, D>) {
        self.keys.clear();
        (&mut self.jac, &mut self.f_t)
    }

    /// The rank-one term `(u, v, v_t)` of `W = W₀ + u vᵀ`, `f_t = f_t₀ + u v_t`, to edit in
    /// place, where `W₀`, `f_t₀` are those of [`Ros34pw2::jacobian_mut`]: solves with `σI − W` apply it by
    /// Sherman–Morrison–Woodbury, `(A − u vᵀ)⁻¹ b = A⁻¹b + A⁻¹u (vᵀA⁻¹b) / (1 − vᵀA⁻¹u)`,
    /// `A = σI − W₀`, so that a new term keeps the factorisations of `A` (one extra solve per
    /// attempt, a dot product and an update per solve). In force until
    /// [`Ros34pw2::clear_rank_one`].
    pub fn set_rank_one(&mut self) -> (&mut OVector<f64, D>, &mut OVector<f64, D>, &mut f64) {
        let (d, _) = self.f_t.shape_generic();
        let r = self.rank_one.get_or_insert_with(|| RankOne {
            u: OVector::<f64, D>::zeros_generic(d, nalgebra::U1),
            v: OVector::<f64, D>::zeros_generic(d, nalgebra::U1),
            v_t: 0.0,
            z: OVector::<f64, D>::zeros_generic(d, nalgebra::U1),
            active: false,
        });
        r.active = true;
        (&mut r.u, &mut r.v, &mut r.v_t)
    }

    /// Drops the rank-one term (`W = W₀`; the factorisations stay).
    pub fn clear_rank_one(&mut self) {
        if let Some(r) = self.rank_one.as_mut() {
            r.active = false;
        }
    }

    /// LU factorisations of `I − γhW` so far.
    pub fn factorisations(&self) -> u64 {
        self.factorisations
    }

    /// The slot and step of a factorisation usable for step `h`, factorising if needed.
    fn factorised(&mut self, h: f64) -> (usize, f64) {
        if let Some(&(hc, slot)) = self.keys.iter().find(|(hc, _)| (hc - h).abs() <= 1e-9 * h) {
            return (slot, hc);
        }
        let slot = if self.keys.len() == LU_CACHE {
            self.keys.remove(0).1
        } else {
            self.keys.len()
        };
        self.slots[slot].factor(&self.jac, 1.0 / (W_GAMMA * h));
        self.keys.push((h, slot));
        self.factorisations += 1;
        (slot, h)
    }

    /// One step of size `h` `[s]` from `(t, x)` given `f0 = f(t, x)`:
    /// `(I − γ h W) k_i = h f(t + c_i h, x + Σ a_ij k_j) + h W Σ g_ij k_j + γ_i h² f_t`,
    /// computed in the equivalent matrix-vector-free form of Hairer & Wanner (`u_i = Σ_j Γ_ij
    /// k_j`), without products by `W`. `f(t, x, out)` writes `f(t, x)` into `out`.
    ///
    /// Returns `Ok(None)` if the iteration matrix is singular, else the step (in the
    /// stepper's buffer, valid until the next step).
    ///
    /// # Errors
    /// Whatever `f` returns at a stage.
    pub fn step<E>(
        &mut self,
        mut f: impl FnMut(f64, &OVector<f64, D>, &mut OVector<f64, D>) -> Result<(), E>,
        t: f64,
        x: &OVector<f64, D>,
        f0: &OVector<f64, D>,
        h: f64,
    ) -> Result<Option<&RosStep<D>>, E> {
        let (slot, hc) = self.factorised(h);
        // The cached matrix belongs to h_c ≈ h: with W' = (h_c/h) W, σ'I − W' = (h_c/h)(σ_c I
        // − W), so the stages of the W-method with W' are the cached solves scaled by h/h_c.
        let (ratio, inv_h) = (h / hc, 1.0 / h);
        let Self {
            f_t,
            slots,
            u,
            xi,
            fi,
            out,
            rank_one,
            ..
        } = self;
        let lu = &mut slots[slot];
        // Sherman–Morrison–Woodbury: z = A⁻¹u once, then each solve b ← A⁻¹b + z (vᵀA⁻¹b)/δ,
        // δ = 1 − vᵀz (zero: σI − W singular).
        let rank_one = match rank_one {
            Some(r) if r.active => {
                r.z.copy_from(&r.u);
                if !lu.solve(&mut r.z) {
                    return Ok(None);
                }
                let delta = 1.0 - r.v.dot(&r.z);
                if !(delta != 0.0 && delta.is_finite()) {
                    return Ok(None);
                }
                Some((&*r, 1.0 / delta))
            }
            _ => None,
        };
        let mut solve = |b: &mut OVector<f64, D>| -> bool {
            if !lu.solve(b) {
                return false;
            }
            if let Some((r, inv_delta)) = rank_one {
                let s = r.v.dot(b) * inv_delta;
                b.axpy(s, &r.z, 1.0);
            }
            true
        };
        for i in 0..4 {
            xi.copy_from(x);
            // The stage's right-hand side, built in `u[i]`.
            let (done, rest) = u.split_at_mut(i);
            let rhs = &mut rest[0];
            let g = ROS.gamma[i] * h;
            rhs.zip_apply(f_t, |r, ft| *r = ft * g);
            if let Some((r, _)) = rank_one {
                rhs.axpy(g * r.v_t, &r.u, 1.0);
            }
            for j in 0..i {
                if ROS.alpha[i][j] != 0.0 {
                    let a = ROS.alpha[i][j];
                    xi.zip_apply(&done[j], |x, uj| *x += uj * a);
                }
                let m = ROS.mu[i][j] * inv_h;
                rhs.zip_apply(&done[j], |r, uj| *r += uj * m);
            }
            if i == 0 {
                *rhs += f0;
            } else {
                f(t + ROS.c[i] * h, xi, fi)?;
                *rhs += &*fi;
            }
            if !solve(rhs) {
                return Ok(None);
            }
            *rhs *= ratio;
        }
        out.x.copy_from(x);
        out.error.fill(0.0);
        for i in 0..4 {
            let (m, e) = (ROS.m[i], ROS.e[i]);
            out.x.zip_apply(&u[i], |x, ui| *x += ui * m);
            out.error.zip_apply(&u[i], |x, ui| *x += ui * e);
        }
        // Filter the estimate through (I − γhW)⁻¹ = σ(σI − W)⁻¹ (Shampine's device, as in
        // RADAU5): the embedded solution is not L-stable, and its raw difference would chase
        // the fast transient (τ ≈ 4 µs) that every force jump excites and the L-stable x₁
        // damps. Non-stiff components (|hλ| ≪ 1) keep their estimate.
        if !solve(&mut out.error) {
            return Ok(None);
        }
        out.error /= W_GAMMA * hc;
        Ok(Some(&*out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, SVector};

    type M = SMatrix<f64, 5, 5>;
    type V = SVector<f64, 5>;

    /// A stiff linear test problem `ẋ = A x + g(t)` and one step with `W₀ + u vᵀ`: the
    /// rank-one term by Sherman–Morrison–Woodbury on the factorisation of `σI − W₀` gives the
    /// step of the stepper that factorises `σI − (W₀ + u vᵀ)` itself, at two step sizes (a
    /// cached factorisation reused), and differs from the step without the term.
    #[test]
    fn rank_one_term_by_smw_equals_the_refactorised_step() {
        let a = M::from_fn(|r, c| {
            let off = ((r * 5 + c) as f64 * 0.71).sin();
            if r == c { -50.0 * (r + 1) as f64 } else { off }
        });
        let (u, v) = (
            V::from_fn(|i, _| (i as f64 * 1.3).cos()),
            V::from_fn(|i, _| 20.0 * (i as f64 * 0.9 + 0.2).sin()),
        );
        let w0 = a - u * v.transpose() * 0.5;
        let f_t = V::from_fn(|i, _| 0.1 * i as f64);
        let v_t = 0.3;
        let f = |t: f64, x: &V, out: &mut V| -> Result<(), ()> {
            *out = a * x + f_t * t;
            Ok(())
        };
        let x = V::from_fn(|i, _| 1.0 - 0.2 * i as f64);
        let (t, mut f0) = (0.2, V::zeros());
        f(t, &x, &mut f0).unwrap();
        let mut full = Ros34pw2::new(w0 + u * v.transpose(), f_t + u * v_t);
        let mut smw = Ros34pw2::new(w0, f_t);
        {
            let (uu, vv, vt) = smw.set_rank_one();
            uu.copy_from(&u);
            vv.copy_from(&v);
            *vt = v_t;
        }
        for h in [1e-2, 4e-3, 1e-2] {
            let want = full.step(f, t, &x, &f0, h).unwrap().unwrap().clone();
            let got = smw.step(f, t, &x, &f0, h).unwrap().unwrap().clone();
            let scale = want.x.amax();
            assert!((got.x - want.x).amax() < 1e-12 * scale, "h = {h}");
            assert!((got.error - want.error).amax() < 1e-12 * want.error.amax().max(1e-300));
        }
        // Two step sizes factorised, the third step reused the first.
        assert_eq!(smw.factorisations(), 2);
        smw.clear_rank_one();
        let without = smw.step(f, t, &x, &f0, 1e-2).unwrap().unwrap().clone();
        let with = full.step(f, t, &x, &f0, 1e-2).unwrap().unwrap().clone();
        assert!((without.error - with.error).amax() > 1e-6 * with.error.amax());
    }
}
