//! End-to-end tests of the `spacemanip` binary.

mod common;
mod model;
mod report;
mod sim;
