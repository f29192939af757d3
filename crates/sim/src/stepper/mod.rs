//! The steppers under the one driver ([`crate::simulate`]): each advances a [`System`] by one
//! accepted step from an observed state; the driver owns everything between steps. Adding
//! an integrator is a file here with its stepper (a type implementing [`Stepper`]) and its
//! settings (a type implementing [`crate::Integrator`]), its `mod` line below, and one line
//! of the registry ([`crate::integrator`]).

mod adaptive;
mod control;
mod dopri5;
mod eigen;
mod guard;
mod linear;
mod rk4;
mod ros34pw2;

pub use adaptive::{Adaptive, CuspUpdate, JacobianPolicy, RefreshOnReject, Rosenbrock};
pub use dopri5::{AdaptiveDopri5, Dopri5};
pub use linear::{DenseLu, IterationMatrix, KinematicLu};
pub use rk4::{FixedRk4, RK4_REAL_STABILITY_LIMIT, Rk4};
pub use ros34pw2::{Ros34pw2, RosStep};

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, OMatrix, OVector};

use crate::system::{Observed, System};
use crate::{Error, Stats};

/// Where a step ended (the new state is in the buffer the driver passed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The new time `[s]`.
    pub t: f64,
    /// Whether the stepper left the system's time sample at `t` in the driver's reference
    /// buffer (the driver's next observation needs it).
    pub reference_ready: bool,
}

/// One stepper of the driver.
pub trait Stepper<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// Whether the observations should carry the analytic Jacobian pieces
    /// ([`System::analytic_jacobian`]).
    fn wants_analytic_jacobian(&self) -> bool;

    /// Whether [`Stepper::step`] heeds its `bound` (an adaptive stepper lands on stop times,
    /// input breakpoints and control ticks; a fixed-step one steps on its own grid). By
    /// default it does; the driver skips looking for the bound of one that does not.
    fn heeds_bound(&self) -> bool {
        true
    }

    /// Checks at an accepted state before the observers see it (the explicit method's
    /// stability guard). By default nothing.
    ///
    /// # Errors
    /// A check that fails under its policy.
    fn check(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        stats: &mut Stats,
    ) -> Result<(), Error> {
        let _ = (sys, ws, obs, held, stats);
        Ok(())
    }

    /// One accepted step from the observed state `obs` (whose rate is the step's first
    /// stage), with the held control `held`, ending at or before `bound` (the next stop
    /// time, input breakpoint or control tick) if the stepper adapts its steps. The new
    /// state goes into `x`; `reference` (the sample at the step's start on entry) may
    /// receive the sample at its end ([`Step::reference_ready`]).
    ///
    /// # Errors
    /// A numerical fault, with the time and the state.
    fn step(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        bound: f64,
        reference: &mut S::Reference,
        x: &mut OVector<f64, S::Nx>,
        stats: &mut Stats,
    ) -> Result<Step, Error>;
}

/// The buffers of a forward-difference Jacobian ([`fd_jacobian`]).
pub(crate) struct FdBuffers<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The perturbed state.
    pub xp: OVector<f64, S::Nx>,
    /// Its rate.
    pub fp: OVector<f64, S::Nx>,
    /// The time sample of the differenced state.
    pub reference: S::Reference,
}

impl<S: System> FdBuffers<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    pub fn new(sys: &S) -> Self {
        let n = sys.nx();
        Self {
            xp: OVector::<f64, S::Nx>::zeros_generic(n, nalgebra::U1),
            fp: OVector::<f64, S::Nx>::zeros_generic(n, nalgebra::U1),
            reference: sys.reference(0.0),
        }
    }
}

/// Forward-difference Jacobian `∂f/∂x` at the observed state into `jac`, of
/// [`System::rhs`], or with `smooth` of [`System::rhs_smooth`] (what is not smooth frozen at
/// `obs`).
pub(crate) fn fd_jacobian<S: System>(
    sys: &S,
    ws: &mut S::Workspace,
    obs: &S::Observation,
    held: Option<&S::Held>,
    smooth: bool,
    stats: &mut Stats,
    buf: &mut FdBuffers<S>,
    jac: &mut OMatrix<f64, S::Nx, S::Nx>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let (t, x, f0, input) = (obs.time(), obs.state(), obs.rate(), obs.input());
    sys.reference_into(t, &mut buf.reference);
    let FdBuffers { xp, fp, reference } = buf;
    for j in 0..x.len() {
        let delta = 1e-8 * x[j].abs().max(1e-3);
        xp.copy_from(x);
        xp[j] += delta;
        if smooth {
            sys.rhs_smooth(ws, t, reference, xp, &input, held, obs, fp)?;
        } else {
            sys.rhs(ws, t, reference, xp, &input, held, fp)?;
        }
        stats.rhs_evaluations += 1;
        for i in 0..x.len() {
            jac[(i, j)] = (fp[i] - f0[i]) / delta;
        }
    }
    stats.jacobians += 1;
    Ok(())
}
