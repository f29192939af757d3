//! The one error type of spacemanip's configuration checks. Every library checks its own
//! settings — the paper robot's parameters (`spacemanip-model`), a law's gains
//! (`spacemanip-control`), the force process (`spacemanip-disturbance`), the integrator and
//! the task (`spacemanip-sim`) — and refuses a bad one with an [`InvalidConfig`] that names
//! it by its key within the library's section; the scenario loader puts the section in
//! front ([`InvalidConfig::within`]) and the file and line around it.
//!
//! ```
//! use spacemanip_settings::InvalidConfig;
//!
//! let e = InvalidConfig::number("eps", f64::NAN, "> 0").within("controller");
//! assert_eq!(e.to_string(), "`controller.eps` = NaN is invalid: expected > 0");
//! ```

/// A setting out of range: its key path, its value as written, and what an admissible
/// value looks like.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}` = {value} is invalid: expected {expected}")]
pub struct InvalidConfig {
    /// The key path, e.g. `mean[1]` (within a library's section) or `controller.eps`.
    pub key: String,
    /// The value (numbers in their shortest round-trip form, [`InvalidConfig::number`]).
    pub value: String,
    /// What is admissible.
    pub expected: String,
}

impl InvalidConfig {
    /// The error for `key`.
    pub fn new(key: &str, value: impl Into<String>, expected: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
            expected: expected.into(),
        }
    }

    /// The error for the number `value` of `key`, written in its shortest round-trip form
    /// (`0.01`, `NaN`, `-inf`, `1e-12`).
    pub fn number(key: &str, value: f64, expected: impl Into<String>) -> Self {
        Self::new(key, format!("{value:?}"), expected)
    }

    /// The same error with its key inside the section `prefix` (`eps` in `controller`:
    /// `controller.eps`).
    #[must_use]
    pub fn within(self, prefix: &str) -> Self {
        Self {
            key: format!("{prefix}.{}", self.key),
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_their_shortest_form_and_sections_nest() {
        let e = InvalidConfig::number("m[1]", -2.5, "> 0 [kg]");
        assert_eq!(e.value, "-2.5");
        assert_eq!(InvalidConfig::number("x", 1e-12, "").value, "1e-12");
        assert_eq!(InvalidConfig::number("x", f64::INFINITY, "").value, "inf");
        let e = e.within("plant").within("a");
        assert_eq!(e.key, "a.plant.m[1]");
        assert_eq!(
            e.to_string(),
            "`a.plant.m[1]` = -2.5 is invalid: expected > 0 [kg]"
        );
    }
}
