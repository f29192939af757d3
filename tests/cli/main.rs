//! End-to-end tests of the `spacemanip` binary.

mod bad_scenarios;
mod common;
mod faults;
mod interrupt;
mod loader_fuzz;
mod model;
mod sim;
