//! The steppers under the one driver ([`crate::simulate`]): each advances a [`System`] by one
//! accepted step from an observed state; the driver owns everything between steps. Adding a
//! stepper is a type implementing [`Stepper`], and an arm where the driver picks it.

mod adaptive;
mod linear;
mod rk4;
mod ros34pw2;

pub use adaptive::Adaptive;
pub use linear::{DenseLu, IterationMatrix, KinematicLu};
pub use rk4::{FixedRk4, RK4_REAL_STABILITY_LIMIT};
pub use ros34pw2::{Ros34pw2, RosStep};

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, OMatrix, OVector};

use crate::system::{Observed, System};
use crate::{Error, Stats};

/// Where a step ended.
pub struct Step<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The new time `[s]`.
    pub t: f64,
    /// The new state.
    pub x: OVector<f64, S::Nx>,
    /// The system's time sample at `t`, if the stepper has it (the driver's next
    /// observation needs it).
    pub reference: Option<S::Reference>,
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
    /// time, input breakpoint or control tick) if the stepper adapts its steps.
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
        stats: &mut Stats,
    ) -> Result<Step<S>, Error>;
}

/// Forward-difference Jacobian `∂f/∂x` at the observed state, of [`System::rhs`], or with
/// `smooth` of [`System::rhs_smooth`] (what is not smooth frozen at `obs`).
pub(crate) fn fd_jacobian<S: System>(
    sys: &S,
    ws: &mut S::Workspace,
    obs: &S::Observation,
    held: Option<&S::Held>,
    smooth: bool,
    stats: &mut Stats,
) -> Result<OMatrix<f64, S::Nx, S::Nx>, Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let (t, x, f0, input) = (obs.time(), obs.state(), obs.rate(), obs.input());
    let reference = sys.reference(t);
    let n = sys.nx();
    let mut jac = OMatrix::<f64, S::Nx, S::Nx>::zeros_generic(n, n);
    for j in 0..x.len() {
        let delta = 1e-8 * x[j].abs().max(1e-3);
        let mut xp = x.clone();
        xp[j] += delta;
        let fp = if smooth {
            sys.rhs_smooth(ws, t, &reference, &xp, &input, held, obs)?
        } else {
            sys.rhs(ws, t, &reference, &xp, &input, held)?
        };
        stats.rhs_evaluations += 1;
        jac.set_column(j, &((fp - f0) / delta));
    }
    stats.jacobians += 1;
    Ok(jac)
}
