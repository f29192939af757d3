//! What an integrator knows of a problem: [`System`], a first-order system
//! `ẋ = f(t, x, F(t), u_held)` with a piecewise-constant exogenous input `F` (the
//! disturbance force, with its breakpoints), an optional zero-order-held control, a full
//! observation of every accepted state, and optional analytic Jacobian pieces with a
//! block-structure hint (the linear solver its structure admits). The driver ([`crate::simulate`]) and the steppers see nothing else.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};
use spacemanip_disturbance::Force;

use crate::Error;

/// An accepted state and what the system computed there.
pub trait Observed<Nx: Dim>
where
    DefaultAllocator: Allocator<Nx>,
{
    /// Time `[s]`.
    fn time(&self) -> f64;
    /// The integrator's state.
    fn state(&self) -> &OVector<f64, Nx>;
    /// Its derivative.
    fn rate(&self) -> &OVector<f64, Nx>;
    /// The exogenous input at this time.
    fn input(&self) -> Force;
}

/// A first-order system for the driver and its steppers (see the module documentation).
///
/// The system is immutable; what changes during a run — the buffers of the plant, the base
/// point of a chart on a non-Euclidean configuration space — lives in its
/// [`System::Workspace`], one per run.
pub trait System
where
    DefaultAllocator: Allocator<Self::Nx> + Allocator<Self::Nx, Self::Nx>,
{
    /// Dimension of the state.
    type Nx: Dim;
    /// The per-run mutable buffers.
    type Workspace;
    /// A time's sample of the system's explicit time dependence (the desired trajectory),
    /// shared by the stages of a step that sit at the same time.
    type Reference;
    /// A zero-order-held control.
    type Held: Clone;
    /// What [`System::observe`] fills.
    type Observation: Observed<Self::Nx>;
    /// The solver of the iteration matrix `σI − W` that the Jacobian's block structure admits:
    /// [`crate::DenseLu`] for none, [`crate::KinematicLu`] for a second-order system
    /// `x = (ξ, v, z)` with `ξ̇ = v` and `ż` independent of `z`.
    type Solver: crate::IterationMatrix<Self::Nx>;

    /// The state's dimension.
    fn nx(&self) -> Self::Nx;
    /// A workspace at the start of a run.
    fn workspace(&self) -> Self::Workspace;

    /// The state a numerical fault reports for the state `x` (in the chart around the
    /// workspace's base point): `(q, v, z)` with the configuration `q` in place of chart
    /// coordinates; `x` itself on a Euclidean state.
    fn reported_state(&self, ws: &Self::Workspace, x: &[f64]) -> Vec<f64> {
        let _ = ws;
        x.to_vec()
    }

    /// Why a run failed at `(t, x)`: read once, after the fault (it may allocate); `None`
    /// where the system has nothing to say or `x` cannot be evaluated.
    fn diagnose(
        &self,
        ws: &mut Self::Workspace,
        t: f64,
        x: &OVector<f64, Self::Nx>,
    ) -> Option<crate::Diagnosis> {
        let _ = (ws, t, x);
        None
    }
    /// An observation buffer.
    fn observation(&self) -> Self::Observation;
    /// The sample of the time dependence at `t`.
    fn reference(&self, t: f64) -> Self::Reference;
    /// The exogenous input at `t` (right-continuous at its breakpoints).
    fn input_at(&self, t: f64) -> Force;
    /// The input over `(t0, t1)` if it is constant there.
    fn input_on(&self, t0: f64, t1: f64) -> Option<Force>;
    /// The first time `> t` at which the input may jump.
    fn next_breakpoint(&self, t: f64) -> Option<f64>;

    /// The sample of the time dependence at `t` into `out` (a sample of this system, e.g.
    /// from [`System::reference`]). By default the owned sample moved in.
    fn reference_into(&self, t: f64, out: &mut Self::Reference) {
        *out = self.reference(t);
    }

    /// `ẋ = f(t, x)` with the input `input` and the held control `held`, into `out` (nx).
    ///
    /// # Errors
    /// A numerical fault, with the time and the state.
    fn rhs(
        &self,
        ws: &mut Self::Workspace,
        t: f64,
        reference: &Self::Reference,
        x: &OVector<f64, Self::Nx>,
        input: &Force,
        held: Option<&Self::Held>,
        out: &mut OVector<f64, Self::Nx>,
    ) -> Result<(), Error>;

    /// The smooth part of `f` for finite differences: [`System::rhs`] with whatever is not
    /// smooth in `x` frozen at its value in the observation `at` (the analytic rest comes
    /// from [`System::analytic_jacobian`]), into `out`. By default [`System::rhs`] itself.
    ///
    /// # Errors
    /// As [`System::rhs`].
    fn rhs_smooth(
        &self,
        ws: &mut Self::Workspace,
        t: f64,
        reference: &Self::Reference,
        x: &OVector<f64, Self::Nx>,
        input: &Force,
        held: Option<&Self::Held>,
        at: &Self::Observation,
        out: &mut OVector<f64, Self::Nx>,
    ) -> Result<(), Error> {
        let _ = at;
        self.rhs(ws, t, reference, x, input, held, out)
    }

    /// Evaluates an accepted state into `obs`, checking its health (a fast [`System::rhs`]
    /// need not), with the analytic Jacobian pieces if `with_jacobian`.
    ///
    /// # Errors
    /// As [`System::rhs`], and the health checks' faults.
    fn observe(
        &self,
        ws: &mut Self::Workspace,
        t: f64,
        reference: &Self::Reference,
        x: &OVector<f64, Self::Nx>,
        input: &Force,
        held: Option<&Self::Held>,
        with_jacobian: bool,
        obs: &mut Self::Observation,
    ) -> Result<(), Error>;

    /// The control to hold from an observation made without a held control.
    fn hold(&self, obs: &Self::Observation) -> Self::Held;

    /// [`System::hold`] into `out` (a held control of this system). By default the owned
    /// value moved in.
    fn hold_into(&self, obs: &Self::Observation, out: &mut Self::Held) {
        *out = self.hold(obs);
    }

    /// Completes a finite-difference Jacobian `jac` of [`System::rhs_smooth`] and its time
    /// derivative `f_t` with the analytic pieces of the observation `obs` (observed
    /// `with_jacobian`, which left them in `ws`). By default nothing.
    fn analytic_jacobian(
        &self,
        ws: &Self::Workspace,
        obs: &Self::Observation,
        jac: &mut OMatrix<f64, Self::Nx, Self::Nx>,
        f_t: &mut OVector<f64, Self::Nx>,
    ) {
        let _ = (ws, obs, jac, f_t);
    }

    /// [`System::analytic_jacobian`] without the rank-one term of
    /// [`System::analytic_rank_one`]: the whole equals this plus `u vᵀ` (and `u v_t` in
    /// `f_t`). By default [`System::analytic_jacobian`] (no rank-one term).
    fn analytic_jacobian_without_rank_one(
        &self,
        ws: &Self::Workspace,
        obs: &Self::Observation,
        jac: &mut OMatrix<f64, Self::Nx, Self::Nx>,
        f_t: &mut OVector<f64, Self::Nx>,
    ) {
        self.analytic_jacobian(ws, obs, jac, f_t);
    }

    /// The rank-one term `u vᵀ` of the analytic pieces of the observation `obs` (as
    /// [`System::analytic_jacobian`]) into `u`, `v` (nx), returning its share `v_t` of `∂f/∂t`
    /// (`u v_t`), or `None` if they have none (`u`, `v` then unspecified). By default `None`.
    fn analytic_rank_one(
        &self,
        ws: &Self::Workspace,
        obs: &Self::Observation,
        u: &mut OVector<f64, Self::Nx>,
        v: &mut OVector<f64, Self::Nx>,
    ) -> Option<f64> {
        let _ = (ws, obs, u, v);
        None
    }

    /// After an accepted step: moves what must move between steps (the base point of a
    /// chart) and re-expresses `x` there. By default nothing.
    fn recenter(&self, ws: &mut Self::Workspace, x: &mut OVector<f64, Self::Nx>) {
        let _ = (ws, x);
    }
}

/// Receives every accepted observation, in time order, starting with `t = 0`.
pub trait Observer<O> {
    /// Called at each accepted time; `Break` stops the run with [`Error::Interrupted`].
    fn observe(&mut self, obs: &O) -> ControlFlow<()>;
}

impl<O, F: FnMut(&O) -> ControlFlow<()>> Observer<O> for F {
    fn observe(&mut self, obs: &O) -> ControlFlow<()> {
        self(obs)
    }
}

/// A flag that stops runs from outside (a signal handler, a user interface): a run checks
/// it at every accepted step and stops with [`Error::Interrupted`]. Libraries never install
/// process-wide handlers; the binary (or a Python binding) sets the flag.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A flag not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag shared with `flag` (e.g. a static set by a signal handler).
    pub fn from_flag(flag: Arc<AtomicBool>) -> Self {
        Self(flag)
    }

    /// Sets the flag: every run that holds it stops at its next accepted step.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the flag is set.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

impl PartialEq for Cancel {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}
