//! Plant-agnostic robust task-space control: the non-singular terminal sliding mode (TSM)
//! and the estimated extended transposed-Jacobian law of "Robust Trajectory Tracking Control
//! of Space Manipulators in Extended Task Space" (Section 3).
//!
//! The crate knows no robot. Any plant with `N` task coordinates (= generalised coordinates,
//! the extended task space is square) and `M ≥ N` controls supplies a [`LawInput`] — the task
//! error and its rate, `p̈_d`, the bound's ingredients and the estimates `Ĵ`, `B̂` — through
//! [`TaskSpacePlant`], and gets back the control `v` with diagnostics:
//!
//! - sliding vector (12) `s = ė − ė(0) + z`, `ż = ω0 sig(e)^α1 + ω1 sig(ė)^α2` ([`Tsm`]);
//! - bound (14) `W = w1‖q̇‖² + w2 α + ‖ω0 sig(e)^α1 + ω1 sig(ė)^α2 − p̈_d‖`;
//! - laws (15) (sign) and (20) (boundary layer), `u = −(c/a)(W + c0) s / max(‖s‖, ε)`;
//! - gain `c = c' / (1 − (b1 + b2)/a)` (Theorem 1);
//! - allocation (9) `v = B̂⁺ Ĵᵀ u` ([`allocate`]; a plant with a structured `B̂` can take
//!   the task-space control `u` from [`Tsm::task_space`] and allocate it itself);
//! - uncertainty injection (27) `Ĵ = J + ΔJ`, `B̂ = B + ΔB` ([`Uncertainty`]).
//!
//! The law is an immutable value; its memory (`z`, `ė(0)`) is a separate [`TsmState`] that
//! the caller integrates (`ż` is returned by [`Tsm::evaluate`]). One law can drive any number
//! of runs in parallel.
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use spacemanip_control::{Gains, LawInput, Tsm};
//! let law: Tsm<2> = Tsm::new(Gains::paper()).unwrap();
//! let input = LawInput::<2, 2> {
//!     e: SVector::from([1e-3, -2e-3]),
//!     e_dot: SVector::zeros(),
//!     pdd_d: SVector::zeros(),
//!     qd_norm_sq: 0.0,
//!     alpha: 0.0,
//!     j_hat: SMatrix::identity(),
//!     b_hat: SMatrix::identity(),
//!     b_hat_gram: None,
//! };
//! let state = law.initial_state(&input.e_dot);
//! let out = law.evaluate(&state, &input).unwrap();
//! assert!(out.in_boundary_layer); // s = 0 at t = 0 by construction of (12)
//! ```

mod error;
mod law;
mod uncertainty;

pub use error::Error;
pub use law::{
    Gains, Law, LawInput, LawOutput, RANK_TOL, TaskInput, TaskOutput, Tsm, TsmState, allocate,
    allocate_with_gram, gram, pseudo_inverse, sig,
};
pub use uncertainty::Uncertainty;

/// A plant that supplies what the law needs at `(t, state)`. Implement it for your robot to
/// reuse the controller; see `examples/two_link_arm.rs`.
pub trait TaskSpacePlant<const N: usize, const M: usize> {
    /// The plant's own state type (for example `(q, q̇)`).
    type State;

    /// Evaluates the task error, its rate, `p̈_d`, the bound's ingredients and the estimates
    /// `Ĵ`, `B̂` at time `t` `[s]`.
    fn law_input(&self, t: f64, state: &Self::State) -> LawInput<N, M>;
}
