//! Issue 4's headline target on the scenario users run: `configs/paper.toml` (seed 1, 25 s),
//! built by the runner exactly as `spacemanip sim` builds it, integrated without output, per
//! Rosenbrock setting. One core.
//!
//! - the library default (rtol 1e-4, atol 1e-8): within 0.84 % of the RK4 reference at 1, 3,
//!   10, 25 s (`spacemanip converge configs/paper.toml`, docs/results.md); target ≤ 0.25 s;
//! - the config's own 1e-5/1e-9 (within 0.18 %).
//!
//! `cargo bench --bench paper_config`.

use std::path::Path;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use nalgebra::{DefaultAllocator, DimMin, DimMul, U3};
use spacemanip::config::scenario::{Built, LoopVisitor, Scenario, base_dir};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_sim::{
    ClosedLoop, LoopState, LoopStorage, Monitor, MonitorConfig, Trajectory, simulate,
};

/// Times whole runs of the scenario's loop, as `spacemanip sim` integrates them, without
/// output.
struct WholeRun<'a, 'g> {
    group: &'a mut BenchmarkGroup<'g, WallTime>,
    label: &'a str,
    built: &'a Built,
}

impl LoopVisitor for WholeRun<'_, '_> {
    type Output = ();

    fn visit<P, T>(self, cl: &ClosedLoop<P, AnyController, T>, x0: &LoopState<P::Nv>)
    where
        P: Plant,
        P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        let built = self.built;
        self.group.bench_function(self.label, |b| {
            b.iter(|| {
                let mut monitor = Monitor::new(MonitorConfig::default());
                simulate(cl, x0, &built.method, &built.options, &mut monitor)
                    .expect("the paper scenario runs");
                monitor.summary().e_norm_final
            })
        });
    }
}

fn paper_config(c: &mut Criterion) {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"));
    let mut g = c.benchmark_group("configs/paper.toml 25 s");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    for (label, rtol, atol) in [
        ("ros34pw2 library default 1e-4/1e-8", "1e-4", "1e-8"),
        ("ros34pw2 config 1e-5/1e-9", "1e-5", "1e-9"),
    ] {
        let overrides = [
            format!("integrator.rtol={rtol}"),
            format!("integrator.atol={atol}"),
        ];
        let scenario = Scenario::load(path, &overrides).expect("configs/paper.toml loads");
        let built = scenario.build(&base_dir(path), 0).expect("builds");
        built.closed_loop.visit(WholeRun {
            group: &mut g,
            label,
            built: &built,
        });
    }
    g.finish();
}

criterion_group!(benches, paper_config);
criterion_main!(benches);
