//! Errors of the control crate.

use spacemanip_settings::InvalidConfig;

/// What can go wrong when building or evaluating a law.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A gain is non-finite or outside the range Theorem 1 (or the law) requires, named by
    /// its key in the law's settings, e.g. `c_prime`.
    #[error(transparent)]
    InvalidGain(#[from] InvalidConfig),
    /// `B̂ B̂ᵀ` is singular or too ill-conditioned for the pseudo-inverse of (9).
    #[error(
        "estimated control matrix B̂ is rank deficient: λ_min/λ_max of B̂B̂ᵀ = {ratio:e} (need > {tol:e})"
    )]
    RankDeficient {
        /// Ratio of the smallest to the largest squared pivot of the Cholesky factor.
        ratio: f64,
        /// The threshold.
        tol: f64,
    },
    /// The estimate `Ĵ` cannot be inverted (a law that needs `Ĵ⁻¹`).
    #[error("estimated Jacobian Ĵ is singular (|det| = {det:e})")]
    SingularJacobian {
        /// `|det Ĵ|`.
        det: f64,
    },
    /// An input of the law is not finite.
    #[error("non-finite input to the control law: {what}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
    },
}
