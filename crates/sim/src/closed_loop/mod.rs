//! The closed loop: a [`Plant`] (1), the disturbance (23)–(24), a [`Controller`] (the TSM law
//! (9), (12), (20) or a baseline) and the actuators' post-processing, as one [`System`]
//! `ẋ = f(t, x)` over `x = (ξ, v, z)`: the configuration (or, on a non-Euclidean
//! configuration space, its chart coordinates `δ` around a base point), the generalised
//! velocity, and the controller's integrated state.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMul, OMatrix, OVector, U1, U3};
use spacemanip_control::{
    Command, ControlInput, Controller, Cusp, Error as ControlError, RANK_TOL, Uncertainty, allocate,
};
use spacemanip_disturbance::{Force, ForceSignal};
use spacemanip_model::{Plant, TaskReference};

use crate::system::System;
use crate::{Error, Trajectory};

mod diagnosis;
mod observation;
mod state;
#[cfg(test)]
mod tests;
mod workspace;

pub use diagnosis::{Cause, Diagnosis, DiagnosisNames, ILL_CONDITIONED_MASS, SINGULAR_RATIO};
pub use observation::{Eval, EvalWithCusp};
pub use state::{LoopState, LoopStorage, StateDim};
pub use workspace::{CuspJacobian, Held, LoopWorkspace};
use workspace::{CuspScratch, LoopBuffers, Pass};

/// The closed loop. Immutable: share one between threads; a run's mutable state is its
/// state vector and its [`LoopWorkspace`].
#[derive(Debug, Clone)]
pub struct ClosedLoop<P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    plant: P,
    controller: C,
    /// What the controller fixed at `t = 0` (the TSM law's `ė(0)`).
    start: C::Start,
    uncertainty: Uncertainty<P::Nv, P::Nu>,
    /// The plant's structured allocation for `uncertainty.db`, if it has one.
    allocator: Option<P::Allocator>,
    trajectory: T,
    force: ForceSignal,
    /// The initial configuration, the chart's first base point.
    q0: OVector<f64, P::Nq>,
}

/// Whether every element is finite: a reduction without early exit, which the compiler
/// evaluates branch-free in vector registers.
fn all_finite<D: Dim>(x: &OVector<f64, D>) -> bool
where
    DefaultAllocator: Allocator<D>,
{
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// `|det A|` and Hadamard's bound `Π_i ‖row_i‖` of a square matrix
/// ([`spacemanip_linalg::determinant_and_bound`]), `m` its scratch.
fn determinant_and_bound<N: Dim>(a: &OMatrix<f64, N, N>, m: &mut OMatrix<f64, N, N>) -> (f64, f64)
where
    DefaultAllocator: Allocator<N, N>,
{
    spacemanip_linalg::determinant_and_bound(a.nrows(), a.as_slice(), m.as_mut_slice())
}

impl<P, C, T> ClosedLoop<P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// Builds the loop and its initial state from `q(0)` (nq) and `v(0)` (nv): the
    /// controller fixes what it needs of the first evaluation (the TSM law: `ė(0)`, so that
    /// `s(0) = 0`, (12)); `z(0) = 0`. The plant's structured allocation, if it has one, is
    /// built for the constant `ΔB`.
    pub fn new(
        plant: P,
        controller: C,
        uncertainty: Uncertainty<P::Nv, P::Nu>,
        trajectory: T,
        force: ForceSignal,
        q0: &OVector<f64, P::Nq>,
        v0: &OVector<f64, P::Nv>,
    ) -> (Self, LoopState<P::Nv>) {
        let mut ws = plant.workspace();
        let reference = trajectory.sample(0.0);
        plant.evaluate(q0, v0, &reference, &mut ws);
        let task = plant.task(&ws);
        let j_hat = uncertainty.jacobian_estimate(task.jacobian);
        let start = controller.start(&ControlInput {
            e: task.e,
            e_dot: task.e_dot,
            pdd_d: task.reference_acceleration.unwrap_or(&reference.p_ddot),
            bias: task.bias,
            v_norm_sq: v0.norm_squared(),
            disturbance_gain: plant.disturbance_gain(&ws),
            j_hat: &j_hat,
            mass: plant.model_mass_matrix(&ws),
            nle: plant.model_nle(&ws),
            bound_rate: None,
        });
        let allocator = plant.structured_allocator(&uncertainty.db, RANK_TOL);
        let nv = plant.nv();
        let mut x0 = LoopState::<P::Nv>::zeros_generic(nv.mul(U3), U1);
        if plant.is_euclidean() {
            x0.generic_view_mut((0, 0), (plant.nq(), U1)).copy_from(q0);
        }
        x0.generic_view_mut((nv.value(), 0), (nv, U1)).copy_from(v0);
        (
            Self {
                plant,
                controller,
                start,
                uncertainty,
                allocator,
                trajectory,
                force,
                q0: q0.clone(),
            },
            x0,
        )
    }

    /// The true plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// What the controller fixed at `t = 0`.
    pub fn start(&self) -> &C::Start {
        &self.start
    }

    /// The model error the controller sees, eq. (27).
    pub fn uncertainty(&self) -> &Uncertainty<P::Nv, P::Nu> {
        &self.uncertainty
    }

    /// The desired trajectory.
    pub fn trajectory(&self) -> &T {
        &self.trajectory
    }

    /// The disturbance force realisation.
    pub fn force(&self) -> &ForceSignal {
        &self.force
    }

    /// The initial configuration.
    pub fn q0(&self) -> &OVector<f64, P::Nq> {
        &self.q0
    }

    /// The same loop with another controller, from the initial state `x0` (its configuration
    /// is the loop's `q(0)`, its velocity `x0`'s; the new controller fixes its start there).
    pub fn with_controller<C2: Controller<P::Nv>>(
        self,
        controller: C2,
        x0: &LoopState<P::Nv>,
    ) -> (ClosedLoop<P, C2, T>, LoopState<P::Nv>)
    where
        P: Clone,
    {
        let v0 = self.velocity(x0);
        let q0 = self.q0.clone();
        ClosedLoop::new(
            self.plant,
            controller,
            self.uncertainty,
            self.trajectory,
            self.force,
            &q0,
            &v0,
        )
    }

    /// A workspace at the start of a run (the chart's base point at `q(0)`).
    pub fn new_workspace(&self) -> LoopWorkspace<P> {
        let (nq, nv, nu) = (self.plant.nq(), self.plant.nv(), self.plant.nu());
        let zero_v = || OVector::<f64, P::Nv>::zeros_generic(nv, U1);
        let zero_u = || OVector::<f64, P::Nu>::zeros_generic(nu, U1);
        LoopWorkspace {
            plant: self.plant.workspace_for(self.controller.reads_model()),
            base: self.q0.clone(),
            cusp: CuspJacobian::zeros_generic(nv),
            has_cusp: false,
            buf: LoopBuffers {
                xi: zero_v(),
                v: zero_v(),
                z: zero_v(),
                q: OVector::zeros_generic(nq, U1),
                j_hat: OMatrix::zeros_generic(nv, nv),
                lu_work: OMatrix::zeros_generic(nv, nv),
                command: Command::zeros_generic(nv),
                law_cusp: Cusp::zeros_generic(nv),
                v_y: zero_u(),
                v_cmd: zero_u(),
                v_applied: zero_u(),
                du: zero_u(),
                du_slope: zero_u(),
                disturbance: zero_v(),
                force: zero_v(),
                v_dot: zero_v(),
                chart_rate: zero_v(),
            },
        }
    }

    /// The velocity block `v` of a state.
    fn velocity(&self, x: &LoopState<P::Nv>) -> OVector<f64, P::Nv> {
        let nv = self.plant.nv();
        x.generic_view((nv.value(), 0), (nv, U1)).into_owned()
    }

    /// The configuration of a state: `ξ` itself on a Euclidean plant, else `q_b ⊕ δ`.
    #[inline]
    pub fn configuration(
        &self,
        ws: &LoopWorkspace<P>,
        x: &LoopState<P::Nv>,
    ) -> OVector<f64, P::Nq> {
        let nq = self.plant.nq();
        if self.plant.is_euclidean() {
            x.generic_view((0, 0), (nq, U1)).into_owned()
        } else {
            let nv = self.plant.nv();
            self.plant
                .retract(&ws.base, &x.generic_view((0, 0), (nv, U1)).into_owned())
        }
    }

    fn state_vec(x: &LoopState<P::Nv>) -> Vec<f64> {
        x.iter().copied().collect()
    }

    /// `v = B̂⁺ y` (9) into `out`: the plant's structured allocation, or the general one of
    /// `B̂ = B + ΔB` (which forms and factorises `B̂B̂ᵀ` in temporaries).
    #[inline(always)]
    fn allocate_into(
        &self,
        ws: &P::Workspace,
        y: &OVector<f64, P::Nv>,
        out: &mut OVector<f64, P::Nu>,
    ) -> Result<(), ControlError> {
        match &self.allocator {
            Some(a) => {
                self.plant
                    .allocate_into(a, ws, y, out)
                    .map_err(|d| ControlError::RankDeficient {
                        ratio: d.ratio,
                        tol: RANK_TOL,
                    })
            }
            None => {
                *out = allocate(
                    &self
                        .uncertainty
                        .control_matrix_estimate(&self.plant.actuation_matrix(ws)),
                    y,
                )?;
                Ok(())
            }
        }
    }

    /// The law's input at the plant's last evaluation (in `pw`) with `Ĵ` in `j_hat`.
    #[inline(always)]
    fn control_input<'a>(
        &self,
        pw: &'a P::Workspace,
        j_hat: &'a OMatrix<f64, P::Nv, P::Nv>,
        v: &OVector<f64, P::Nv>,
        reference: &'a TaskReference<P::Nv>,
        bound_rate: Option<&'a OVector<f64, P::Nv>>,
    ) -> ControlInput<'a, P::Nv> {
        let plant = &self.plant;
        let task = plant.task(pw);
        ControlInput {
            e: task.e,
            e_dot: task.e_dot,
            pdd_d: task.reference_acceleration.unwrap_or(&reference.p_ddot),
            bias: task.bias,
            v_norm_sq: v.norm_squared(),
            disturbance_gain: plant.disturbance_gain(pw),
            j_hat,
            mass: plant.model_mass_matrix(pw),
            nle: plant.model_nle(pw),
            bound_rate,
        }
    }

    /// The shared part of every evaluation: plant, law, allocation, actuators and `ẋ` into
    /// `x_dot`, the intermediates left in the workspace's buffers for an observation; an
    /// observing `pass` adds the health checks.
    #[inline(always)]
    fn core(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        pass: Pass<'_, P::Nv>,
        x_dot: &mut LoopState<P::Nv>,
    ) -> Result<(), Error> {
        let diagnostics = pass.observes();
        if diagnostics && !all_finite(x) {
            return Err(Error::NonFinite {
                what: "state",
                t,
                state: Self::state_vec(x),
            });
        }
        let plant = &self.plant;
        let (nq, nv) = (plant.nq(), plant.nv());
        let n = nv.value();
        let LoopWorkspace {
            plant: pw,
            base,
            buf,
            ..
        } = ws;
        buf.xi.copy_from(&x.generic_view((0, 0), (nv, U1)));
        buf.v.copy_from(&x.generic_view((n, 0), (nv, U1)));
        buf.z.copy_from(&x.generic_view((2 * n, 0), (nv, U1)));
        if plant.is_euclidean() {
            buf.q.copy_from(&x.generic_view((0, 0), (nq, U1)));
        } else {
            plant.retract_into(base, &buf.xi, &mut buf.q);
        }
        plant.evaluate(&buf.q, &buf.v, reference, pw);
        let pw = &*pw;
        self.uncertainty
            .jacobian_estimate_into(plant.task(pw).jacobian, &mut buf.j_hat);
        if diagnostics {
            Self::check_jacobian(t, x, &buf.j_hat, &mut buf.lu_work)?;
        }
        let fail = |source| Error::Control {
            t,
            source,
            state: Self::state_vec(x),
        };
        let bound_rate = match pass {
            Pass::FixedBoundRate(z_dot) => Some(z_dot),
            _ => None,
        };
        let input = self.control_input(pw, &buf.j_hat, &buf.v, reference, bound_rate);
        self.controller
            .control_into(&self.start, &buf.z, &input, &mut buf.command)
            .map_err(|e| match e {
                ControlError::SingularJacobian { det } => Error::JacobianSingular {
                    t,
                    det,
                    state: Self::state_vec(x),
                },
                other => fail(other),
            })?;
        // (9): v = B̂⁺ y, linear: the TSM law's y = Ĵᵀ s is allocated while its gain κ is
        // still being computed, and scaled after.
        self.allocate_into(pw, &buf.command.y, &mut buf.v_y)
            .map_err(fail)?;
        match held {
            Some(h) => buf.v_cmd.copy_from(&h.v_cmd),
            None => {
                let scale = buf.command.scale;
                buf.v_cmd.zip_apply(&buf.v_y, |c, y| *c = y * scale);
            }
        }
        match held.and_then(|h| h.valves.as_ref()) {
            Some(valves) => valves.applied_into(t, &mut buf.v_applied),
            None => plant.apply_actuators_into(&buf.v_cmd, &mut buf.v_applied),
        }
        plant.disturbance_into(pw, force, &mut buf.disturbance);
        plant.actuate_into(pw, &buf.v_applied, &mut buf.force);
        buf.force
            .zip_zip_apply(&buf.disturbance, plant.nle(pw), |f, d, c| *f = *f + d - c);
        if !plant.solve_mass_into(pw, &buf.force, &mut buf.v_dot) {
            return Err(Error::MassMatrixNotPositiveDefinite {
                t,
                state: Self::state_vec(x),
            });
        }
        if plant.is_euclidean() {
            x_dot.generic_view_mut((0, 0), (nv, U1)).copy_from(&buf.v);
        } else {
            plant.chart_rate_into(&buf.xi, &buf.v, &mut buf.chart_rate);
            x_dot
                .generic_view_mut((0, 0), (nv, U1))
                .copy_from(&buf.chart_rate);
        }
        x_dot
            .generic_view_mut((n, 0), (nv, U1))
            .copy_from(&buf.v_dot);
        x_dot
            .generic_view_mut((2 * n, 0), (nv, U1))
            .copy_from(&buf.command.z_dot);
        if !all_finite(x_dot) {
            return Err(Error::NonFinite {
                what: "state derivative",
                t,
                state: Self::state_vec(x),
            });
        }
        Ok(())
    }

    /// An observation at `(t, x)`: [`ClosedLoop::core`] with the health checks, then the
    /// diagnostics only an observer needs written into `obs` (in place: an observation is
    /// large) and, on request, the cusp Jacobian into the workspace.
    fn observe_into(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        with_cusp: bool,
        obs: &mut Eval<P>,
    ) -> Result<(), Error> {
        let pass = if with_cusp {
            Pass::ObserveWithCusp
        } else {
            Pass::Observe
        };
        self.core(ws, t, reference, x, force, held, pass, &mut obs.x_dot)?;
        let plant = &self.plant;
        let LoopWorkspace {
            plant: pw,
            cusp,
            has_cusp,
            buf,
            ..
        } = ws;
        let task = plant.task(pw);
        *has_cusp = false;
        if with_cusp {
            let input = self.control_input(pw, &buf.j_hat, &buf.v, reference, None);
            if self.controller.cusp_into(
                &input,
                &buf.command.s,
                &buf.command.z_dot,
                &mut buf.law_cusp,
            ) {
                *has_cusp = self.cusp_into(
                    pw,
                    reference,
                    task.jacobian,
                    &buf.law_cusp,
                    &buf.v_cmd,
                    held.is_some(),
                    cusp,
                    (&mut buf.du, &mut buf.du_slope, &mut buf.force),
                );
            }
        }
        buf.du
            .zip_zip_apply(&buf.v_applied, &buf.v_cmd, |d, a, c| *d = a - c);
        plant.actuate_into(pw, &buf.du, &mut buf.force);
        obs.wrench_mismatch = buf.force.norm();
        obs.t = t;
        obs.x.copy_from(x);
        obs.e.copy_from(task.e);
        obs.e_dot.copy_from(task.e_dot);
        obs.s.copy_from(&buf.command.s);
        obs.w_bound = buf.command.w_bound;
        obs.u.copy_from(held.map_or(&buf.command.u, |h| &h.u));
        obs.v_cmd.copy_from(&buf.v_cmd);
        obs.v_applied.copy_from(&buf.v_applied);
        obs.force = *force;
        obs.q.copy_from(&buf.q);
        obs.z_rate.copy_from(&buf.command.z_dot);
        Ok(())
    }

    /// The rows of `ż` of the cusp Jacobian `c` into `jac` and `f_t` (the block `∂ż/∂z`
    /// zeroed); returns `nv`.
    fn cusp_rows(
        &self,
        c: &CuspJacobian<P::Nv>,
        jac: &mut OMatrix<f64, StateDim<P::Nv>, StateDim<P::Nv>>,
        f_t: &mut LoopState<P::Nv>,
    ) -> usize {
        let nv = self.plant.nv();
        let n = nv.value();
        jac.generic_view_mut((2 * n, 0), (nv, nv)).copy_from(&c.z_q);
        jac.generic_view_mut((2 * n, n), (nv, nv))
            .copy_from(&c.z_qd);
        jac.generic_view_mut((2 * n, 2 * n), (nv, nv)).fill(0.0);
        f_t.generic_view_mut((2 * n, 0), (nv, U1)).copy_from(&c.z_t);
        n
    }

    /// The analytic non-smooth Jacobian from the law's cusps at one pass:
    ///
    /// - the rows of `ż`: `∂ż/∂ξ ≈ D1 J`, `∂ż/∂v = D2 J`, `∂ż/∂t = −D1 ṗ_d − D2 p̈_d`, with
    ///   `D1 = diag(∂ż_i/∂e_i)`, `D2 = diag(∂ż_i/∂ė_i)` (the smooth term `D2 ∂(J v)/∂ξ`, zero at
    ///   rest and `O(‖v‖)`, is left out);
    /// - the rows of `v̇`, through the law's scalar `φ` (the TSM's `W ∋ ‖ż − p̈_d‖`): the
    ///   rank-one term `(∂v̇/∂φ)(∂φ/∂x)` with `∂φ/∂x = nᵀ ∂ż/∂x`, `n = ∂φ/∂ż`, and
    ///   `∂v̇/∂φ = M⁻¹ B P B̂⁺ ∂y/∂φ` (`P`: the slope of the actuators' post-processing at
    ///   `v_cmd`). Absent when the law's output is held.
    ///
    /// The rest of the Jacobian is smooth: a finite difference of the pass with `φ`'s `ż`
    /// frozen plus the second term is the whole.
    ///
    /// Written into `out`, with the input- and velocity-sized temporaries of `scratch`;
    /// `false` where the bound term cannot be formed (`B̂` rank deficient or `M` not
    /// positive definite).
    #[allow(clippy::too_many_arguments)]
    fn cusp_into(
        &self,
        ws: &P::Workspace,
        reference: &TaskReference<P::Nv>,
        jacobian: &OMatrix<f64, P::Nv, P::Nv>,
        c: &Cusp<P::Nv>,
        v_cmd: &OVector<f64, P::Nu>,
        held: bool,
        out: &mut CuspJacobian<P::Nv>,
        scratch: CuspScratch<'_, P>,
    ) -> bool {
        let n = jacobian.nrows();
        // diag(d) J: scale the rows.
        for k in 0..n {
            for r in 0..n {
                out.z_q[(r, k)] = c.z_e[r] * jacobian[(r, k)];
                out.z_qd[(r, k)] = c.z_e_dot[r] * jacobian[(r, k)];
            }
        }
        // ∂ż/∂t = D1 ∂e/∂t + D2 ∂ė/∂t at fixed (q, v): −D1 ṗ_d − D2 p̈_d for position-like
        // coordinates.
        match self.plant.task(ws).time_rates {
            None => {
                for i in 0..n {
                    out.z_t[i] =
                        -(c.z_e[i] * reference.p_dot[i]) - c.z_e_dot[i] * reference.p_ddot[i];
                }
            }
            Some((e_t, e_dot_t)) => {
                for i in 0..n {
                    out.z_t[i] = c.z_e[i] * e_t[i] + c.z_e_dot[i] * e_dot_t[i];
                }
            }
        }
        out.qdd_w.fill(0.0);
        out.w_q.fill(0.0);
        out.w_qd.fill(0.0);
        out.w_t = 0.0;
        if !c.through_rate || held {
            return true;
        }
        let (dv, dv_slope, force) = scratch;
        if self.allocate_into(ws, &c.dy_dphi, dv).is_err() {
            return false;
        }
        self.plant.actuator_slope_into(v_cmd, dv, dv_slope);
        self.plant.actuate_into(ws, dv_slope, force);
        if !self.plant.solve_mass_into(ws, force, &mut out.qdd_w) {
            return false;
        }
        let n_vec = &c.dphi_dz;
        out.z_q.tr_mul_to(n_vec, &mut out.w_q);
        out.z_qd.tr_mul_to(n_vec, &mut out.w_qd);
        out.w_t = n_vec.dot(&out.z_t);
        true
    }

    /// [`Error::JacobianSingular`] unless `|det Ĵ|` exceeds `1e-12` times the product of
    /// its row norms (Hadamard's bound: scale-aware). Hypothesis (7) needs `Ĵ` invertible.
    fn check_jacobian(
        t: f64,
        x: &LoopState<P::Nv>,
        j_hat: &OMatrix<f64, P::Nv, P::Nv>,
        work: &mut OMatrix<f64, P::Nv, P::Nv>,
    ) -> Result<(), Error> {
        let (det, hadamard) = determinant_and_bound(j_hat, work);
        if !(det.abs() > 1e-12 * hadamard) {
            return Err(Error::JacobianSingular {
                t,
                det: det.abs(),
                state: Self::state_vec(x),
            });
        }
        Ok(())
    }

    /// Evaluates the loop at `(t, x)` with the disturbance force `force` `[N]` (a fresh
    /// workspace, the chart at `q(0)`): the full [`Eval`], health checked. `held` replaces the
    /// law's `u`, `v` by a zero-order-held value (`ż` stays continuous).
    ///
    /// # Errors
    /// [`Error::NonFinite`] (state or derivative), [`Error::JacobianSingular`],
    /// [`Error::MassMatrixNotPositiveDefinite`] or [`Error::Control`].
    pub fn evaluate(
        &self,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
    ) -> Result<Eval<P>, Error> {
        self.observe_fresh(t, x, force, held, false)
            .map(|(obs, _)| obs)
    }

    /// [`ClosedLoop::evaluate`] and the analytic non-smooth Jacobian at the same state
    /// ([`CuspJacobian`]; `None` for a smooth law).
    ///
    /// # Errors
    /// As [`ClosedLoop::evaluate`].
    pub fn evaluate_with_cusp(
        &self,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
    ) -> Result<EvalWithCusp<P>, Error> {
        self.observe_fresh(t, x, force, held, true)
    }

    /// An observation in a fresh workspace.
    fn observe_fresh(
        &self,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        with_cusp: bool,
    ) -> Result<EvalWithCusp<P>, Error> {
        let mut ws = self.new_workspace();
        let mut obs = self.observation();
        let reference = self.reference(t);
        self.observe(&mut ws, t, &reference, x, force, held, with_cusp, &mut obs)?;
        let cusp = ws.has_cusp.then_some(ws.cusp);
        Ok((obs, cusp))
    }

    /// `ẋ = f(t, x)` as [`ClosedLoop::evaluate`] computes it, without the diagnostics.
    ///
    /// # Errors
    /// As [`ClosedLoop::evaluate`] (but for the health checks).
    pub fn rhs_at(
        &self,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
    ) -> Result<LoopState<P::Nv>, Error> {
        let mut ws = self.new_workspace();
        let mut out = x.clone();
        self.rhs(&mut ws, t, &self.reference(t), x, force, held, &mut out)?;
        Ok(out)
    }

    /// [`ClosedLoop::rhs_at`] with the law's non-smooth dependence on `ż` frozen at `z_dot`
    /// (for the TSM law: the `ż` inside the bound `W`).
    ///
    /// # Errors
    /// As [`ClosedLoop::rhs_at`].
    pub fn rhs_frozen_at(
        &self,
        t: f64,
        x: &LoopState<P::Nv>,
        force: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        z_dot: &OVector<f64, P::Nv>,
    ) -> Result<LoopState<P::Nv>, Error> {
        let mut ws = self.new_workspace();
        let mut out = x.clone();
        self.core(
            &mut ws,
            t,
            &self.reference(t),
            x,
            force,
            held,
            Pass::FixedBoundRate(z_dot),
            &mut out,
        )?;
        Ok(out)
    }
}

impl ClosedLoop<spacemanip_model::Model, spacemanip_control::Tsm, crate::PaperTrajectory> {
    /// [`ClosedLoop::paper`] with the paper's draws, for examples and benchmarks that need
    /// one fixed realisation: `ΔJ`, `ΔB` at σ = 0.1 (27) from PCG-64 seeded with
    /// `uncertainty_seed`, the Brownian force (24) around `(0.3, 0.5)` N on a 1 ms grid
    /// (`paper` increments) over `t_end` `[s]` from PCG-64 seeded with `force_seed`.
    pub fn paper_seeded(
        uncertainty_seed: u64,
        force_seed: u64,
        t_end: f64,
    ) -> (Self, LoopState<nalgebra::U6>) {
        use nalgebra::DimName;
        use rand::SeedableRng;
        let uncertainty = Uncertainty::draw(
            0.1,
            nalgebra::U6::name(),
            nalgebra::U11::name(),
            &mut rand_pcg::Pcg64Mcg::seed_from_u64(uncertainty_seed),
        );
        let force = spacemanip_disturbance::ForceProcess::brownian(
            &[0.3, 0.5],
            spacemanip_disturbance::Increment::Paper,
            1e-3,
        )
        .expect("the paper's force process is valid")
        .realise(t_end, &mut rand_pcg::Pcg64Mcg::seed_from_u64(force_seed));
        Self::paper(uncertainty, force)
    }

    /// The paper's Section 4 loop with the given model error and force: the default
    /// [`Params`](spacemanip_model::Params) (clip-and-double thrusters), the TSM law with
    /// [`Gains::paper`](spacemanip_control::Gains::paper) (20) (`F_bound = 1` N), the
    /// trajectory (26), `q(0) = (0, 0, 0, −0.458, 2.19, −0.161)`, `q̇(0) = 0`. The caller
    /// draws `uncertainty` and `force` (no RNG here).
    pub fn paper(
        uncertainty: Uncertainty<nalgebra::U6, nalgebra::U11>,
        force: ForceSignal,
    ) -> (Self, LoopState<nalgebra::U6>) {
        let q0 = spacemanip_model::Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]);
        Self::new(
            spacemanip_model::Model::new(spacemanip_model::Params::default())
                .expect("the paper's parameters are valid"),
            spacemanip_control::Tsm::new(spacemanip_control::Gains::paper())
                .expect("the paper's gains are valid"),
            uncertainty,
            crate::PaperTrajectory::default(),
            force,
            &q0,
            &spacemanip_model::Vec6::zeros(),
        )
    }
}

impl<P, C, T> System for ClosedLoop<P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    type Nx = StateDim<P::Nv>;
    type Workspace = LoopWorkspace<P>;
    type Reference = TaskReference<P::Nv>;
    type Held = Held<P::Nv, P::Nu>;
    type Observation = Eval<P>;
    // ξ̇ = v on a Euclidean plant; on a chart ξ̇ = dexp⁻¹_δ(v) = v at δ = 0, where every step
    // starts ([`System::recenter`]), which the W-method's approximation allows.
    type Solver = crate::KinematicLu<P::Nv>;

    fn nx(&self) -> StateDim<P::Nv> {
        self.plant.nv().mul(U3)
    }

    fn workspace(&self) -> LoopWorkspace<P> {
        self.new_workspace()
    }

    fn observation(&self) -> Eval<P> {
        let (nq, nv, nu) = (self.plant.nq(), self.plant.nv(), self.plant.nu());
        let zero_v = OVector::<f64, P::Nv>::zeros_generic(nv, U1);
        let zero_u = OVector::<f64, P::Nu>::zeros_generic(nu, U1);
        let zero_x = LoopState::<P::Nv>::zeros_generic(nv.mul(U3), U1);
        Eval {
            t: 0.0,
            q: OVector::zeros_generic(nq, U1),
            x: zero_x.clone(),
            x_dot: zero_x,
            e: zero_v.clone(),
            e_dot: zero_v.clone(),
            s: zero_v.clone(),
            w_bound: 0.0,
            u: zero_v.clone(),
            v_cmd: zero_u.clone(),
            v_applied: zero_u,
            force: [0.0; 3],
            wrench_mismatch: 0.0,
            z_rate: OVector::zeros_generic(nv, U1),
        }
    }

    #[inline]
    fn reference(&self, t: f64) -> TaskReference<P::Nv> {
        self.trajectory.sample(t)
    }

    #[inline]
    fn reference_into(&self, t: f64, out: &mut TaskReference<P::Nv>) {
        self.trajectory.sample_into(t, out);
    }

    #[inline]
    fn input_at(&self, t: f64) -> Force {
        self.force.at(t)
    }

    #[inline]
    fn input_on(&self, t0: f64, t1: f64) -> Option<Force> {
        self.force.on_interval(t0, t1)
    }

    #[inline]
    fn next_breakpoint(&self, t: f64) -> Option<f64> {
        self.force.next_breakpoint(t)
    }

    #[inline]
    fn rhs(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        input: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        out: &mut LoopState<P::Nv>,
    ) -> Result<(), Error> {
        self.core(ws, t, reference, x, input, held, Pass::Rhs, out)
    }

    fn rhs_smooth(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        input: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        at: &Eval<P>,
        out: &mut LoopState<P::Nv>,
    ) -> Result<(), Error> {
        self.core(
            ws,
            t,
            reference,
            x,
            input,
            held,
            Pass::FixedBoundRate(&at.z_rate),
            out,
        )
    }

    fn observe(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        input: &Force,
        held: Option<&Held<P::Nv, P::Nu>>,
        with_jacobian: bool,
        obs: &mut Eval<P>,
    ) -> Result<(), Error> {
        self.observe_into(ws, t, reference, x, input, held, with_jacobian, obs)
    }

    fn hold(&self, obs: &Eval<P>) -> Held<P::Nv, P::Nu> {
        Held {
            u: obs.u.clone(),
            v_cmd: obs.v_cmd.clone(),
            valves: None,
        }
    }

    fn hold_into(&self, obs: &Eval<P>, out: &mut Held<P::Nv, P::Nu>) {
        out.u.copy_from(&obs.u);
        out.v_cmd.copy_from(&obs.v_cmd);
    }

    /// Installs the cusps (`ClosedLoop::cusp_into`): the rows of `ż` replaced, the
    /// rank-one bound term added to the rows of `v̇`.
    fn analytic_jacobian(
        &self,
        ws: &LoopWorkspace<P>,
        _obs: &Eval<P>,
        jac: &mut OMatrix<f64, StateDim<P::Nv>, StateDim<P::Nv>>,
        f_t: &mut LoopState<P::Nv>,
    ) {
        let Some(c) = ws.cusp() else {
            return;
        };
        let n = self.cusp_rows(c, jac, f_t);
        for r in 0..n {
            for k in 0..n {
                jac[(n + r, k)] += c.qdd_w[r] * c.w_q[k];
                jac[(n + r, n + k)] += c.qdd_w[r] * c.w_qd[k];
            }
            f_t[n + r] += c.qdd_w[r] * c.w_t;
        }
    }

    fn reported_state(&self, ws: &LoopWorkspace<P>, x: &[f64]) -> Vec<f64> {
        self.reported_state_of(ws, x)
    }

    fn diagnose(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        x: &LoopState<P::Nv>,
    ) -> Option<Diagnosis> {
        self.diagnosis_at(ws, t, x)
    }

    /// The rows of `ż` of the cusps, without the rank-one bound term.
    fn analytic_jacobian_without_rank_one(
        &self,
        ws: &LoopWorkspace<P>,
        _obs: &Eval<P>,
        jac: &mut OMatrix<f64, StateDim<P::Nv>, StateDim<P::Nv>>,
        f_t: &mut LoopState<P::Nv>,
    ) {
        if let Some(c) = ws.cusp() {
            self.cusp_rows(c, jac, f_t);
        }
    }

    /// The bound term `v̇_W (w_ξ, w_v, 0)ᵀ`: `u = (0, v̇_W, 0)`, `v = (w_ξ, w_v, 0)`, `v_t = w_t`
    /// ([`CuspJacobian`]); none where the law's output does not pass through its bound
    /// (`v̇_W = 0`: held, or a law without one).
    fn analytic_rank_one(
        &self,
        ws: &LoopWorkspace<P>,
        _obs: &Eval<P>,
        u: &mut LoopState<P::Nv>,
        v: &mut LoopState<P::Nv>,
    ) -> Option<f64> {
        let c = ws.cusp()?;
        if c.qdd_w.iter().all(|&a| a == 0.0) {
            return None;
        }
        let nv = self.plant.nv();
        let n = nv.value();
        u.fill(0.0);
        u.generic_view_mut((n, 0), (nv, U1)).copy_from(&c.qdd_w);
        v.generic_view_mut((0, 0), (nv, U1)).copy_from(&c.w_q);
        v.generic_view_mut((n, 0), (nv, U1)).copy_from(&c.w_qd);
        v.generic_view_mut((2 * n, 0), (nv, U1)).fill(0.0);
        Some(c.w_t)
    }

    fn recenter(&self, ws: &mut LoopWorkspace<P>, x: &mut LoopState<P::Nv>) {
        if self.plant.is_euclidean() {
            return;
        }
        let nv = self.plant.nv();
        let buf = &mut ws.buf;
        buf.xi.copy_from(&x.generic_view((0, 0), (nv, U1)));
        // The new base point into the configuration buffer, then swapped in.
        self.plant.retract_into(&ws.base, &buf.xi, &mut buf.q);
        std::mem::swap(&mut ws.base, &mut buf.q);
        x.generic_view_mut((0, 0), (nv, U1)).fill(0.0);
    }
}
