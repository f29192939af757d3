//! Errors of the sim crate: configuration errors and numerical faults with time and state.

use crate::InvalidConfig;

/// What can go wrong in a closed-loop simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A setting is out of range: its key (e.g. `dt`), its value as written and what is
    /// admissible — the error the configuration reports for the same key.
    #[error("simulation setting {0}")]
    InvalidSetting(#[from] InvalidConfig),
    /// A state or derivative became NaN or infinite.
    #[error("non-finite {what} at t = {t} s; state (q, q̇, z) = {state:?}")]
    NonFinite {
        /// What was non-finite (`state`, `state derivative`, …).
        what: &'static str,
        /// Time `[s]`.
        t: f64,
        /// The last state `(q, q̇, z)`.
        state: Vec<f64>,
    },
    /// The mass matrix lost positive definiteness.
    #[error("mass matrix M(q) not positive definite at t = {t} s; state (q, q̇, z) = {state:?}")]
    MassMatrixNotPositiveDefinite {
        /// Time `[s]`.
        t: f64,
        /// The state.
        state: Vec<f64>,
    },
    /// The control law failed (e.g. `B̂` rank deficient).
    #[error("control law failed at t = {t} s: {source}; state (q, q̇, z) = {state:?}")]
    Control {
        /// Time `[s]`.
        t: f64,
        /// The law's error.
        source: spacemanip_control::Error,
        /// The state.
        state: Vec<f64>,
    },
    /// The estimated Jacobian `Ĵ` is singular (hypothesis (7) cannot hold).
    #[error(
        "estimated Jacobian Ĵ is singular (|det| = {det:e}) at t = {t} s; state (q, q̇, z) = {state:?}"
    )]
    JacobianSingular {
        /// Time `[s]`.
        t: f64,
        /// `|det Ĵ|`.
        det: f64,
        /// The state.
        state: Vec<f64>,
    },
    /// The fixed step lies outside the integrator's stability region.
    #[error(
        "step dt = {dt:e} s is outside the stability region of {method} at t = {t} s: \
         fastest closed-loop mode |λ| ≈ {lambda:.4e} 1/s, largest stable step ≈ {dt_max:.3e} s"
    )]
    Unstable {
        /// The integrator.
        method: &'static str,
        /// The step `[s]`.
        dt: f64,
        /// The spectral-radius estimate `[1/s]`.
        lambda: f64,
        /// The largest stable step `[s]`.
        dt_max: f64,
        /// Time of the check `[s]`.
        t: f64,
    },
    /// The adaptive integrator could not meet its tolerance.
    #[error("step size underflow (h = {h:e} s) at t = {t} s; state (q, q̇, z) = {state:?}")]
    StepSizeUnderflow {
        /// Time `[s]`.
        t: f64,
        /// The rejected step `[s]`.
        h: f64,
        /// The state.
        state: Vec<f64>,
    },
    /// The loop ran away: `‖e‖` or `‖ė‖` passed the monitor's bound
    /// ([`crate::MonitorConfig::runaway`]), and the run was stopped there rather than followed
    /// with ever smaller steps.
    #[error("{0}")]
    Runaway(crate::Runaway),
    /// The run was stopped by its observer (e.g. Ctrl-C).
    #[error("run interrupted at t = {t} s")]
    Interrupted {
        /// Time `[s]`.
        t: f64,
    },
    /// Theorem 1's hypotheses concern the TSM law (9), (15)/(20); the loop runs another.
    #[error("Theorem 1's hypotheses concern the TSM law; the loop runs `{controller}`")]
    NotTsm {
        /// The controller's name.
        controller: &'static str,
    },
    /// Newton's method on the extended kinematics `f(q) = p_d(t)` did not converge.
    #[error(
        "Newton on f(q) = p_d(t) did not converge at t = {t} s: ‖f(q) − p_d‖ = {residual:e} \
         after {iterations} iterations; q = {q:?}"
    )]
    NewtonFailed {
        /// Time on the trajectory `[s]`.
        t: f64,
        /// The last residual `‖f(q) − p_d(t)‖` `[m, rad]`.
        residual: f64,
        /// Iterations performed.
        iterations: u32,
        /// The last iterate `q`.
        q: Vec<f64>,
    },
}

impl Error {
    /// The state a numerical fault carries, for the driver to report it as `(q, v, z)`.
    pub(crate) fn state_mut(&mut self) -> Option<&mut Vec<f64>> {
        match self {
            Self::NonFinite { state, .. }
            | Self::MassMatrixNotPositiveDefinite { state, .. }
            | Self::Control { state, .. }
            | Self::JacobianSingular { state, .. }
            | Self::StepSizeUnderflow { state, .. } => Some(state),
            _ => None,
        }
    }

    /// The simulated time at which a numerical fault happened, if this is one.
    pub fn time(&self) -> Option<f64> {
        match self {
            Self::InvalidSetting { .. } | Self::NotTsm { .. } => None,
            Self::NonFinite { t, .. }
            | Self::MassMatrixNotPositiveDefinite { t, .. }
            | Self::Control { t, .. }
            | Self::JacobianSingular { t, .. }
            | Self::Unstable { t, .. }
            | Self::StepSizeUnderflow { t, .. }
            | Self::Interrupted { t }
            | Self::NewtonFailed { t, .. } => Some(*t),
            Self::Runaway(r) => Some(r.t),
        }
    }
}
