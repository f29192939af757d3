//! Integration tests of the sim crate.

mod along_run;
mod closed_loop_tests;
mod numerics;
mod theorem;
