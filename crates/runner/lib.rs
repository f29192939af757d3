//! The library behind the `spacemanip` command-line runner, in three layers:
//!
//! - [`config`] (the crate `spacemanip-scenario`): TOML scenarios — loading, `--set`
//!   overrides, validation with located errors (file, key, line) — and building a run from
//!   a scenario and a run index (seeded draws of the model error, the force and the
//!   initial perturbation);
//! - [`commands`] (the crate `spacemanip-study`): what each command computes — a run with its observers, Monte Carlo,
//!   comparison, convergence, gain search, Theorem 1's hypotheses, the model at one state —
//!   and the paper's claims on a run;
//! - [`present`] (the crate `spacemanip-report`): what is written — CSV, JSON, figures,
//!   the HTML report, the animation.
//!
//! The command line over them is `spacemanip-cli` (`crates/cli`: clap, the signal
//! handlers, printing), whose `main` the binary runs; they are a library so that the loader
//! can be tested (and fuzzed) directly.
//!
//! ```
//! use std::path::Path;
//! use spacemanip::config::Scenario;
//!
//! let text = "[controller]\neps = nan\n";
//! let err = Scenario::from_text(text, Path::new("s.toml"), &[]).unwrap_err();
//! assert!(err.to_string().contains("s.toml:2: `controller.eps` = NaN"), "{err}");
//! ```

/// The output layer, [`spacemanip_report`], under the runner's old path.
pub use spacemanip_report as present;
/// The scenario layer, [`spacemanip_scenario`], under the runner's old path.
pub use spacemanip_scenario as config;
/// The studies, [`spacemanip_study`], under the runner's old path.
pub use spacemanip_study as commands;
