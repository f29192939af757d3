//! CPU-time cost of the hot paths, for a shared or oversubscribed machine where criterion's
//! wall-clock figures include time spent descheduled: the process's user + system time is
//! read from `/proc/self/stat` (Linux, 10 ms ticks) around loops of a few seconds, so the
//! figures are good to about 1 %.
//!
//! `cargo run --release -p spacemanip-sim --example cpu_cost`
//!
//! Prints µs per dynamics evaluation (`M`, `C q̇`, solve for `q̈`), per closed-loop
//! right-hand side ([`System::rhs`] and [`System::observe`]), and the CPU time
//! of the 25 s paper scenario with the adaptive method at its default tolerances.

use std::hint::black_box;

use spacemanip_model::{Model, Params, Vec6, Vec11};
use spacemanip_sim::*;

/// Process CPU time (user + system) `[s]` from `/proc/self/stat`, assuming 100 ticks/s.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat (Linux)");
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')').expect("stat format") + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    ticks / 100.0
}

/// CPU µs per call of `f`, over at least `seconds` of CPU time.
fn per_call(seconds: f64, mut f: impl FnMut()) -> f64 {
    let batch = 100_000;
    let start = cpu_seconds();
    let mut calls = 0u64;
    while cpu_seconds() - start < seconds {
        for _ in 0..batch {
            f();
        }
        calls += batch;
    }
    (cpu_seconds() - start) / calls as f64 * 1e6
}

fn main() {
    let t_end = 25.0;
    let model = Model::new(Params::default()).unwrap();
    let (cl, x0) = ClosedLoop::paper_seeded(1, 2, t_end);

    let q = Vec6::from([0.1, -0.2, 0.3, -0.458, 2.19, -0.161]);
    let qd = Vec6::from([0.01, 0.02, -0.03, 0.1, -0.2, 0.3]);
    let v = Vec11::from_fn(|i, _| 0.1 * i as f64);
    let dynamics = per_call(2.0, || {
        let dy = model.evaluate(black_box(&q), black_box(&qd));
        black_box(dy.acceleration(black_box(&v), &Vec6::zeros()));
    });
    println!("dynamics (evaluate + solve q̈): {dynamics:.3} µs CPU");

    let mut x = x0;
    for i in 6..18 {
        x[i] = 1e-3 * (i as f64 - 11.0);
    }
    let mut ws = cl.workspace();
    let reference = cl.reference(0.5);
    let mut obs = cl.observation();
    let mut x_dot = x;
    let rhs = per_call(2.0, || {
        cl.rhs(
            &mut ws,
            black_box(0.5),
            &reference,
            black_box(&x),
            &[0.31, 0.52, 0.0],
            None,
            &mut x_dot,
        )
        .unwrap();
        black_box(&x_dot);
    });
    println!("closed-loop rhs: {rhs:.3} µs CPU");
    let full = per_call(2.0, || {
        cl.observe(
            &mut ws,
            black_box(0.5),
            &reference,
            black_box(&x),
            &[0.31, 0.52, 0.0],
            None,
            false,
            &mut obs,
        )
        .unwrap();
        black_box(&obs);
    });
    println!("closed-loop evaluate (full Eval): {full:.3} µs CPU");

    let options = Options {
        t_end,
        stop_times: vec![1.0, 3.0, 10.0],
        ..Options::default()
    };
    let runs = 5;
    let start = cpu_seconds();
    let mut stats = Stats::default();
    for _ in 0..runs {
        let mut monitor = Monitor::new(MonitorConfig::default());
        stats = simulate(
            &cl,
            &x0,
            &Method::rosenbrock_default(),
            &options,
            &mut monitor,
        )
        .unwrap();
    }
    let run = (cpu_seconds() - start) / runs as f64;
    println!(
        "paper 25 s, ros34pw2 default tolerances: {run:.3} s CPU per run ({} steps, {} rejected, {} rhs)",
        stats.steps, stats.rejected, stats.rhs_evaluations
    );
}
