//! `spacemanip`: the command-line runner (scenarios, outputs). Work in progress.

fn main() {}
