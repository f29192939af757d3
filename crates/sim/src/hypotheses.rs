//! Theorem 1's hypotheses, evaluated on the true plant along a run.
//!
//! The proof of Theorem 1 needs, at every instant,
//!
//! - (7) `0 < a ≤ λ_min(Ĵ M⁻¹ Ĵᵀ)`;
//! - (8) `|λ_min(sym((J − Ĵ) M⁻¹ Ĵᵀ))| ≤ b1`, `|λ_min(sym(J M⁻¹ (B − B̂) B̂⁺ Ĵᵀ))| ≤ b2`,
//!   `0 ≤ b1 + b2 < a` (`sym(A) = (A + Aᵀ)/2`);
//! - (14) `‖R‖ ≤ W`, with `R = J̇q̇ − J M⁻¹ C q̇ + J M⁻¹ d − p̈_d + ω0 sig(e)^α1 + ω1 sig(ė)^α2`
//!   the drift of the sliding vector in (13), `ṡ = J M⁻¹ B B̂⁺ Ĵᵀ u + R`;
//! - (2) `‖d‖ ≤ α`.
//!
//! `M`, `C`, `J`, `J̇`, `B` and `d` are the TRUE plant's (the closed loop's [`Plant`] and
//! force); `Ĵ`, `B̂` the controller's estimates (27); `a`, `b1`, `b2`, `W` and `α` what the
//! controller was configured with. [`HypothesisSample`] evaluates them at one instant,
//! [`HypothesisChecker`] is an [`Observer`] that accumulates a [`HypothesisReport`] over a
//! run, and [`estimate_a`] follows the paper's suggestion under (8): solve `f(q) = p_d(t)`
//! along the trajectory and take the smallest `λ_min(J M⁻¹ Jᵀ)` with the nominal `J`, `M`.
//!
//! (13) assumes that the plant receives `v = B̂⁺ Ĵᵀ u` (9). The thruster post-processing of
//! Section 4 changes `v`; the sample reports the resulting extra drift
//! `J M⁻¹ B (v_applied − v_cmd)` separately ([`HypothesisSample::post_processing_norm`]),
//! since no hypothesis of the theorem covers it.
//!
//! ```
//! use spacemanip_control::{Gains, Tsm, Uncertainty};
//! use spacemanip_disturbance::ForceSignal;
//! use spacemanip_model::{Model, Params, ThrusterMode, Vec6};
//! use spacemanip_sim::*;
//!
//! let q0 = Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]);
//! let params = Params { thrusters: ThrusterMode::Bidirectional, ..Params::default() };
//! let (cl, x0) = ClosedLoop::new(
//!     Model::new(params).unwrap(),
//!     Tsm::new(Gains::paper()).unwrap(),
//!     Uncertainty::default(),
//!     PaperTrajectory::default(),
//!     ForceSignal::constant(&[0.3, 0.5]),
//!     &q0,
//!     &Vec6::zeros(),
//! );
//! let sample = HypothesisSample::evaluate(&cl, 0.0, &x0, &[0.3, 0.5, 0.0]).unwrap();
//! // Exact model: the two terms of (8) vanish, and ‖F‖ < F_bound gives (2).
//! assert!(sample.b1_term < 1e-12 && sample.b2_term < 1e-12);
//! assert!(sample.holds_8() && sample.holds_2());
//! ```

use std::ops::ControlFlow;

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, DimMul, OMatrix, OVector, U1, U3};
use spacemanip_control::{AnyController, Controller, Tsm, pseudo_inverse};
use spacemanip_disturbance::Force;
use spacemanip_model::{Plant, TaskReference};

use crate::Error;
use crate::closed_loop::{ClosedLoop, Eval, LoopState, LoopStorage};
use crate::system::{Observer, System};
use crate::trajectory::Trajectory;

/// A controller that may be the TSM law, whose Theorem 1 the hypotheses concern.
pub trait TsmLaw {
    /// The TSM law, if this is it.
    fn tsm(&self) -> Option<&Tsm>;
}

impl TsmLaw for Tsm {
    fn tsm(&self) -> Option<&Tsm> {
        Some(self)
    }
}

impl TsmLaw for AnyController {
    fn tsm(&self) -> Option<&Tsm> {
        match self {
            Self::Tsm(law) => Some(law),
            _ => None,
        }
    }
}

/// Smallest eigenvalue of the symmetric part `(A + Aᵀ)/2` of a square matrix.
fn lambda_min_sym<N: Dim>(a: &OMatrix<f64, N, N>) -> f64
where
    DefaultAllocator: Allocator<N, N>,
{
    let n = a.nrows();
    let a = DMatrix::from_fn(n, n, |r, c| a[(r, c)]);
    ((&a + a.transpose()) * 0.5)
        .symmetric_eigen()
        .eigenvalues
        .min()
}

fn state_vec<D: Dim>(x: &OVector<f64, D>) -> Vec<f64>
where
    DefaultAllocator: Allocator<D>,
{
    x.iter().copied().collect()
}

/// The loop's TSM law, or [`Error::NotTsm`].
fn tsm_law<P, C, T>(cl: &ClosedLoop<P, C, T>) -> Result<Tsm, Error>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv> + TsmLaw,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    cl.controller().tsm().copied().ok_or(Error::NotTsm {
        controller: cl.controller().name(),
    })
}

/// Theorem 1's hypotheses at one instant `(t, x)` of the closed loop, each computed term
/// beside the constant it must respect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HypothesisSample {
    /// Time `[s]`.
    pub t: f64,
    /// `λ_min(Ĵ M⁻¹ Ĵᵀ)` with the true `M`, eq. (7) `[1/kg]`-type units (task acceleration
    /// per unit `u`).
    pub lambda_min: f64,
    /// The controller's `a` of (7).
    pub a: f64,
    /// `|λ_min(sym((J − Ĵ) M⁻¹ Ĵᵀ))|`, first term of (8).
    pub b1_term: f64,
    /// The controller's `b1` of (8).
    pub b1: f64,
    /// `|λ_min(sym(J M⁻¹ (B − B̂) B̂⁺ Ĵᵀ))|`, second term of (8).
    pub b2_term: f64,
    /// The controller's `b2` of (8).
    pub b2: f64,
    /// `‖R‖` of (13), from the true plant and force.
    pub r_norm: f64,
    /// The bound `W` of (14) the law uses.
    pub w_bound: f64,
    /// `‖d‖ = ‖J_{e,xy}ᵀ F‖` of (23) `[N, N·m]`.
    pub d_norm: f64,
    /// The bound `α` of (2) the law uses `[N, N·m]`.
    pub alpha: f64,
    /// `‖s‖`, eq. (12).
    pub s_norm: f64,
    /// `‖J M⁻¹ B v_cmd‖`, the controlled part of `ṡ` in (13) with `v_cmd = B̂⁺ Ĵᵀ u`.
    pub input_norm: f64,
    /// `‖J M⁻¹ B (v_applied − v_cmd)‖`: the drift the thruster post-processing adds to
    /// (13); zero for [`ThrusterMode::Bidirectional`](spacemanip_model::ThrusterMode::Bidirectional).
    pub post_processing_norm: f64,
}

impl HypothesisSample {
    /// Evaluates the hypotheses at `(t, x)` with disturbance force `force` `[N]` (world
    /// frame), for the loop's TSM law and estimates.
    ///
    /// # Errors
    /// [`Error::NotTsm`] if the loop's controller is not the TSM law;
    /// [`Error::MassMatrixNotPositiveDefinite`]; [`Error::Control`] if `B̂` has no
    /// pseudo-inverse; the loop's faults at `(t, x)`.
    #[allow(non_snake_case)] // M, J, B are the paper's names.
    pub fn evaluate<P, C, T>(
        cl: &ClosedLoop<P, C, T>,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
    ) -> Result<Self, Error>
    where
        P: Plant,
        P::Nv: DimMul<U3>,
        C: Controller<P::Nv> + TsmLaw,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        let law = tsm_law(cl)?;
        let g = law.gains();
        let mut ws = cl.new_workspace();
        let mut ev = cl.observation();
        let reference = cl.reference(t);
        cl.observe(&mut ws, t, &reference, x, force, None, false, &mut ev)?;
        let plant = cl.plant();
        let pw = &ws.plant;
        let task = plant.task(pw);
        let chol = plant.mass_matrix(pw).clone().cholesky().ok_or_else(|| {
            Error::MassMatrixNotPositiveDefinite {
                t,
                state: state_vec(x),
            }
        })?;
        let B = plant.actuation_matrix(pw);
        let b_hat = cl.uncertainty().control_matrix_estimate(&B);
        let b_pinv = pseudo_inverse(&b_hat).map_err(|source| Error::Control {
            t,
            source,
            state: state_vec(x),
        })?;
        let J = task.jacobian;
        let j_hat = cl.uncertainty().jacobian_estimate(J);
        // M⁻¹ Ĵᵀ, shared by (7) and both terms of (8).
        let minv_jhat_t = chol.solve(&j_hat.transpose());
        let lambda_min = lambda_min_sym(&(&j_hat * &minv_jhat_t));
        let b1_term = lambda_min_sym(&((J - &j_hat) * &minv_jhat_t)).abs();
        let minv_db = chol.solve(&(&B - &b_hat));
        let b2_term = lambda_min_sym(&(J * minv_db * &b_pinv * j_hat.transpose())).abs();

        // (13): R = J̇v + J M⁻¹ (d − C v) − p̈_d + ż.
        let z_dot = ev.z_dot();
        let d = plant.disturbance(pw, force);
        let pdd_d = task.reference_acceleration.unwrap_or(&reference.p_ddot);
        let r = task.bias + J * chol.solve(&(&d - plant.nle(pw))) - pdd_d + &z_dot;
        let alpha = plant.disturbance_gain(pw) * g.f_bound;
        let v_cmd = &b_pinv * (j_hat.transpose() * &ev.u);
        let v_applied = plant.apply_actuators(&v_cmd);
        let input_norm = (J * chol.solve(&plant.actuate(pw, &v_cmd))).norm();
        let post_processing_norm =
            (J * chol.solve(&plant.actuate(pw, &(&v_applied - &v_cmd)))).norm();
        Ok(Self {
            t,
            lambda_min,
            a: g.a,
            b1_term,
            b1: g.b1,
            b2_term,
            b2: g.b2,
            r_norm: r.norm(),
            w_bound: ev.w_bound,
            d_norm: d.norm(),
            alpha,
            s_norm: ev.s.norm(),
            input_norm,
            post_processing_norm,
        })
    }

    /// [`HypothesisSample::evaluate`] at an accepted step of a run.
    ///
    /// # Errors
    /// As [`HypothesisSample::evaluate`].
    pub fn from_eval<P, C, T>(cl: &ClosedLoop<P, C, T>, ev: &Eval<P>) -> Result<Self, Error>
    where
        P: Plant,
        P::Nv: DimMul<U3>,
        C: Controller<P::Nv> + TsmLaw,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        Self::evaluate(cl, ev.t, &ev.x, &ev.force)
    }
    /// (7): `a ≤ λ_min(Ĵ M⁻¹ Ĵᵀ)` (`a > 0` is checked by the gains).
    pub fn holds_7(&self) -> bool {
        self.a <= self.lambda_min
    }

    /// First half of (8): `|λ_min(sym((J − Ĵ) M⁻¹ Ĵᵀ))| ≤ b1`.
    pub fn holds_8_b1(&self) -> bool {
        self.b1_term <= self.b1
    }

    /// Second half of (8): `|λ_min(sym(J M⁻¹ (B − B̂) B̂⁺ Ĵᵀ))| ≤ b2`.
    pub fn holds_8_b2(&self) -> bool {
        self.b2_term <= self.b2
    }

    /// (8): both terms within their bounds (`b1 + b2 < a` is checked by the gains).
    pub fn holds_8(&self) -> bool {
        self.holds_8_b1() && self.holds_8_b2()
    }

    /// (14): `‖R‖ ≤ W`.
    pub fn holds_14(&self) -> bool {
        self.r_norm <= self.w_bound
    }

    /// (2): `‖d‖ ≤ α`.
    pub fn holds_2(&self) -> bool {
        self.d_norm <= self.alpha
    }

    /// (7), (8), (14) and (2) together: the proof of Theorem 1 applies at this instant.
    pub fn holds_all(&self) -> bool {
        self.holds_7() && self.holds_8() && self.holds_14() && self.holds_2()
    }

    /// `λ_min − b1_term − b2_term`: positive iff (7)–(8) hold with the tightest constants
    /// `a = λ_min`, `b1 = b1_term`, `b2 = b2_term` at this instant, i.e. iff some choice of
    /// `a`, `b1`, `b2` (and hence of `c`) would satisfy them here.
    pub fn tight_margin(&self) -> f64 {
        self.lambda_min - self.b1_term - self.b2_term
    }
}

/// First time `[s]` each hypothesis failed during a run (`None`: it never failed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FirstFailure {
    /// (7) `a ≤ λ_min(Ĵ M⁻¹ Ĵᵀ)`.
    pub eq7: Option<f64>,
    /// (8), the `b1` term.
    pub eq8_b1: Option<f64>,
    /// (8), the `b2` term.
    pub eq8_b2: Option<f64>,
    /// (14) `‖R‖ ≤ W`.
    pub eq14: Option<f64>,
    /// (2) `‖d‖ ≤ α`.
    pub eq2: Option<f64>,
}

/// Theorem 1's hypotheses over a run, from a [`HypothesisChecker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HypothesisReport {
    /// Instants evaluated.
    pub samples: u64,
    /// `(min, max)` of `λ_min(Ĵ M⁻¹ Ĵᵀ)`, eq. (7).
    pub lambda_min_range: (f64, f64),
    /// `(min, max)` of the `b1` term of (8).
    pub b1_range: (f64, f64),
    /// `(min, max)` of the `b2` term of (8).
    pub b2_range: (f64, f64),
    /// `max ‖R‖/W`, eq. (14) (≤ 1 when it holds).
    pub r_over_w_max: f64,
    /// `max ‖d‖/α`, eq. (2) (≤ 1 when it holds).
    pub d_over_alpha_max: f64,
    /// `min (λ_min − b1_term − b2_term)` ([`HypothesisSample::tight_margin`]).
    pub tight_margin_min: f64,
    /// `max ‖J M⁻¹ B (v_applied − v_cmd)‖ / ‖J M⁻¹ B v_cmd‖`: the thruster post-processing's
    /// departure from (9), relative to the controlled part of (13) (0 where `v_cmd = 0`).
    pub post_processing_ratio_max: f64,
    /// First failure time of each hypothesis.
    pub first_failure: FirstFailure,
    /// Every hypothesis held at every evaluated instant.
    pub hypotheses_hold: bool,
}

/// An [`Observer`] evaluating a [`HypothesisSample`] at accepted steps of a run and
/// accumulating a [`HypothesisReport`]. If an evaluation fails, it keeps the error
/// ([`HypothesisChecker::error`]) and stops the run.
#[derive(Debug)]
pub struct HypothesisChecker<'a, P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv> + TsmLaw,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    cl: &'a ClosedLoop<P, C, T>,
    interval: f64,
    next: f64,
    report: HypothesisReport,
    error: Option<Error>,
}

impl<'a, P, C, T> HypothesisChecker<'a, P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv> + TsmLaw,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// A checker for the loop `cl`, evaluating every accepted step.
    ///
    /// # Errors
    /// [`Error::NotTsm`] if the loop's controller is not the TSM law.
    pub fn new(cl: &'a ClosedLoop<P, C, T>) -> Result<Self, Error> {
        tsm_law(cl)?;
        let empty = (f64::INFINITY, f64::NEG_INFINITY);
        Ok(Self {
            cl,
            interval: 0.0,
            next: 0.0,
            report: HypothesisReport {
                samples: 0,
                lambda_min_range: empty,
                b1_range: empty,
                b2_range: empty,
                r_over_w_max: 0.0,
                d_over_alpha_max: 0.0,
                tight_margin_min: f64::INFINITY,
                post_processing_ratio_max: 0.0,
                first_failure: FirstFailure::default(),
                hypotheses_hold: true,
            },
            error: None,
        })
    }

    /// Evaluates at the first accepted step at or after `0, interval, 2 interval, …` `[s]`
    /// instead of at every step. By default 0 (every accepted step).
    pub fn with_interval(mut self, interval: f64) -> Self {
        self.interval = interval.max(0.0);
        self
    }

    /// Adds one sample to the report.
    pub fn add(&mut self, s: &HypothesisSample) {
        let r = &mut self.report;
        let widen = |range: &mut (f64, f64), v: f64| {
            range.0 = range.0.min(v);
            range.1 = range.1.max(v);
        };
        r.samples += 1;
        widen(&mut r.lambda_min_range, s.lambda_min);
        widen(&mut r.b1_range, s.b1_term);
        widen(&mut r.b2_range, s.b2_term);
        r.r_over_w_max = r.r_over_w_max.max(s.r_norm / s.w_bound);
        r.d_over_alpha_max = r.d_over_alpha_max.max(s.d_norm / s.alpha);
        r.tight_margin_min = r.tight_margin_min.min(s.tight_margin());
        if s.input_norm > 0.0 {
            r.post_processing_ratio_max = r
                .post_processing_ratio_max
                .max(s.post_processing_norm / s.input_norm);
        }
        let ff = &mut r.first_failure;
        for (holds, first) in [
            (s.holds_7(), &mut ff.eq7),
            (s.holds_8_b1(), &mut ff.eq8_b1),
            (s.holds_8_b2(), &mut ff.eq8_b2),
            (s.holds_14(), &mut ff.eq14),
            (s.holds_2(), &mut ff.eq2),
        ] {
            if !holds && first.is_none() {
                *first = Some(s.t);
            }
        }
        r.hypotheses_hold &= s.holds_all();
    }

    /// The report so far (complete once the run has ended).
    pub fn report(&self) -> HypothesisReport {
        self.report
    }

    /// The evaluation error that stopped the run, if any.
    pub fn error(&self) -> Option<&Error> {
        self.error.as_ref()
    }
}

impl<P, C, T> Observer<Eval<P>> for HypothesisChecker<'_, P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv> + TsmLaw,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn observe(&mut self, ev: &Eval<P>) -> ControlFlow<()> {
        if self.interval > 0.0 && ev.t < self.next - 1e-9 * self.interval {
            return ControlFlow::Continue(());
        }
        if self.interval > 0.0 {
            self.next = ((ev.t / self.interval + 1e-9).floor() + 1.0) * self.interval;
        }
        match HypothesisSample::from_eval(self.cl, ev) {
            Ok(s) => {
                self.add(&s);
                ControlFlow::Continue(())
            }
            Err(e) => {
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }
}

/// Newton's method stops when `‖e(q)‖ ≤ NEWTON_TOL` `[m, rad]`.
const NEWTON_TOL: f64 = 1e-13;
/// Iteration limit of Newton's method.
const NEWTON_MAX_ITER: u32 = 50;

/// `(e, J)` at one configuration.
type TaskLinearisation<Nv> = (OVector<f64, Nv>, OMatrix<f64, Nv, Nv>);

/// Configurations `q(t)` along a trajectory, one per requested time `[s]`.
pub type Path<Nq> = Vec<(f64, OVector<f64, Nq>)>;

/// The task error `e(q)` and Jacobian `J(q)` against a fixed task point `p` (`ṗ_d = p̈_d = 0`).
fn task_error_at<P: Plant>(
    plant: &P,
    ws: &mut P::Workspace,
    q: &OVector<f64, P::Nq>,
    reference: &TaskReference<P::Nv>,
) -> TaskLinearisation<P::Nv>
where
    DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    let v = OVector::<f64, P::Nv>::zeros_generic(plant.nv(), U1);
    plant.evaluate(q, &v, reference, ws);
    let task = plant.task(ws);
    (task.e.clone(), task.jacobian.clone())
}

/// Solves the task `e(q) = 0` at the task point `p` (the extended kinematics `f(q) = p`,
/// (21)–(22)) by Newton's method on the square task Jacobian `J`, starting from `q_start`,
/// with step halving whenever a full step does not reduce `‖e‖`. Returns `q` with
/// `‖e(q)‖ ≤ 1e-13`. `t` only labels the error.
///
/// # Errors
/// [`Error::NewtonFailed`] if `J` is singular at an iterate or 50 iterations do not reach
/// the tolerance.
pub fn solve_kinematics<P: Plant>(
    plant: &P,
    p: &OVector<f64, P::Nv>,
    q_start: &OVector<f64, P::Nq>,
    t: f64,
) -> Result<OVector<f64, P::Nq>, Error>
where
    DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
    P::Nv: nalgebra::DimMin<P::Nv, Output = P::Nv>,
{
    let reference = TaskReference {
        p: p.clone(),
        p_dot: p.map(|_| 0.0),
        p_ddot: p.map(|_| 0.0),
    };
    let mut ws = plant.workspace();
    let mut q = q_start.clone();
    let (mut r, mut jac) = task_error_at(plant, &mut ws, &q, &reference);
    let fail = |q: &OVector<f64, P::Nq>, residual: f64, iterations| Error::NewtonFailed {
        t,
        residual,
        iterations,
        q: q.iter().copied().collect(),
    };
    let step_to = |q: &OVector<f64, P::Nq>, step: &OVector<f64, P::Nv>, lambda: f64| {
        let d = step * (-lambda);
        if plant.is_euclidean() {
            q + OVector::<f64, P::Nq>::from_iterator_generic(plant.nq(), U1, d.iter().copied())
        } else {
            plant.retract(q, &d)
        }
    };
    for it in 0..NEWTON_MAX_ITER {
        if r.norm() <= NEWTON_TOL {
            return Ok(q);
        }
        let step = jac.lu().solve(&r).ok_or_else(|| fail(&q, r.norm(), it))?;
        let mut lambda = 1.0;
        loop {
            let q_new = step_to(&q, &step, lambda);
            let (r_new, jac_new) = task_error_at(plant, &mut ws, &q_new, &reference);
            // Near convergence rounding makes ‖r‖ stall: accept the full step there.
            if r_new.norm() < r.norm() || lambda == 1.0 && r.norm() < 1e-10 {
                q = q_new;
                r = r_new;
                jac = jac_new;
                break;
            }
            lambda *= 0.5;
            if lambda < 1e-6 {
                return Err(fail(&q, r.norm(), it));
            }
        }
    }
    if r.norm() <= NEWTON_TOL {
        Ok(q)
    } else {
        Err(fail(&q, r.norm(), NEWTON_MAX_ITER))
    }
}

/// Configurations `q_d(t_k)` with `e(q_d(t_k)) = 0` against `p_d(t_k)` at the given times
/// `[s]` (in the order given), each Newton solve ([`solve_kinematics`]) starting from the
/// previous solution, the first from `q_start`.
///
/// # Errors
/// As [`solve_kinematics`].
pub fn configurations_along<P: Plant>(
    plant: &P,
    trajectory: &dyn Trajectory<P::Nv>,
    q_start: &OVector<f64, P::Nq>,
    times: &[f64],
) -> Result<Path<P::Nq>, Error>
where
    DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
    P::Nv: nalgebra::DimMin<P::Nv, Output = P::Nv>,
{
    let mut q = q_start.clone();
    let mut out = Vec::with_capacity(times.len());
    for &t in times {
        let p_d = trajectory.sample(t).p;
        q = solve_kinematics(plant, &p_d, &q, t)?;
        out.push((t, q.clone()));
    }
    Ok(out)
}

/// The estimate of `a` of (7) suggested under (8): the smallest `λ_min(J M⁻¹ Jᵀ)` with the
/// nominal `J`, `M` at the configurations solving the task on the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct AEstimate {
    /// `min_k λ_min(J M⁻¹ Jᵀ)(q_d(t_k))`.
    pub a: f64,
    /// The time `t_k` of the minimum `[s]`.
    pub t: f64,
    /// The configuration `q_d(t_k)` of the minimum.
    pub q: Vec<f64>,
    /// `max_k λ_min(J M⁻¹ Jᵀ)(q_d(t_k))`, to show the spread.
    pub a_max: f64,
    /// Times evaluated.
    pub samples: usize,
}

/// `λ_min(J M⁻¹ Jᵀ)` at `q` with the plant's nominal `J` and `M`.
///
/// # Errors
/// [`Error::MassMatrixNotPositiveDefinite`] (reported at `t = NaN`, the state holding `q`).
#[allow(non_snake_case)] // M, J are the paper's names.
pub fn nominal_lambda_min<P: Plant>(plant: &P, q: &OVector<f64, P::Nq>) -> Result<f64, Error>
where
    DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    let nv = plant.nv();
    let zero = OVector::<f64, P::Nv>::zeros_generic(nv, U1);
    let reference = TaskReference {
        p: zero.clone(),
        p_dot: zero.clone(),
        p_ddot: zero.clone(),
    };
    let mut ws = plant.workspace();
    plant.evaluate(q, &zero, &reference, &mut ws);
    let chol = plant.mass_matrix(&ws).clone().cholesky().ok_or_else(|| {
        Error::MassMatrixNotPositiveDefinite {
            t: f64::NAN,
            state: q.iter().copied().collect(),
        }
    })?;
    let J = plant.task(&ws).jacobian;
    Ok(lambda_min_sym(&(J * chol.solve(&J.transpose()))))
}

/// Estimates `a` of (7) as the paper suggests under (8): solves the task on the trajectory
/// at the given times (see [`configurations_along`]; start `q_start`, e.g. the run's
/// `q(0)`), and returns the minimum of `λ_min(J M⁻¹ Jᵀ)` with the nominal `J` and `M`, and
/// where it is.
///
/// This ignores the model error: (7) concerns `Ĵ = J + ΔJ`, which [`HypothesisSample`]
/// evaluates along a run.
///
/// # Errors
/// As [`configurations_along`]; [`Error::InvalidSetting`] if `times` is empty.
pub fn estimate_a<P: Plant>(
    plant: &P,
    trajectory: &dyn Trajectory<P::Nv>,
    q_start: &OVector<f64, P::Nq>,
    times: &[f64],
) -> Result<AEstimate, Error>
where
    DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
    P::Nv: nalgebra::DimMin<P::Nv, Output = P::Nv>,
{
    if times.is_empty() {
        return Err(Error::InvalidSetting(crate::InvalidConfig::new(
            "times",
            "[]",
            "at least one sample time",
        )));
    }
    let mut best = AEstimate {
        a: f64::INFINITY,
        t: f64::NAN,
        q: q_start.iter().copied().collect(),
        a_max: f64::NEG_INFINITY,
        samples: 0,
    };
    for (t, q) in configurations_along(plant, trajectory, q_start, times)? {
        let l = nominal_lambda_min(plant, &q)?;
        if l < best.a {
            best.a = l;
            best.t = t;
            best.q = q.iter().copied().collect();
        }
        best.a_max = best.a_max.max(l);
        best.samples += 1;
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PaperTrajectory;
    use nalgebra::{DimName, U6, U11};
    use spacemanip_control::{Gains, PdGains, TransposePd, Uncertainty};
    use spacemanip_disturbance::ForceSignal;
    use spacemanip_model::{Model, Params, ThrusterMode, Vec6};

    type State = LoopState<U6>;

    /// The paper's loop with its gains and the thrusters `thrusters`, exact model.
    fn paper_loop(
        thrusters: ThrusterMode,
        uncertainty: Uncertainty<U6, U11>,
        force: [f64; 2],
    ) -> (ClosedLoop<Model, Tsm, PaperTrajectory>, State) {
        ClosedLoop::new(
            Model::new(Params {
                thrusters,
                ..Params::default()
            })
            .unwrap(),
            Tsm::new(Gains::paper()).unwrap(),
            uncertainty,
            PaperTrajectory::default(),
            ForceSignal::constant(&force),
            &q0(),
            &Vec6::zeros(),
        )
    }

    fn zero() -> Uncertainty<U6, U11> {
        Uncertainty::default()
    }

    fn q0() -> Vec6 {
        Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161])
    }

    fn times(n: usize, t_end: f64) -> Vec<f64> {
        (0..=n).map(|k| t_end * k as f64 / n as f64).collect()
    }

    #[test]
    fn newton_solves_the_extended_kinematics() {
        let model = Model::new(Params::default()).unwrap();
        let tr = PaperTrajectory::default();
        let sol = configurations_along(&model, &tr, &q0(), &times(50, 25.0)).unwrap();
        for (t, q) in &sol {
            let (p_d, _, _) = tr.eval(*t);
            let r = (model.forward_kinematics(q) - p_d).norm();
            assert!(r <= 1e-12, "t = {t}: ‖f(q) − p_d‖ = {r:e}");
        }
        // f(q(0)) ≈ p_d(0) to ~2.7e-4 (docs/interpretation.md), so the solution at t = 0 is
        // next to q(0).
        let dq = (sol[0].1 - q0()).amax();
        assert!(dq < 5e-3, "{dq}");
    }

    #[test]
    fn newton_reports_an_unreachable_target() {
        let model = Model::new(Params::default()).unwrap();
        // The end-effector 5 m from the spacecraft centre: the arm is 1.21 m long.
        let p = Vec6::new(5.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let err = solve_kinematics(&model, &p, &q0(), 1.5).unwrap_err();
        assert!(
            matches!(err, Error::NewtonFailed { t, residual, .. } if t == 1.5 && residual > 1.0),
            "{err}"
        );
    }

    #[test]
    fn estimate_a_is_positive_and_a_lower_bound_on_the_trajectory() {
        let model = Model::new(Params::default()).unwrap();
        let tr = PaperTrajectory::default();
        let ts = times(100, 25.0);
        let est = estimate_a(&model, &tr, &q0(), &ts).unwrap();
        assert!(est.a > 0.0 && est.a <= est.a_max, "{est:?}");
        assert_eq!(est.samples, ts.len());
        // Independently: the Rayleigh quotient xᵀ J M⁻¹ Jᵀ x / xᵀx at every solution is at
        // least the estimate, and it is attained (to rounding) by the minimiser.
        for (_, q) in configurations_along(&model, &tr, &q0(), &ts).unwrap() {
            let dy = model.evaluate(&q, &Vec6::zeros());
            let minv = dy.M.try_inverse().unwrap();
            let p = dy.J * minv * dy.J.transpose();
            for k in 0..6 {
                let x = Vec6::from_fn(|i, _| ((i * 7 + k * 3) as f64).sin());
                assert!(x.dot(&(p * x)) / x.norm_squared() >= est.a * (1.0 - 1e-12));
            }
        }
        let at_min = nominal_lambda_min(&model, &Vec6::from_column_slice(&est.q)).unwrap();
        assert_eq!(at_min, est.a);
    }

    /// The paper's `a = 0.1` of (7) cannot hold even with the exact model: rows 4–5 of `J`
    /// are `(x_c, y_c)`, so `λ_min(J M⁻¹ Jᵀ) ≤ (M⁻¹)_{x_c x_c}`, about the inverse mass of
    /// the spacecraft with its arm.
    #[test]
    fn paper_a_exceeds_nominal_lambda_min_on_the_trajectory() {
        let model = Model::new(Params::default()).unwrap();
        let tr = PaperTrajectory::default();
        let ts = times(50, 25.0);
        let est = estimate_a(&model, &tr, &q0(), &ts).unwrap();
        for (_, q) in configurations_along(&model, &tr, &q0(), &ts).unwrap() {
            let m_inv = model.evaluate(&q, &Vec6::zeros()).M.try_inverse().unwrap();
            assert!(
                est.a <= m_inv[(0, 0)] * (1.0 + 1e-12),
                "{est:?} {}",
                m_inv[(0, 0)]
            );
        }
        let total_mass = 58.7 + 2.82 + 2.82 + 4.64;
        assert!(est.a_max < 2.0 / total_mass, "{est:?}");
        assert!(est.a < Gains::paper().a, "{est:?}");
    }

    #[test]
    fn drift_r_is_the_rate_of_s_without_control() {
        // (13) with u = 0: ṡ = R. ṡ from central differences of s(t) = ė − ė(0) + z along
        // the free flow (v = 0), independently of the formula for R.
        use crate::Held;
        let u = Uncertainty::draw(
            0.05,
            U6::name(),
            U11::name(),
            &mut <rand_pcg::Pcg64Mcg as rand::SeedableRng>::seed_from_u64(9),
        );
        let (cl, mut x) = paper_loop(ThrusterMode::Bidirectional, u, [0.4, -0.2]);
        let f = [0.4, -0.2, 0.0];
        for i in 0..12 {
            x[i] += 0.05 * ((i as f64) * 1.3).cos();
        }
        x[13] = 0.02;
        let t = 2.0;
        let zero = Held {
            u: Vec6::zeros(),
            v_cmd: spacemanip_model::Vec11::zeros(),
            valves: None,
        };
        let s_at = |t: f64, x: &State| {
            let ev = cl.evaluate(t, x, &f, Some(&zero)).unwrap();
            ev.e_dot - cl.start().e_dot0 + x.fixed_rows::<6>(12)
        };
        let xd = cl.evaluate(t, &x, &f, Some(&zero)).unwrap().x_dot;
        let h = 1e-5;
        let s_dot = (s_at(t + h, &(x + xd * h)) - s_at(t - h, &(x - xd * h))) / (2.0 * h);
        let sample = HypothesisSample::evaluate(&cl, t, &x, &f).unwrap();
        assert!(
            (s_dot.norm() - sample.r_norm).abs() < 1e-6 * sample.r_norm,
            "{} vs {}",
            s_dot.norm(),
            sample.r_norm
        );
    }

    #[test]
    fn exact_model_has_zero_b_terms_and_post_processing_is_measured() {
        let mk = |thrusters| paper_loop(thrusters, zero(), [0.3, 0.5]);
        let f = [0.3, 0.5, 0.0];
        let (bi, mut x) = mk(ThrusterMode::Bidirectional);
        x[12] = 0.1; // s outside the layer: u ≠ 0
        let s = HypothesisSample::evaluate(&bi, 0.1, &x, &f).unwrap();
        assert!(s.b1_term < 1e-12 && s.b2_term < 1e-12, "{s:?}");
        assert_eq!(s.post_processing_norm, 0.0);
        assert!(s.input_norm > 1.0 && s.s_norm >= 0.05, "{s:?}");
        let nominal = nominal_lambda_min(bi.plant(), &q0()).unwrap();
        assert!((s.lambda_min - nominal).abs() < 1e-12 * nominal);
        // Clip-and-double with the exact B keeps the net wrench (docs/interpretation.md): no extra drift.
        let (cd, _) = mk(ThrusterMode::ClipAndDouble);
        let s = HypothesisSample::evaluate(&cd, 0.1, &x, &f).unwrap();
        assert!(s.post_processing_norm < 1e-9 * s.input_norm, "{s:?}");
    }

    #[test]
    fn checker_records_first_failures() {
        let (cl, x) = paper_loop(ThrusterMode::Bidirectional, zero(), [0.3, 0.5]);
        let f = [0.3, 0.5, 0.0];
        let mut ch = HypothesisChecker::new(&cl).unwrap();
        let ok = HypothesisSample::evaluate(&cl, 0.0, &x, &f).unwrap();
        // (2) fails with F_bound = 0.1 N and ‖F‖ = 0.58 N: J_{e,xy} = [I2 | …] gives
        // ‖d‖ = ‖J_{e,xy}ᵀ F‖ ≥ ‖F‖, while α = 0.1 ‖J_{e,xy}ᵀ‖ ≤ 0.1 ‖J_{e,xy}‖_F < 0.35 N
        // (lever arms < 1.6 m).
        let (tight, _) = cl.clone().with_controller(
            Tsm::new(Gains {
                f_bound: 0.1,
                ..Gains::paper()
            })
            .unwrap(),
            &x,
        );
        let bad = HypothesisSample::evaluate(&tight, 0.5, &x, &f).unwrap();
        assert!(ok.holds_2() && !bad.holds_2(), "{ok:?} {bad:?}");
        ch.add(&ok);
        ch.add(&bad);
        let r = ch.report();
        assert_eq!(r.samples, 2);
        assert_eq!(r.first_failure.eq2, Some(0.5));
        assert!(!r.hypotheses_hold);
        assert!(r.d_over_alpha_max > 1.0);
        // Decimated: samples at the first steps at or after 0, 0.1, 0.2 s.
        let mut dec = HypothesisChecker::new(&cl).unwrap().with_interval(0.1);
        for k in 0..10 {
            let ev = cl.evaluate(k as f64 * 0.03, &x, &f, None).unwrap();
            assert!(dec.observe(&ev).is_continue());
        }
        assert_eq!(dec.report().samples, 3);
        // The tightest margin of (7)–(8), by hand.
        let margin = HypothesisSample {
            lambda_min: 0.5,
            b1_term: 0.1,
            b2_term: 0.15,
            ..ok
        };
        assert!((margin.tight_margin() - 0.25).abs() < 1e-15);
        // An observation the sample cannot be evaluated at stops the checker with its error.
        let mut ev = cl.evaluate(0.2, &x, &f, None).unwrap();
        ev.x[0] = f64::NAN;
        let mut stopped = HypothesisChecker::new(&cl).unwrap();
        assert!(stopped.observe(&ev).is_break());
        assert!(stopped.error().is_some());
        assert!(HypothesisChecker::new(&cl).unwrap().error().is_none());
        // The TSM behind the configurable law has its Theorem 1 too.
        let any = spacemanip_control::AnyController::Tsm(Tsm::new(Gains::paper()).unwrap());
        let (any, _) = cl.clone().with_controller(any, &x);
        let mut checker = HypothesisChecker::new(&any).unwrap();
        assert!(
            checker
                .observe(&cl.evaluate(0.0, &x, &f, None).unwrap())
                .is_continue()
        );
        assert_eq!(checker.report().samples, 1);
        // A baseline controller has no Theorem 1.
        let pd = spacemanip_control::AnyController::TransposePd(
            TransposePd::new(PdGains { kp: 1.0, kd: 1.0 }).unwrap(),
        );
        let (pd, _) = cl.clone().with_controller(pd, &x);
        assert!(matches!(
            HypothesisChecker::new(&pd),
            Err(Error::NotTsm {
                controller: "transpose-pd"
            })
        ));
    }
}
