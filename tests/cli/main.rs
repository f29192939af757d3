//! End-to-end tests of the `spacemanip` binary.

mod check;
mod common;
mod compare;
mod converge;
mod mc;
mod model;
mod sim;
mod tune;
