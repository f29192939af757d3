//! Scenario files: TOML with every parameter under named sections, each section the
//! configuration type of the library it configures (`[plant]`: [`spacemanip_model::Params`],
//! `[controller]`: [`spacemanip_control::ControllerConfig`], `[disturbance]`:
//! [`spacemanip_disturbance::ForceConfig`], `[trajectory]`:
//! [`spacemanip_sim::PaperTrajectory`], `[initial]`, `[integrator]` and `[uncertainty]`:
//! [`spacemanip_sim`]'s configurations), validated by those libraries, with the errors located
//! here in the file; a scenario builds a run ([`Built`]) for a run index.
//!
//! Loading, `--set` overrides ([`overrides`]), validation with located errors (file, key,
//! line: [`error`]), the robot of a `[robot]` scenario ([`robot`]), a recorded force
//! ([`replay`]), the seeded streams of a run index ([`seeds`]) and the `[flight]` computer's
//! settings ([`flight`]). No I/O but reading the scenario and the files it names.
//!
//! ```
//! use std::path::Path;
//! use spacemanip_scenario::Scenario;
//!
//! let text = "[controller]\neps = nan\n";
//! let err = Scenario::from_text(text, Path::new("s.toml"), &[]).unwrap_err();
//! assert!(err.to_string().contains("s.toml:2: `controller.eps` = NaN"), "{err}");
//! ```

#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod error;
pub mod flight;
pub mod overrides;
pub mod replay;
pub mod robot;
pub mod scenario;
pub mod seeds;

pub use error::{EXIT_BAD_INPUT, EXIT_NUMERICAL, EXIT_OTHER, InputError, RunDirError};
pub use scenario::{
    AnyLoop, Built, Draws, LoopVisitor, OutputCfg, PaperEval, PaperLoop, PlantModel, RobotEval,
    RobotLoop, Scenario,
};
