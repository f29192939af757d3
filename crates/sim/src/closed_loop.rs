//! The closed loop: plant (1), disturbance (23)–(24), controller (9), (12), (20) and the
//! thruster post-processing, as one right-hand side `ẋ = f(t, x)` over `x = (q, q̇, z)`.

use nalgebra::{Matrix2, Matrix4, SMatrix, SVector};
use spacemanip_control::{
    Error as ControlError, Gains, LawInput, RANK_TOL, TaskInput, Tsm, TsmState, Uncertainty,
};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{ControlMatrix, Dynamics, Mat6, Model, Vec2, Vec6, Vec11};

use crate::{Error, PaperTrajectory, Trajectory};

/// A sample `(p_d, ṗ_d, p̈_d)` of the desired trajectory ([`Trajectory::eval`]).
pub(crate) type Reference = (Vec6, Vec6, Vec6);

/// Dimension of the closed-loop state `x = (q, q̇, z)`: 6 + 6 + 6.
pub const STATE_DIM: usize = 18;
/// The closed-loop state `x = (q, q̇, z)`: coordinates `[m, rad]`, rates, and the TSM
/// integral `z` of (12).
pub type State = SVector<f64, STATE_DIM>;

/// How the commanded thruster forces `v1..v8` become applied forces (Section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ThrusterMode {
    /// The paper's post-processing: `v_i < 0 → 0`, else `v_i → 2 v_i` (push-only thrusters
    /// in opposite pairs). The default.
    #[default]
    ClipAndDouble,
    /// Apply the commanded forces unchanged (bidirectional thrusters).
    Bidirectional,
}

impl ThrusterMode {
    /// Applies the post-processing to a commanded `v` (joint torques `v9..v11` pass).
    pub fn apply(self, v_cmd: &Vec11) -> Vec11 {
        let mut v = *v_cmd;
        if self == Self::ClipAndDouble {
            for vi in v.iter_mut().take(8) {
                // `≤`: a commanded −0 (u = κ s with κ < 0 at s = 0) is applied as +0.
                *vi = if *vi <= 0.0 { 0.0 } else { 2.0 * *vi };
            }
        }
        v
    }
}

/// The controller in the loop: the paper's law or a baseline on the same plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Controller {
    /// The TSM estimated extended transposed-Jacobian law (9), (12), (15)/(20).
    Tsm(Tsm<6>),
    /// Classic transposed-Jacobian PD: `v = B̂⁺ Ĵᵀ (−K_p e − K_d ė)`.
    TransposePd {
        /// Proportional gain `K_p` `[1/s²]`-scaled.
        kp: f64,
        /// Derivative gain `K_d`.
        kd: f64,
    },
    /// Inverse-Jacobian computed torque with the nominal `M`, `C` and the estimates `Ĵ`,
    /// `B̂`: `q̈* = Ĵ⁻¹(p̈_d − K_d ė − K_p e − J̇q̇)`, `v = B̂⁺ (M q̈* + C q̇)`.
    ComputedTorque {
        /// Proportional gain `K_p` `[1/s²]`.
        kp: f64,
        /// Derivative gain `K_d` `[1/s]`.
        kd: f64,
    },
}

impl Controller {
    /// Short name for tables and figures.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Tsm(_) => "tsm",
            Self::TransposePd { .. } => "transpose-pd",
            Self::ComputedTorque { .. } => "computed-torque",
        }
    }
}

/// Everything about the closed loop at one instant: state, task error, law diagnostics,
/// commanded and applied inputs, and the state derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eval {
    /// Time `[s]`.
    pub t: f64,
    /// The state `(q, q̇, z)`.
    pub x: State,
    /// Its derivative `(q̇, q̈, ż)`.
    pub x_dot: State,
    /// Task error `e = f(q) − p_d(t)`.
    pub e: Vec6,
    /// Its rate `ė = J q̇ − ṗ_d`.
    pub e_dot: Vec6,
    /// Sliding vector `s` (12) (zero for the baselines).
    pub s: Vec6,
    /// Bound `W` (14) (zero for the baselines).
    pub w_bound: f64,
    /// Task-space control `u`.
    pub u: Vec6,
    /// Commanded input `v = B̂⁺ Ĵᵀ u` (9) `[N, N·m]`.
    pub v_cmd: Vec11,
    /// Applied input after thruster post-processing `[N, N·m]`.
    pub v_applied: Vec11,
    /// End-effector force `F` `[N]` (world frame).
    pub force: [f64; 2],
    /// Disturbance bound `α = ‖J_{e,xy}ᵀ‖₂ F_bound` of (2) `[N, N·m]`.
    pub alpha: f64,
    /// Wrench mismatch `‖B (v_applied − v_cmd)‖` of the post-processing.
    pub wrench_mismatch: f64,
    /// The end-effector position `(x_e, y_e)` `[m]`.
    pub p: Vec6,
}

impl Eval {
    /// `q`.
    pub fn q(&self) -> Vec6 {
        self.x.fixed_rows::<6>(0).into()
    }
    /// `q̇`.
    pub fn qd(&self) -> Vec6 {
        self.x.fixed_rows::<6>(6).into()
    }
    /// `‖e‖`.
    pub fn e_norm(&self) -> f64 {
        self.e.norm()
    }
    /// `‖s‖`.
    pub fn s_norm(&self) -> f64 {
        self.s.norm()
    }
}

/// A control input held over a zero-order-hold interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// The law's output at the start of the interval.
    pub u: Vec6,
    /// Commanded `v`.
    pub v_cmd: Vec11,
}

/// What one pass through the loop computes (see [`ClosedLoop::evaluate`]).
struct Core {
    x_dot: State,
    e: Vec6,
    e_dot: Vec6,
    alpha: f64,
    s: Vec6,
    w_bound: f64,
    u: Vec6,
    v_cmd: Vec11,
    v_applied: Vec11,
    p: Vec6,
    wrench_mismatch: f64,
    cusp: Option<CuspJacobian>,
}

/// What a pass through [`ClosedLoop::core`] computes besides `ẋ`.
#[derive(Clone, Copy)]
enum Pass<'a> {
    /// A stage of an integrator: `ẋ` only.
    Rhs,
    /// An accepted state: health check and the observer's diagnostics.
    Observe,
    /// As `Observe`, plus the analytic non-smooth Jacobian.
    ObserveWithCusp,
    /// A stage with the `ż` inside the bound `W` held (for finite differences).
    FixedBoundRate(&'a Vec6),
}

impl Pass<'_> {
    fn observes(self) -> bool {
        matches!(self, Pass::Observe | Pass::ObserveWithCusp)
    }
}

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
/// ([`ControlMatrix::tr_mul`]). The rank test is [`spacemanip_control::allocate`]'s on the
/// pivots of this elimination order (those of `R`, then of `S`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Allocator {
    /// `R⁻¹`, by columns (the hot path works on arrays, which the compiler unrolls and
    /// vectorises: a product is a sum of scaled columns).
    r_inv: [[f64; 4]; 4],
    /// `R⁻¹ Pᵀ`, `R⁻¹ Fᵀ`, by columns.
    r_inv_pt: [[f64; 4]; 2],
    r_inv_ft: [[f64; 4]; 2],
    /// `P`, `F`, by columns.
    p: [[f64; 2]; 4],
    f: [[f64; 2]; 4],
    /// `S_a`, `S_c` (symmetric: `(0,0), (1,0), (1,1)`) and `S_b`.
    s_a: [f64; 3],
    s_b: [[f64; 2]; 2],
    s_c: [f64; 3],
    /// Smallest and largest pivot of `R = L D Lᵀ`; `None` if `R` is not positive definite
    /// (then `B̂` is rank deficient at every attitude).
    r_pivots: Option<(f64, f64)>,
    /// `ΔB`, row-major.
    db: [[f64; 11]; 6],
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

/// A matrix as row-major arrays.
fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> [[f64; C]; R] {
    let mut a = [[0.0; C]; R];
    for i in 0..R {
        for j in 0..C {
            a[i][j] = m[(i, j)];
        }
    }
    a
}

impl Allocator {
    fn new(model: &Model, uncertainty: &Uncertainty<6, 11>) -> Self {
        let b0 = model.control_matrix(&Vec6::zeros());
        let db = uncertainty.db;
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
        let sym = |m: Matrix2<f64>| [m[(0, 0)], 0.5 * (m[(1, 0)] + m[(0, 1)]), m[(1, 1)]];
        Self {
            s_a: sym(tl(&s0) - p * r_inv_pt),
            s_b: rows(&(tl(&k) - p * r_inv_ft)),
            s_c: sym(tl(&s1) - f * r_inv_ft),
            r_inv: columns(&r_inv),
            r_inv_pt: columns(&r_inv_pt),
            r_inv_ft: columns(&r_inv_ft),
            p: columns(&p),
            f: columns(&f),
            r_pivots,
            db: rows(&db),
        }
    }

    /// `v = B̂⁺ y` at the attitude of `b = B(q)`.
    ///
    /// # Errors
    /// [`ControlError::RankDeficient`] if `B̂B̂ᵀ` is not positive definite or its pivots span
    /// more than [`RANK_TOL`].
    #[inline]
    fn allocate(&self, b: &ControlMatrix, y: &Vec6) -> Result<Vec11, ControlError> {
        let deficient = |ratio| ControlError::RankDeficient {
            ratio,
            tol: RANK_TOL,
        };
        let Some((r_lo, r_hi)) = self.r_pivots else {
            return Err(deficient(0.0));
        };
        let (sn, cs) = b.sin_cos;
        // w = R⁻¹ y₂; r₁ = y₁ − G₁₂ w, G₁₂ w = Rot (P w) + F w.
        let w = mat_vec(&self.r_inv, &[y[2], y[3], y[4], y[5]]);
        let (pw, fw) = (mat_vec(&self.p, &w), mat_vec(&self.f, &w));
        let r1 = [
            y[0] - (cs * pw[0] - sn * pw[1] + fw[0]),
            y[1] - (sn * pw[0] + cs * pw[1] + fw[1]),
        ];
        // S = Rot S_a Rotᵀ + Rot S_b + (Rot S_b)ᵀ + S_c, written out (S_a, S_c symmetric).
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
        if !(ratio > RANK_TOL) {
            return Err(deficient(ratio));
        }
        let x1_1 = (r1[1] - l * r1[0]) / d1;
        let x1 = [r1[0] / d0 - l * x1_1, x1_1];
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

/// The analytic part of the closed loop's Jacobian at one state
/// ([`ClosedLoop::evaluate_with_cusp`]):
/// the rows of `ż` and the rank-one term `qdd_w (w_q, w_qd)ᵀ` of the rows of `q̈`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CuspJacobian {
    /// `∂ż/∂q ≈ D1 J`.
    pub z_q: Mat6,
    /// `∂ż/∂q̇ = D2 J`.
    pub z_qd: Mat6,
    /// `∂ż/∂t = −D1 ṗ_d − D2 p̈_d`.
    pub z_t: Vec6,
    /// `∂q̈/∂W` (zero when the law's output is held).
    pub qdd_w: Vec6,
    /// The cusp part of `∂W/∂q`: `(∂ż/∂q)ᵀ n`.
    pub w_q: Vec6,
    /// The cusp part of `∂W/∂q̇`: `(∂ż/∂q̇)ᵀ n`.
    pub w_qd: Vec6,
    /// The cusp part of `∂W/∂t`: `nᵀ ∂ż/∂t`.
    pub w_t: f64,
}

/// The closed loop. Immutable: share one between threads; the state is a [`State`] value.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoop {
    /// The true plant (read with [`ClosedLoop::model`]).
    pub(crate) model: Model,
    /// The controller.
    pub controller: Controller,
    /// The model error the controller sees, eq. (27) (read with
    /// [`ClosedLoop::uncertainty`]).
    pub(crate) uncertainty: Uncertainty<6, 11>,
    /// The allocation (9) from `model` and `uncertainty`, which are therefore private.
    pub(crate) allocator: Allocator,
    /// The desired trajectory (26).
    pub trajectory: PaperTrajectory,
    /// The end-effector force realisation.
    pub force: ForceSignal,
    /// The force bound `F_bound` `[N]` used in `α` of (2).
    pub f_bound: f64,
    /// Thruster post-processing.
    pub thrusters: ThrusterMode,
    /// `ė(0)` of (12), fixed by the initial state.
    pub e_dot0: Vec6,
}

/// `det A` by Gaussian elimination on an array (the hot path's per-step health check;
/// nalgebra's general LU object costs several times more).
///
/// First without row exchanges, accepted if every pivot is at least a tenth of the largest
/// entry below it in its column (threshold pivoting with `u = 0.1`: the growth per step is
/// bounded by `1 + 1/u`, ample for a singularity test); otherwise, and for a zero or
/// non-finite pivot, with partial pivoting ([`determinant_pivoted`]).
fn determinant(a: &Mat6) -> f64 {
    let mut m = rows(a);
    let (mut det, mut accepted) = (1.0, true);
    eliminate::<0>(&mut m, &mut det, &mut accepted);
    eliminate::<1>(&mut m, &mut det, &mut accepted);
    eliminate::<2>(&mut m, &mut det, &mut accepted);
    eliminate::<3>(&mut m, &mut det, &mut accepted);
    eliminate::<4>(&mut m, &mut det, &mut accepted);
    eliminate::<5>(&mut m, &mut det, &mut accepted);
    if accepted {
        det
    } else {
        determinant_pivoted(a)
    }
}

/// Step `K` of [`determinant`]'s elimination without row exchanges: multiplies `det` by the
/// pivot, clears `accepted` if threshold pivoting rejects it (false for a zero or NaN
/// pivot), and updates the trailing block. A constant `K` makes every loop a fixed range,
/// so the six steps are straight-line code; after a rejected pivot the rest is discarded.
#[inline(always)]
fn eliminate<const K: usize>(m: &mut [[f64; 6]; 6], det: &mut f64, accepted: &mut bool) {
    let pivot_row = m[K];
    let pivot = pivot_row[K];
    let mut below = 0.0f64;
    for row in &m[K + 1..] {
        below = below.max(row[K].abs());
    }
    *accepted &= pivot.abs() >= 0.1 * below && pivot != 0.0;
    *det *= pivot;
    let inv = 1.0 / pivot;
    for row in &mut m[K + 1..] {
        let f = row[K] * inv;
        for c in K + 1..6 {
            row[c] -= f * pivot_row[c];
        }
    }
}

/// `det A` by Gaussian elimination with partial pivoting.
fn determinant_pivoted(a: &Mat6) -> f64 {
    let mut m = rows(a);
    let mut det = 1.0;
    for k in 0..6 {
        let p = (k..6)
            .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
            .unwrap_or(k);
        if m[p][k] == 0.0 {
            return 0.0;
        }
        if p != k {
            m.swap(p, k);
            det = -det;
        }
        let pivot = m[k][k];
        det *= pivot;
        let inv = 1.0 / pivot;
        let (top, bottom) = m.split_at_mut(k + 1);
        for row in bottom.iter_mut() {
            let f = row[k] * inv;
            for c in k + 1..6 {
                row[c] -= f * top[k][c];
            }
        }
    }
    det
}

/// Whether every element of `x` is finite: a reduction without early exit, which the
/// compiler evaluates branch-free in vector registers.
fn all_finite(x: &State) -> bool {
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// `‖Aᵀ‖₂` of the 2×6 end-effector Jacobian `A`, rows 0–1 of `j`: `√λ_max(A Aᵀ)`, in
/// closed form (the Gram entries summed in column order, as the matrix product would).
fn spectral_norm_2x6(j: &Mat6) -> f64 {
    let (mut g00, mut g01, mut g11) = (0.0, 0.0, 0.0);
    for c in 0..6 {
        let (a0, a1) = (j[(0, c)], j[(1, c)]);
        g00 += a0 * a0;
        g01 += a0 * a1;
        g11 += a1 * a1;
    }
    let (half_tr, half_diff) = (0.5 * (g00 + g11), 0.5 * (g00 - g11));
    // No overflow at these magnitudes, so `sqrt` rather than the slower `hypot`.
    (half_tr + (half_diff * half_diff + g01 * g01).sqrt()).sqrt()
}

impl ClosedLoop {
    /// The paper's Section 4 loop with the given model error and force: the default
    /// [`Params`](spacemanip_model::Params), the TSM law with [`Gains::paper`] (20), the
    /// trajectory (26), `F_bound = 1` N, clip-and-double thrusters, `q(0) = (0, 0, 0, −0.458,
    /// 2.19, −0.161)`, `q̇(0) = 0`. The caller draws `uncertainty` and `force` (no RNG here).
    pub fn paper(uncertainty: Uncertainty<6, 11>, force: ForceSignal) -> (Self, State) {
        let q0 = Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]);
        Self::new(
            Model::new(spacemanip_model::Params::default())
                .expect("the paper's parameters are valid"),
            Controller::Tsm(Tsm::new(Gains::paper()).expect("the paper's gains are valid")),
            uncertainty,
            PaperTrajectory::default(),
            force,
            1.0,
            ThrusterMode::ClipAndDouble,
            &q0,
            &Vec6::zeros(),
        )
    }

    /// Builds the loop and its initial state from `q(0)`, `q̇(0)`; `ė(0)` is taken from them
    /// so that `s(0) = 0` (12).
    pub fn new(
        model: Model,
        controller: Controller,
        uncertainty: Uncertainty<6, 11>,
        trajectory: PaperTrajectory,
        force: ForceSignal,
        f_bound: f64,
        thrusters: ThrusterMode,
        q0: &Vec6,
        qd0: &Vec6,
    ) -> (Self, State) {
        let dy = model.evaluate(q0, qd0);
        let (_, pd, _) = trajectory.eval(0.0);
        let e_dot0 = dy.J * qd0 - pd;
        let mut x0 = State::zeros();
        x0.fixed_rows_mut::<6>(0).copy_from(q0);
        x0.fixed_rows_mut::<6>(6).copy_from(qd0);
        (
            Self {
                allocator: Allocator::new(&model, &uncertainty),
                model,
                controller,
                uncertainty,
                trajectory,
                force,
                f_bound,
                thrusters,
                e_dot0,
            },
            x0,
        )
    }

    /// The true plant.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The model error the controller sees, eq. (27).
    pub fn uncertainty(&self) -> &Uncertainty<6, 11> {
        &self.uncertainty
    }

    /// The law input at `(t, x)` given the plant's `dynamics` there (the loop itself
    /// allocates with its own block-structured solver and uses only the task-space part,
    /// [`TaskInput`]).
    pub fn law_input(&self, t: f64, x: &State, dy: &Dynamics) -> LawInput<6, 11> {
        let task = self.task_input(x, dy, &self.trajectory.eval(t));
        LawInput {
            e: task.e,
            e_dot: task.e_dot,
            pdd_d: task.pdd_d,
            qd_norm_sq: task.qd_norm_sq,
            alpha: task.alpha,
            j_hat: self.uncertainty.jacobian_estimate(&dy.J),
            b_hat: self.uncertainty.control_matrix_estimate(&dy.B.matrix()),
            b_hat_gram: None,
        }
    }

    /// The task-space part of the law input at `x`, with the desired trajectory's sample
    /// `reference = (p_d, ṗ_d, p̈_d)` at that time.
    // Inlined into the caller's pass where that measured faster: by 5–8 % for the x86-64
    // baseline and with AVX2; with AVX-512 it measured 7 % slower (docs/results.md).
    #[cfg_attr(not(target_feature = "avx512f"), inline(always))]
    fn task_input(&self, x: &State, dy: &Dynamics, reference: &Reference) -> TaskInput<6> {
        let qd: Vec6 = x.fixed_rows::<6>(6).into();
        let &(p_d, pd_d, pdd_d) = reference;
        TaskInput {
            e: dy.p - p_d,
            e_dot: dy.J * qd - pd_d,
            pdd_d,
            qd_norm_sq: qd.norm_squared(),
            alpha: spectral_norm_2x6(&dy.J) * self.f_bound,
        }
    }

    fn state_vec(x: &State) -> Vec<f64> {
        x.iter().copied().collect()
    }

    /// The task-space control `u`, the commanded `v`, `s`, `W` and `ż` for the configured
    /// controller.
    #[inline(always)]
    fn control(
        &self,
        t: f64,
        x: &State,
        dy: &Dynamics,
        task: &TaskInput<6>,
        j_hat: &Mat6,
        bound_rate: Option<&Vec6>,
    ) -> Result<(Vec6, Vec11, Vec6, f64, Vec6), Error> {
        let fail = |source| Error::Control {
            t,
            source,
            state: Self::state_vec(x),
        };
        // (9): v = B̂⁺ Ĵᵀ u.
        let allocate = |u: &Vec6| {
            self.allocator
                .allocate(&dy.B, &j_hat.tr_mul(u))
                .map_err(fail)
        };
        match &self.controller {
            Controller::Tsm(law) => {
                let mem = TsmState {
                    z: x.fixed_rows::<6>(12).into(),
                    e_dot0: self.e_dot0,
                };
                if let Some(z_dot_fixed) = bound_rate {
                    // (12), (14), (20) with the ż inside W held: see `rhs_fixed_bound_rate`.
                    let z_dot = law.z_rate(&task.e, &task.e_dot);
                    let s = law.sliding(&mem, &task.e_dot);
                    let w = law.bound(task.qd_norm_sq, task.alpha, z_dot_fixed, &task.pdd_d);
                    let u = law.task_control(&s, w);
                    return Ok((u, allocate(&u)?, s, w, z_dot));
                }
                // (9) is linear and u = κ s: v = B̂⁺ Ĵᵀ u = κ B̂⁺ Ĵᵀ s. Allocating s, which is
                // known early, lets the processor run the allocation alongside the long
                // chain of the powers and W that κ waits for, instead of after it.
                let out = law.task_space(&mem, task).map_err(fail)?;
                let v_s = allocate(&out.s)?;
                Ok((out.u, v_s * out.gain, out.s, out.w_bound, out.z_dot))
            }
            Controller::TransposePd { kp, kd } => {
                let u = -task.e * *kp - task.e_dot * *kd;
                Ok((u, allocate(&u)?, Vec6::zeros(), 0.0, Vec6::zeros()))
            }
            Controller::ComputedTorque { kp, kd } => {
                let a_task = task.pdd_d - task.e_dot * *kd - task.e * *kp - dy.jdot_qd;
                let lu = j_hat.lu();
                let qdd_star = lu.solve(&a_task).ok_or_else(|| Error::JacobianSingular {
                    t,
                    det: lu.determinant().abs(),
                    state: Self::state_vec(x),
                })?;
                let tau = dy.M * qdd_star + dy.c_qd;
                // v = B̂⁺ τ.
                let v = self.allocator.allocate(&dy.B, &tau).map_err(fail)?;
                Ok((tau, v, Vec6::zeros(), 0.0, Vec6::zeros()))
            }
        }
    }

    /// The shared part of [`ClosedLoop::evaluate`] and [`ClosedLoop::rhs`]: plant, law,
    /// post-processing and `ẋ`; an observing `pass` adds the health check and the wrench
    /// mismatch (else 0), which only an observer needs, and the cusp Jacobian on request.
    #[inline(always)]
    fn core(
        &self,
        t: f64,
        reference: &Reference,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
        pass: Pass<'_>,
    ) -> Result<Core, Error> {
        let diagnostics = pass.observes();
        let bound_rate = match pass {
            Pass::FixedBoundRate(z) => Some(z),
            _ => None,
        };
        if diagnostics && !all_finite(x) {
            return Err(Error::NonFinite {
                what: "state",
                t,
                state: Self::state_vec(x),
            });
        }
        let q: Vec6 = x.fixed_rows::<6>(0).into();
        let qd: Vec6 = x.fixed_rows::<6>(6).into();
        let dy = self.model.evaluate(&q, &qd);
        let task = self.task_input(x, &dy, reference);
        let j_hat = self.uncertainty.jacobian_estimate(&dy.J);
        if diagnostics {
            Self::check_jacobian(t, x, &j_hat)?;
        }
        let (mut u, mut v_cmd, s, w_bound, z_dot) =
            self.control(t, x, &dy, &task, &j_hat, bound_rate)?;
        if let Some(h) = held {
            u = h.u;
            v_cmd = h.v_cmd;
        }
        let v_applied = self.thrusters.apply(&v_cmd);
        let d = dy.disturbance(&Vec2::from(force));
        let qdd = dy.acceleration(&v_applied, &d).ok_or_else(|| {
            Error::MassMatrixNotPositiveDefinite {
                t,
                state: Self::state_vec(x),
            }
        })?;
        let mut x_dot = State::zeros();
        x_dot.fixed_rows_mut::<6>(0).copy_from(&qd);
        x_dot.fixed_rows_mut::<6>(6).copy_from(&qdd);
        x_dot.fixed_rows_mut::<6>(12).copy_from(&z_dot);
        if !all_finite(&x_dot) {
            return Err(Error::NonFinite {
                what: "state derivative",
                t,
                state: Self::state_vec(x),
            });
        }
        Ok(Core {
            x_dot,
            e: task.e,
            e_dot: task.e_dot,
            alpha: task.alpha,
            s,
            w_bound,
            u,
            v_cmd,
            v_applied,
            p: dy.p,
            wrench_mismatch: if diagnostics {
                dy.B.mul(&(v_applied - v_cmd)).norm()
            } else {
                0.0
            },
            cusp: match (pass, &self.controller) {
                (Pass::ObserveWithCusp, Controller::Tsm(law)) => {
                    let z_dot: Vec6 = x_dot.fixed_rows::<6>(12).into();
                    self.cusp(
                        law,
                        reference,
                        &dy,
                        &task,
                        &j_hat,
                        &s,
                        &v_cmd,
                        &z_dot,
                        held.is_some(),
                    )
                }
                _ => None,
            },
        })
    }

    /// Evaluates the closed loop at `(t, x)` with the end-effector force `force` `[N]`;
    /// `held` replaces the law's `u`, `v` by a zero-order-held value (ż stays continuous).
    /// Checks the state's health first, as [`ClosedLoop::check_health`].
    ///
    /// # Errors
    /// [`Error::NonFinite`] (state or derivative), [`Error::JacobianSingular`],
    /// [`Error::MassMatrixNotPositiveDefinite`] or [`Error::Control`].
    pub fn evaluate(
        &self,
        t: f64,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
    ) -> Result<Eval, Error> {
        self.evaluate_at(t, &self.trajectory.eval(t), x, force, held)
    }

    /// [`ClosedLoop::evaluate`] with the desired trajectory's sample at `t` given: an
    /// integrator whose stages share times (RK4's two midpoint stages, and its last stage with
    /// the next step's first) evaluates it once per time.
    pub(crate) fn evaluate_at(
        &self,
        t: f64,
        reference: &Reference,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
    ) -> Result<Eval, Error> {
        let c = self.core(t, reference, x, force, held, Pass::Observe)?;
        Ok(Self::eval_from(t, x, force, &c))
    }

    /// [`ClosedLoop::evaluate`] and, for the TSM law, the analytic non-smooth part of the
    /// Jacobian at the same state ([`CuspJacobian`]), from the same pass through the plant
    /// and the law.
    ///
    /// The cusps of `sig(·)^α` in the TSM integrand `ż = ω0 sig(e)^α1 + ω1 sig(ė)^α2` (12)
    /// have slopes that grow without bound as `e_i`, `ė_i → 0`, which a finite difference
    /// cannot see: `e` is a difference of `O(1)` coordinates, so any perturbation it resolves
    /// is far wider than the `|e| ~ 1e-9` m where the slope matters. They reach `ẋ` twice:
    ///
    /// - the rows of `ż`: `∂ż/∂q ≈ D1 J`, `∂ż/∂q̇ = D2 J`, `∂ż/∂t = −D1 ṗ_d − D2 p̈_d`, with
    ///   `D1 = diag(ω0 α1 |e_i|^{α1−1})`, `D2 = diag(ω1 α2 |ė_i|^{α2−1})`
    ///   ([`Tsm::z_rate_slopes`], `|e_i|`, `|ė_i|` floored at `1e-15`); the smooth term
    ///   `D2 ∂(J q̇)/∂q` (zero at rest, `O(‖q̇‖)`) is left out;
    /// - the rows of `q̈`, through the bound `W ∋ ‖ż − p̈_d‖` (14) in the gain of (20): the
    ///   rank-one term `(∂q̈/∂W) (∂W/∂x)`, with `∂W/∂x = nᵀ ∂ż/∂x`, `n = (ż − p̈_d)/‖ż − p̈_d‖`
    ///   and `∂q̈/∂W = M⁻¹ B P B̂⁺ Ĵᵀ ∂u/∂W` (`P`: the slope of the thruster post-processing
    ///   at `v_cmd`; [`Tsm::task_control_rate`]). Absent when the law's output is held.
    ///
    /// The rest of the Jacobian is smooth: a finite difference of
    /// [`ClosedLoop::rhs_fixed_bound_rate`] plus the second term is the whole.
    ///
    /// # Errors
    /// As [`ClosedLoop::evaluate`].
    pub fn evaluate_with_cusp(
        &self,
        t: f64,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
    ) -> Result<(Eval, Option<CuspJacobian>), Error> {
        let reference = self.trajectory.eval(t);
        let c = self.core(t, &reference, x, force, held, Pass::ObserveWithCusp)?;
        Ok((Self::eval_from(t, x, force, &c), c.cusp))
    }

    fn eval_from(t: f64, x: &State, force: [f64; 2], c: &Core) -> Eval {
        Eval {
            t,
            x: *x,
            x_dot: c.x_dot,
            e: c.e,
            e_dot: c.e_dot,
            s: c.s,
            w_bound: c.w_bound,
            u: c.u,
            v_cmd: c.v_cmd,
            v_applied: c.v_applied,
            force,
            alpha: c.alpha,
            wrench_mismatch: c.wrench_mismatch,
            p: c.p,
        }
    }

    /// The state derivative `ẋ = f(t, x)` with the force held at `force`: the `x_dot` of
    /// [`ClosedLoop::evaluate`], bit for bit, without the observer's diagnostics.
    ///
    /// # Errors
    /// As [`ClosedLoop::evaluate`].
    pub fn rhs(
        &self,
        t: f64,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
    ) -> Result<State, Error> {
        self.rhs_at(t, &self.trajectory.eval(t), x, force, held)
    }

    /// [`ClosedLoop::rhs`] with the desired trajectory's sample at `t` given (see
    /// [`ClosedLoop::evaluate_at`]).
    pub(crate) fn rhs_at(
        &self,
        t: f64,
        reference: &Reference,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
    ) -> Result<State, Error> {
        self.core(t, reference, x, force, held, Pass::Rhs)
            .map(|c| c.x_dot)
    }

    /// [`ClosedLoop::rhs`] with the `ż` inside the bound `W` (14) held at `z_dot` (the TSM
    /// law; the baselines have no `W`). A finite-difference Jacobian of this function is
    /// smooth where that of [`ClosedLoop::rhs`] is not: `W` carries the cusps of `sig(·)^α`
    /// through `‖ż − p̈_d‖`, whose slope [`ClosedLoop::evaluate_with_cusp`] supplies analytically.
    ///
    /// # Errors
    /// As [`ClosedLoop::evaluate`].
    pub fn rhs_fixed_bound_rate(
        &self,
        t: f64,
        x: &State,
        force: [f64; 2],
        held: Option<&Held>,
        z_dot: &Vec6,
    ) -> Result<State, Error> {
        let reference = self.trajectory.eval(t);
        self.core(t, &reference, x, force, held, Pass::FixedBoundRate(z_dot))
            .map(|c| c.x_dot)
    }

    /// The analytic non-smooth Jacobian of [`ClosedLoop::evaluate_with_cusp`] from one pass's
    /// plant, law input and law output.
    fn cusp(
        &self,
        law: &Tsm<6>,
        reference: &Reference,
        dy: &Dynamics,
        task: &TaskInput<6>,
        j_hat: &Mat6,
        s: &Vec6,
        v_cmd: &Vec11,
        z_dot: &Vec6,
        held: bool,
    ) -> Option<CuspJacobian> {
        let &(_, pd_d, pdd_d) = reference;
        let (d1, d2) = law.z_rate_slopes(&task.e, &task.e_dot, 1e-15);
        // diag(d) J: scale the rows.
        let z_q = Mat6::from_fn(|r, c| d1[r] * dy.J[(r, c)]);
        let z_qd = Mat6::from_fn(|r, c| d2[r] * dy.J[(r, c)]);
        let z_t = -d1.component_mul(&pd_d) - d2.component_mul(&pdd_d);
        let mut jac = CuspJacobian {
            z_q,
            z_qd,
            z_t,
            qdd_w: Vec6::zeros(),
            w_q: Vec6::zeros(),
            w_qd: Vec6::zeros(),
            w_t: 0.0,
        };
        let r = z_dot - pdd_d;
        let r_norm = r.norm();
        if held || r_norm == 0.0 {
            return Some(jac);
        }
        let n = r / r_norm;
        let mut dv = self
            .allocator
            .allocate(&dy.B, &j_hat.tr_mul(&law.task_control_rate(s)))
            .ok()?;
        if self.thrusters == ThrusterMode::ClipAndDouble {
            for i in 0..8 {
                dv[i] *= if v_cmd[i] < 0.0 { 0.0 } else { 2.0 };
            }
        }
        jac.qdd_w = spacemanip_model::math::cholesky_solve(&dy.M, &dy.B.mul(&dv))?;
        jac.w_q = z_q.tr_mul(&n);
        jac.w_qd = z_qd.tr_mul(&n);
        jac.w_t = n.dot(&z_t);
        Some(jac)
    }

    /// Checks what a fast right-hand side does not: `Ĵ` non-singular (hypothesis (7)) and a
    /// finite state. [`ClosedLoop::evaluate`] does this too, so the integrators check every
    /// accepted state (they evaluate each one for the observer).
    ///
    /// # Errors
    /// [`Error::JacobianSingular`] or [`Error::NonFinite`].
    pub fn check_health(&self, t: f64, x: &State) -> Result<(), Error> {
        if !all_finite(x) {
            return Err(Error::NonFinite {
                what: "state",
                t,
                state: Self::state_vec(x),
            });
        }
        let q: Vec6 = x.fixed_rows::<6>(0).into();
        let j_hat = self.uncertainty.jacobian_estimate(&self.model.jacobian(&q));
        Self::check_jacobian(t, x, &j_hat)
    }

    /// [`Error::JacobianSingular`] unless `|det Ĵ|` exceeds `1e-12` times the product of
    /// its row norms (Hadamard's bound: scale-aware).
    fn check_jacobian(t: f64, x: &State, j_hat: &Mat6) -> Result<(), Error> {
        let det = determinant(j_hat);
        // One square root of the product of the squared row norms (no overflow or
        // underflow for Jacobians within 1e±25 of unit scale).
        let hadamard = rows(j_hat)
            .iter()
            .map(|r| r.iter().map(|v| v * v).sum::<f64>())
            .product::<f64>()
            .sqrt();
        if !(det.abs() > 1e-12 * hadamard) {
            return Err(Error::JacobianSingular {
                t,
                det: det.abs(),
                state: Self::state_vec(x),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_and_double_keeps_signs_and_torques() {
        let v = Vec11::from_fn(|i, _| if i % 2 == 0 { 0.5 } else { -0.25 });
        let a = ThrusterMode::ClipAndDouble.apply(&v);
        for i in 0..8 {
            assert_eq!(a[i], if v[i] < 0.0 { 0.0 } else { 2.0 * v[i] });
        }
        for i in 8..11 {
            assert_eq!(a[i], v[i]);
        }
        assert_eq!(ThrusterMode::Bidirectional.apply(&v), v);
        // A commanded −0 is applied as +0 (summaries and CSV never show "-0").
        let zero = ThrusterMode::ClipAndDouble.apply(&Vec11::repeat(-0.0));
        assert!(zero.iter().take(8).all(|x| x.to_bits() == 0));
    }

    #[test]
    fn determinant_matches_nalgebra() {
        let a = Mat6::from_fn(|r, c| (((r * 6 + c) * (r + 2 * c + 1)) as f64 * 0.37).sin());
        assert!((determinant(&a) - a.determinant()).abs() < 1e-13 * a.determinant().abs());
        assert!((determinant_pivoted(&a) - a.determinant()).abs() < 1e-13 * a.determinant().abs());
        // Diagonally dominant (no exchange: the first path), and with a zero leading pivot
        // (the second), and with a NaN.
        let d = a + Mat6::identity() * 10.0;
        assert!((determinant(&d) - d.determinant()).abs() < 1e-13 * d.determinant().abs());
        let mut z = d;
        z[(0, 0)] = 0.0;
        assert!((determinant(&z) - z.determinant()).abs() < 1e-13 * z.determinant().abs());
        z[(2, 3)] = f64::NAN;
        assert!(determinant(&z).is_nan());
        let mut singular = a;
        let r0 = singular.row(0).into_owned();
        singular.set_row(3, &(r0 * 2.0));
        assert!(determinant(&singular).abs() < 1e-14);
        assert_eq!(determinant(&Mat6::zeros()), 0.0);
    }

    #[test]
    fn cusp_jacobian_z_rows_match_finite_differences_at_rest() {
        use rand::SeedableRng;
        let unc = Uncertainty::draw(0.1, &mut rand_pcg::Pcg64Mcg::seed_from_u64(3));
        let (cl, mut x) = ClosedLoop::paper(unc, ForceSignal::Constant([0.3, 0.5]));
        // Off the trajectory by centimetres (far from the cusps of sig(e)); q̇ = 0, so the
        // omitted D2 ∂(Jq̇)/∂q vanishes and the q columns are exact.
        for (i, dq) in [0.02, -0.03, 0.05, 0.04, -0.02, 0.03].iter().enumerate() {
            x[i] += dq;
        }
        let t = 0.7;
        let zdot = |t: f64, x: &State| -> Vec6 {
            cl.rhs(t, x, [0.3, 0.5], None)
                .unwrap()
                .fixed_rows::<6>(12)
                .into()
        };
        let column = |x: &State, k: usize| {
            let h = 1e-6;
            let (mut p, mut m) = (*x, *x);
            p[k] += h;
            m[k] -= h;
            (zdot(t, &p) - zdot(t, &m)) / (2.0 * h)
        };
        let cusp = |x: &State| cl.evaluate_with_cusp(t, x, [0.3, 0.5], None).unwrap().1;
        let cj = cusp(&x).unwrap();
        let (dq, dt) = (cj.z_q, cj.z_t);
        for k in 0..6 {
            let want = dq.column(k);
            assert!(
                (column(&x, k) - want).amax() < 1e-5 * want.amax().max(1.0),
                "q column {k}"
            );
        }
        let h = 1e-6;
        let ft = (zdot(t + h, &x) - zdot(t - h, &x)) / (2.0 * h);
        assert!((ft - dt).amax() < 1e-5 * dt.amax().max(1.0));
        // The q̇ columns, with every ė_i away from its cusp.
        for i in 6..12 {
            x[i] = 0.01 * (i as f64 - 8.5);
        }
        let dqd = cusp(&x).unwrap().z_qd;
        for k in 0..6 {
            let want = dqd.column(k);
            let got = column(&x, k + 6);
            assert!(
                (got - want).amax() < 1e-5 * want.amax().max(1.0),
                "q̇ column {k}"
            );
        }
        // A baseline has no z.
        let pd = ClosedLoop {
            controller: Controller::TransposePd { kp: 1.0, kd: 1.0 },
            ..cl.clone()
        };
        assert!(
            pd.evaluate_with_cusp(t, &x, [0.3, 0.5], None)
                .unwrap()
                .1
                .is_none()
        );
    }

    #[test]
    fn cusp_jacobian_completes_the_fixed_bound_jacobian() {
        use rand::SeedableRng;
        let unc = Uncertainty::draw(0.1, &mut rand_pcg::Pcg64Mcg::seed_from_u64(5));
        let (cl, mut x) = ClosedLoop::paper(unc, ForceSignal::Constant([0.3, 0.5]));
        let (t, f) = (0.4, [0.3, 0.5]);
        for (i, dq) in [0.02, -0.03, 0.05, 0.04, -0.02, 0.03].iter().enumerate() {
            x[i] += dq;
        }
        // The q̈ rows: d/dx rhs = d/dx rhs_fixed_bound_rate + qdd_w (∂W/∂x)ᵀ, away from the
        // cusps; q columns at rest (the omitted O(‖q̇‖) term vanishes), q̇ columns in motion.
        let check = |x: &State, columns: std::ops::Range<usize>| {
            let (ev, c) = cl.evaluate_with_cusp(t, x, f, None).unwrap();
            let (z_dot, c): (Vec6, _) = (ev.x_dot.fixed_rows::<6>(12).into(), c.unwrap());
            assert!(c.qdd_w.amax() > 0.0);
            for k in columns {
                let h = 1e-7;
                let (mut p, mut m) = (*x, *x);
                p[k] += h;
                m[k] -= h;
                let d = |a: State, b: State| -> Vec6 {
                    ((a - b) / (2.0 * h)).fixed_rows::<6>(6).into()
                };
                let full = d(
                    cl.rhs(t, &p, f, None).unwrap(),
                    cl.rhs(t, &m, f, None).unwrap(),
                );
                let fixed = d(
                    cl.rhs_fixed_bound_rate(t, &p, f, None, &z_dot).unwrap(),
                    cl.rhs_fixed_bound_rate(t, &m, f, None, &z_dot).unwrap(),
                );
                let w = if k < 6 { c.w_q[k] } else { c.w_qd[k - 6] };
                let want = fixed + c.qdd_w * w;
                assert!(
                    (full - want).amax() < 1e-5 * full.amax().max(1.0),
                    "column {k}: {full} vs {want}"
                );
                assert!(
                    (full - fixed).amax() > 1e-3 * full.amax(),
                    "column {k}: no W path"
                );
            }
        };
        check(&x, 0..6);
        for i in 6..12 {
            x[i] = 0.01 * (i as f64 - 8.5);
        }
        check(&x, 6..12);
    }

    #[test]
    fn structured_allocation_matches_the_pseudo_inverse() {
        use rand::SeedableRng;
        let model = Model::new(spacemanip_model::Params::default()).unwrap();
        let y = Vec6::from_fn(|i, _| (i as f64 * 0.9).sin() + 0.3);
        for seed in [7, 8, 9] {
            let unc = Uncertainty::draw(0.3, &mut rand_pcg::Pcg64Mcg::seed_from_u64(seed));
            let alloc = Allocator::new(&model, &unc);
            for &theta in &[0.0, 0.3, -1.7, 2.9, 12.0] {
                let q = Vec6::new(0.0, 0.0, theta, 0.0, 0.0, 0.0);
                let b = model.evaluate(&q, &Vec6::zeros()).B;
                let b_hat = unc.control_matrix_estimate(&b.matrix());
                let want = spacemanip_control::allocate(&b_hat, &Mat6::identity(), &y).unwrap();
                let got = alloc.allocate(&b, &y).unwrap();
                assert!(
                    (got - want).amax() < 1e-12 * want.amax(),
                    "seed {seed}, θ = {theta}: {got} vs {want}"
                );
            }
        }
        // B̂ rank deficient at every attitude (a row of zeros in the constant block R)...
        let b0 = model.control_matrix(&Vec6::zeros());
        let mut unc = Uncertainty::<6, 11>::zero();
        unc.db.set_row(4, &(-b0.row(4)));
        let b = model.evaluate(&Vec6::zeros(), &Vec6::zeros()).B;
        assert!(matches!(
            Allocator::new(&model, &unc).allocate(&b, &y),
            Err(ControlError::RankDeficient { .. })
        ));
        // ...or only at θ = 0 (the force rows equal there): the Schur complement's pivot.
        let mut unc = Uncertainty::<6, 11>::zero();
        unc.db.set_row(1, &(b0.row(0) - b0.row(1)));
        let alloc = Allocator::new(&model, &unc);
        assert!(matches!(
            alloc.allocate(&b, &y),
            Err(ControlError::RankDeficient { .. })
        ));
        let b1 = model
            .evaluate(&Vec6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0), &Vec6::zeros())
            .B;
        assert!(alloc.allocate(&b1, &y).is_ok());
    }

    #[test]
    fn spectral_norm_matches_svd() {
        let j = Mat6::from_fn(|r, c| ((r * 6 + c) as f64 * 0.37).sin());
        let svd = j.fixed_rows::<2>(0).svd(false, false);
        assert!((spectral_norm_2x6(&j) - svd.singular_values.max()).abs() < 1e-12);
    }
}
