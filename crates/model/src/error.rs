//! Errors of the model crate.

/// What can go wrong when building a [`crate::Model`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is non-finite or outside its admissible range.
    #[error("model parameter `{name}` = {value} is invalid: expected {expected}")]
    InvalidParameter {
        /// Name of the field, e.g. `l[1]` or `m0`.
        name: String,
        /// The offending value.
        value: f64,
        /// What an admissible value looks like.
        expected: &'static str,
    },
}
