//! `spacemanip`: the command-line runner. Loads TOML scenarios, runs the closed loop of the
//! paper "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space",
//! and writes time series, summaries and figures. The only crate of the workspace that does
//! I/O.
//!
//! The command line itself is the `spacemanip-cli` crate (`crates/cli`).

use std::process::ExitCode;

fn main() -> ExitCode {
    spacemanip_cli::main()
}
