//! End-to-end tests of the `spacemanip` binary.

mod bad_scenarios;
mod check;
mod common;
mod compare;
mod converge;
mod faults;
mod interrupt;
mod loader_fuzz;
mod mc;
mod model;
mod report;
mod resume;
mod robots;
mod sim;
mod tune;
mod urdf;
