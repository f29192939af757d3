//! Integration tests of the sim crate.

mod closed_loop_tests;
mod numerics;
