//! Integration tests of the sim crate.

mod along_run;
mod closed_loop_tests;
mod numerics;
mod theorem;

use spacemanip_sim::{ClosedLoop, Method, Monitor, MonitorConfig, Options, State, simulate};

/// Simulates `cl` from `x0` to `t_end` with `method`: the final `‖e‖` and the steps taken.
fn final_e_norm(cl: &ClosedLoop, x0: &State, method: Method, t_end: f64) -> (f64, u64) {
    let mut monitor = Monitor::new(MonitorConfig::default());
    let options = Options {
        t_end,
        ..Options::default()
    };
    let stats = simulate(cl, x0, &method, &options, &mut monitor).unwrap();
    (monitor.summary().e_norm_final, stats.steps)
}
