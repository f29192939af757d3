//! Scenario files: TOML with every parameter under named sections, each section the
//! configuration type of the library it configures (`[plant]`: [`spacemanip_model::Params`],
//! `[controller]`: [`spacemanip_control::ControllerConfig`], `[disturbance]`:
//! [`spacemanip_disturbance::ForceConfig`], `[trajectory]`:
//! [`spacemanip_sim::PaperTrajectory`], `[initial]`, `[integrator]` and `[uncertainty]`:
//! [`spacemanip_sim`]'s configurations), validated by those libraries, with the errors located
//! here in the file; a scenario builds a run ([`Built`]) for a run index.

pub mod error;
pub mod overrides;
pub mod replay;
pub mod robot;
pub mod scenario;
pub mod seeds;

pub use error::{EXIT_BAD_INPUT, EXIT_NUMERICAL, EXIT_OTHER, InputError, RunDirError};
pub use scenario::{
    AnyLoop, Built, Draws, OutputCfg, PaperEval, PaperLoop, RobotEval, RobotLoop, Scenario,
};
