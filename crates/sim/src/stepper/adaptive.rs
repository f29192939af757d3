//! The adaptive ROS34PW2 stepper with error control, landing on the driver's bounds.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, OMatrix, OVector};

use super::control::{StepControl, error_norm, stage_rate};
use super::linear::IterationMatrix;
use super::ros34pw2::Ros34pw2;
use super::{FdBuffers, Step, Stepper, fd_jacobian};
use crate::integrator::{Integrator, check_error_control, invalid};
use crate::system::{Observed, System};
use crate::{Error, IntegratorConfig, InvalidConfig, Options, Stats};

/// A finite-difference linearisation `(∂f/∂x, ∂f/∂t)` of the right-hand side.
type TimeJacobian<Nx> = (OMatrix<f64, Nx, Nx>, OVector<f64, Nx>);

/// When the adaptive method refreshes its finite-difference Jacobian after a rejected step,
/// besides every `jacobian_reuse` accepted steps. A W-method keeps its order with any `W`, so
/// a rejection says the step was too long, not that `W` is stale: most follow a jump of the
/// piecewise-constant force, which excites the fast closed-loop modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum RefreshOnReject {
    /// After every rejection (unless the Jacobian is already the step's own).
    Every,
    /// After the second rejection in a row of the same step (unless the Jacobian is
    /// already the step's own). The default.
    #[default]
    Repeated,
    /// Never: only every `jacobian_reuse` accepted steps.
    Never,
}

/// How the analytic, non-smooth Jacobian pieces of the law ([`System::analytic_jacobian`]:
/// for the TSM law the rows of `ż` and the rank-one bound term of the rows of `v̇`) enter
/// the iteration matrix `σI − W`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum CuspUpdate {
    /// All pieces of every step's own state installed at that step: a factorisation per
    /// attempt.
    EveryStep,
    /// All pieces installed with each finite-difference Jacobian and held with it, as the
    /// W-method allows: factorisations are reused across steps of the same size.
    Held,
    /// The rows installed with each finite-difference Jacobian and held; the rank-one term
    /// ([`System::analytic_rank_one`]) of every step's own state, applied by
    /// Sherman–Morrison–Woodbury on the held factorisations ([`Ros34pw2::set_rank_one`]).
    /// The default.
    #[default]
    RankOne,
}

/// The Jacobian policy of the adaptive method. By default [`RefreshOnReject::Repeated`] and
/// [`CuspUpdate::RankOne`]; `configs/paper.toml` keeps [`JacobianPolicy::EVERY_STEP`], with
/// which its results were first published here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JacobianPolicy {
    /// Refreshes after rejections.
    pub refresh_on_reject: RefreshOnReject,
    /// The analytic pieces.
    pub cusp_update: CuspUpdate,
}

impl JacobianPolicy {
    /// The policy before issue 24's integrator work: a refresh after every rejection, the
    /// analytic pieces installed at every step.
    pub const EVERY_STEP: Self = Self {
        refresh_on_reject: RefreshOnReject::Every,
        cusp_update: CuspUpdate::EveryStep,
    };
}

/// The Rosenbrock method's settings ([`crate::Method::Rosenbrock`], `integrator.method =
/// "rosenbrock"`), the adaptive ROS34PW2 with error control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rosenbrock {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (same units as the state).
    pub atol: f64,
    /// Largest step `[s]`.
    pub h_max: f64,
    /// Zero-order-hold period of the controller `[s]`, if any.
    pub control_dt: Option<f64>,
    /// Recompute the Jacobian after this many accepted steps (and after rejections as
    /// [`Options::jacobian`] says).
    pub jacobian_reuse: u32,
}

impl Integrator for Rosenbrock {
    const NAME: &'static str = "ros34pw2";

    fn from_config(c: &IntegratorConfig) -> Self {
        Self {
            rtol: c.rtol,
            atol: c.atol,
            h_max: c.h_max,
            control_dt: c.control_dt,
            jacobian_reuse: c.jacobian_reuse,
        }
    }

    fn write_config(&self, c: &mut IntegratorConfig) {
        c.rtol = self.rtol;
        c.atol = self.atol;
        c.h_max = self.h_max;
        c.control_dt = self.control_dt;
        c.jacobian_reuse = self.jacobian_reuse;
    }

    fn validate(&self, _t_end: f64) -> Result<(), InvalidConfig> {
        check_error_control(self.rtol, self.atol, self.h_max)?;
        if self.jacobian_reuse == 0 {
            return Err(invalid("jacobian_reuse", 0, "an integer >= 1".into()));
        }
        Ok(())
    }

    fn control_dt(&self) -> Option<f64> {
        self.control_dt
    }

    fn longest_step(&self) -> f64 {
        self.h_max
    }

    fn label(&self) -> String {
        format!("rosenbrock rtol={:e} atol={:e}", self.rtol, self.atol)
    }

    /// Six tolerance pairs, among them the library default `1e-4`/`1e-8` and
    /// `configs/paper.toml`'s `1e-5`/`1e-9`.
    fn sweep(base: &IntegratorConfig, _dt_stable: f64) -> Vec<Self> {
        [
            (1e-4, 1e-8),
            (3e-5, 3e-9),
            (1e-5, 1e-9),
            (3e-6, 3e-10),
            (1e-6, 1e-10),
            (1e-7, 1e-11),
        ]
        .into_iter()
        .map(|(rtol, atol)| Self {
            rtol,
            atol,
            ..Self::from_config(base)
        })
        .collect()
    }

    fn stepper<S: System>(&self, sys: &S, options: &Options) -> impl Stepper<S>
    where
        DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
    {
        Adaptive::<S, S::Solver>::new(
            sys,
            self.rtol,
            self.atol,
            self.h_max,
            self.jacobian_reuse,
            options.t_end,
        )
        .with_policy(options.jacobian)
    }
}

/// ROS34PW2 with a PI step-size control (Gustafsson) on its filtered embedded error
/// estimate. Each step ends exactly on the driver's bound (the next stop time, input
/// breakpoint or control tick) if it reaches it, splitting the way there into `n` equal
/// steps rather than steps and a sliver, so that the piecewise-constant inputs never jump
/// inside a step. Its `W` is the smooth part of the Jacobian by finite differences
/// ([`System::rhs_smooth`]), reused for `jacobian_reuse` accepted steps (and refreshed after
/// rejections as [`RefreshOnReject`] says), plus the analytic non-smooth part
/// ([`System::analytic_jacobian`]) as [`CuspUpdate`] says; `L` solves the iteration matrix.
pub struct Adaptive<S: System, L>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    rtol: f64,
    atol: f64,
    jacobian_reuse: u32,
    /// The step size and its PI control.
    control: StepControl,
    since_jac: u32,
    /// The finite-difference part `(∂f/∂x, ∂f/∂t)`.
    fd: TimeJacobian<S::Nx>,
    stepper: Ros34pw2<S::Nx, L>,
    /// The buffers of the finite differences.
    fd_buffers: FdBuffers<S>,
    /// The time sample of a stage.
    stage_reference: S::Reference,
    policy: JacobianPolicy,
}

impl<S: System, L: IterationMatrix<S::Nx>> Adaptive<S, L>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The stepper for `sys` with relative and absolute tolerances, the largest step
    /// `h_max` `[s]`, the Jacobian's reuse period (accepted steps, at least 1) and the final
    /// time `t_end` `[s]` (for the step-size underflow test).
    pub fn new(sys: &S, rtol: f64, atol: f64, h_max: f64, jacobian_reuse: u32, t_end: f64) -> Self {
        let n = sys.nx();
        let jac = OMatrix::<f64, S::Nx, S::Nx>::zeros_generic(n, n);
        let f_t = OVector::<f64, S::Nx>::zeros_generic(n, nalgebra::U1);
        Self {
            rtol,
            atol,
            jacobian_reuse: jacobian_reuse.max(1),
            // An order-2 error estimate.
            control: StepControl::new(h_max, t_end, 3.0),
            since_jac: u32::MAX,
            fd: (jac.clone(), f_t.clone()),
            stepper: Ros34pw2::with_solver(jac, f_t),
            fd_buffers: FdBuffers::new(sys),
            stage_reference: sys.reference(0.0),
            policy: JacobianPolicy::default(),
        }
    }

    /// The same stepper with the Jacobian policy `policy` (by default
    /// [`JacobianPolicy::default`]).
    pub fn with_policy(mut self, policy: JacobianPolicy) -> Self {
        self.policy = policy;
        self
    }

    /// The smooth part of the Jacobian `∂f/∂x` and of the time derivative `∂f/∂t` (input
    /// held) by forward differences of [`System::rhs_smooth`] at `obs`.
    fn fd_jacobian_t(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        stats: &mut Stats,
    ) -> Result<(), Error> {
        let (jac, f_t) = &mut self.fd;
        let buf = &mut self.fd_buffers;
        fd_jacobian(sys, ws, obs, held, true, stats, buf, jac)?;
        let (t, x, f0) = (obs.time(), obs.state(), obs.rate());
        let dt = 1e-7 * t.abs().max(1.0);
        sys.reference_into(t + dt, &mut buf.reference);
        sys.rhs_smooth(
            ws,
            t + dt,
            &buf.reference,
            x,
            &obs.input(),
            held,
            obs,
            &mut buf.fp,
        )?;
        f_t.zip_zip_apply(&buf.fp, f0, |d, fp, f0| *d = (fp - f0) / dt);
        stats.rhs_evaluations += 1;
        Ok(())
    }

    /// Hands the stepper `W = W_fd + W_analytic` (dropping its factorisations): every
    /// analytic piece, or under [`CuspUpdate::RankOne`] all but the rank-one term, which
    /// [`Adaptive::update`] adds.
    fn install(&mut self, sys: &S, ws: &S::Workspace, obs: &S::Observation) {
        let (jac, f_t) = self.stepper.jacobian_mut();
        jac.copy_from(&self.fd.0);
        f_t.copy_from(&self.fd.1);
        if self.policy.cusp_update == CuspUpdate::RankOne {
            sys.analytic_jacobian_without_rank_one(ws, obs, jac, f_t);
            self.update(sys, ws, obs);
        } else {
            sys.analytic_jacobian(ws, obs, jac, f_t);
        }
    }

    /// At a step that keeps the finite-difference part: the analytic pieces of this step's
    /// state as [`CuspUpdate`] says.
    fn update(&mut self, sys: &S, ws: &S::Workspace, obs: &S::Observation) {
        match self.policy.cusp_update {
            CuspUpdate::EveryStep => self.install(sys, ws, obs),
            CuspUpdate::Held => {}
            CuspUpdate::RankOne => {
                let (u, v, v_t) = self.stepper.set_rank_one();
                match sys.analytic_rank_one(ws, obs, u, v) {
                    Some(share) => *v_t = share,
                    None => self.stepper.clear_rank_one(),
                }
            }
        }
    }
}

impl<S: System, L: IterationMatrix<S::Nx>> Stepper<S> for Adaptive<S, L>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    fn wants_analytic_jacobian(&self) -> bool {
        true
    }

    fn step(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        bound: f64,
        _reference: &mut S::Reference,
        x_out: &mut OVector<f64, S::Nx>,
        stats: &mut Stats,
    ) -> Result<Step, Error> {
        let (t, x, f0, force) = (obs.time(), obs.state(), obs.rate(), obs.input());
        if self.since_jac >= self.jacobian_reuse {
            self.fd_jacobian_t(sys, ws, obs, held, stats)?;
            self.since_jac = 0;
            self.install(sys, ws, obs);
        } else {
            self.update(sys, ws, obs);
        }
        let mut rejections = 0u32;
        loop {
            let trial = self.control.trial(t, bound, x.as_slice())?;
            let h_step = trial.h_step;
            let before = self.stepper.factorisations();
            let rate = stage_rate(sys, ws, &mut self.stage_reference, &force, held, stats);
            let outcome = self.stepper.step(rate, t, x, f0, h_step);
            let (atol, rtol) = (self.atol, self.rtol);
            let err = match outcome {
                Ok(Some(step)) => {
                    x_out.copy_from(&step.x);
                    let (x_new, est) = (step.x.as_slice(), step.error.as_slice());
                    error_norm(x.as_slice(), x_new, est, atol, rtol)
                }
                Ok(None) => {
                    return Err(Error::NonFinite {
                        what: "Rosenbrock iteration matrix (singular)",
                        t,
                        state: x.iter().copied().collect(),
                    });
                }
                // A trial point outside the model's domain counts as a failed step.
                Err(_) => f64::INFINITY,
            };
            stats.factorisations += self.stepper.factorisations() - before;
            let fac = self.control.factor(err);
            if err <= 1.0 {
                stats.steps += 1;
                self.since_jac = self.since_jac.saturating_add(1);
                self.control.accept(&trial, err, fac);
                return Ok(Step {
                    t: trial.t1,
                    reference_ready: false,
                });
            }
            stats.rejected += 1;
            rejections += 1;
            self.control.reject(&trial, fac);
            let refresh = match self.policy.refresh_on_reject {
                RefreshOnReject::Every => true,
                RefreshOnReject::Repeated => rejections >= 2,
                RefreshOnReject::Never => false,
            };
            if refresh && self.since_jac > 0 {
                // A stale Jacobian may be the cause: refresh it before shrinking further.
                self.fd_jacobian_t(sys, ws, obs, held, stats)?;
                self.since_jac = 0;
                self.install(sys, ws, obs);
            }
        }
    }
}
