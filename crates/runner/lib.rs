//! The library behind the `spacemanip` command-line runner: TOML scenarios (loading,
//! `--set` overrides, validation with located errors), runs with their observers, and the
//! outputs (CSV, JSON, figures). `crates/runner/main.rs` is the clap front end over these
//! modules; they are a library so that the loader can be tested (and fuzzed) directly.
//!
//! ```
//! use std::path::Path;
//! use spacemanip::scenario::Scenario;
//!
//! let text = "[controller]\neps = nan\n";
//! let err = Scenario::from_text(text, Path::new("s.toml"), &[]).unwrap_err();
//! assert!(err.to_string().contains("s.toml:2: `controller.eps` = NaN"), "{err}");
//! ```

pub mod animate;
pub mod check;
pub mod compare;
pub mod converge;
pub mod error;
pub mod figures;
pub mod mc;
pub mod model_cmd;
pub mod output;
pub mod overrides;
pub mod report;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod seeds;
pub mod track;
pub mod tune;
pub mod urdf_cmd;
