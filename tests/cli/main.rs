//! End-to-end tests of the `spacemanip` binary.

mod bad_scenarios;
mod common;
mod model;
mod sim;
