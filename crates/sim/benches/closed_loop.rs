//! Closed-loop benchmarks (issue 4), one core:
//! - one right-hand-side evaluation `ẋ = f(t, x)` (plant + TSM law + allocation), both the
//!   lean [`System::rhs`] the integrators use for their stages and the full
//!   [`System::observe`] they hand to observers (target ≤ 1 µs);
//! - the whole 25 s paper scenario per integrator: adaptive ROS34PW2 at
//!   [`Method::rosenbrock_default`] (rtol 1e-4, atol 1e-8; within 0.15 % of the RK4
//!   reference at 1, 3, 10, 25 s for this scenario, `examples/paper.rs`; target ≤ 0.25 s)
//!   and at the configs' 1e-5/1e-9, and RK4 at `dt = 1e-5` s (target ≤ 3 s) — a cost figure
//!   only: with this model error the fastest mode is `|λ| ≈ 3.8e5 1/s` and RK4 is stable only
//!   for `dt ≲ 7.4e-6` s, so at 1e-5 s it chatters (the guard, set to warn here, says so)
//!   and its `‖e‖` is wrong by orders of magnitude;
//! - a batch of eight 1 s runs with different force seeds (adaptive).
//!
//! The scenario is that of `examples/paper.rs`: model error from seed 1, force from seed 2
//! (`benches/paper_config.rs` at the workspace root runs `configs/paper.toml` itself).
//! `just bench -p spacemanip-sim --bench closed_loop` (about three minutes; built for the host
//! CPU, the same bits) or `just bench-portable …` for the default build; docs/results.md has
//! both.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::U6;
use spacemanip_sim::*;

type PaperLoop = ClosedLoop<spacemanip_model::Model, spacemanip_control::Tsm, PaperTrajectory>;

fn scenario(t_end: f64, force_seed: u64) -> (PaperLoop, LoopState<U6>) {
    ClosedLoop::paper_seeded(1, force_seed, t_end)
}

fn run(cl: &PaperLoop, x0: &LoopState<U6>, method: &Method, t_end: f64) -> Summary {
    let options = Options {
        t_end,
        stop_times: vec![1.0, 3.0, 10.0],
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            ..StabilityGuard::default()
        },
        cancel: None,
        jacobian: JacobianPolicy::default(),
    };
    let mut monitor = Monitor::new(MonitorConfig::default());
    simulate(cl, x0, method, &options, &mut monitor).expect("paper scenario runs");
    monitor.summary()
}

fn rhs(c: &mut Criterion) {
    let (cl, x0) = scenario(1.0, 2);
    // A state off the sliding surface (z ≠ 0, q̇ ≠ 0), so every branch of the law works.
    let mut x = x0;
    for i in 6..18 {
        x[i] = 1e-3 * (i as f64 - 11.0);
    }
    let force = [0.31, 0.52, 0.0];
    // The trajectory's sample is taken inside each call, as a stage does.
    let mut ws = cl.workspace();
    let mut x_dot = x;
    c.bench_function("closed loop: rhs (stage evaluation)", |b| {
        b.iter(|| {
            let t = black_box(0.5);
            cl.rhs(
                &mut ws,
                t,
                &cl.reference(t),
                black_box(&x),
                black_box(&force),
                None,
                &mut x_dot,
            )
            .map(|()| black_box(&x_dot)[0])
        })
    });
    let mut obs = cl.observation();
    c.bench_function("closed loop: evaluate (full Eval)", |b| {
        b.iter(|| {
            let t = black_box(0.5);
            cl.observe(
                &mut ws,
                t,
                &cl.reference(t),
                black_box(&x),
                black_box(&force),
                None,
                false,
                &mut obs,
            )
            .map(|()| black_box(&obs).t)
        })
    });
}

fn paper(c: &mut Criterion) {
    let (cl, x0) = scenario(25.0, 2);
    let mut g = c.benchmark_group("paper 25 s");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    g.bench_function("ros34pw2 default tolerances 1e-4/1e-8", |b| {
        b.iter(|| run(&cl, &x0, &Method::rosenbrock_default(), 25.0))
    });
    g.bench_function("ros34pw2 1e-5/1e-9", |b| {
        b.iter(|| run(&cl, &x0, &Method::rosenbrock(1e-5, 1e-9), 25.0))
    });
    g.measurement_time(Duration::from_secs(60));
    g.bench_function("rk4 dt = 1e-5", |b| {
        let rk4 = Method::Rk4(Rk4 {
            dt: 1e-5,
            control_dt: None,
        });
        b.iter(|| run(&cl, &x0, &rk4, 25.0))
    });
    g.finish();
}

fn batch(c: &mut Criterion) {
    let runs: Vec<_> = (0..8).map(|k| scenario(1.0, 100 + k)).collect();
    let mut g = c.benchmark_group("batch");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("8 runs of 1 s, ros34pw2 default tolerances", |b| {
        b.iter(|| {
            runs.iter()
                .map(|(cl, x0)| run(cl, x0, &Method::rosenbrock_default(), 1.0).e_norm_final)
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, rhs, paper, batch);
criterion_main!(benches);
