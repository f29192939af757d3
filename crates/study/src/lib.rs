//! The studies over a scenario's [`spacemanip_scenario::Built`] runs — data in, data and
//! files out: one run with its observers ([`run`]), the paper's claims on a run
//! ([`claims`]), Monte Carlo and shard merging ([`mc`]) with its crash-safe [`journal`],
//! side-by-side comparison ([`compare`]), integrator accuracy ([`converge`]), the gain
//! search ([`tune`]), Theorem 1's hypotheses ([`check`]), the flight computer ([`flight`]),
//! the model at one state ([`model`]) and any URDF robot's dynamics ([`urdf`]). No
//! command-line parsing, no signal handlers and no printing: a study's lines and progress go
//! to the [`console::Console`] its caller passes. The `spacemanip` binary and the Python
//! extension drive them.

#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod check;
pub mod claims;
pub mod compare;
pub mod console;
pub mod converge;
pub mod flight;
pub mod journal;
pub mod mc;
pub mod model;
pub mod run;
pub mod tune;
pub mod urdf;
