//! The closed loop allocates nothing per right-hand side and per accepted step after
//! set-up: a counting global allocator ([`stats_alloc`]) watches a few hundred accepted
//! steps of each example robot (the paper's closed form, the same robot through its URDF, a
//! free-flying arm, a two-arm hub) under the adaptive Rosenbrock–W method, the adaptive
//! explicit DOPRI5, fixed-step RK4 and a zero-order-held control, with the summary monitor
//! observing every step (its log reserved as the runner reserves it); computed torque on the
//! run-time sized robots; and a recorder reserved from `t_end / interval`, whose buffer must
//! not grow. Under RK4 and DOPRI5 the stability guard (a finite-difference Jacobian and its eigenvalues) runs inside the window:
//! its period is shortened from the runner's 0.25 s to [`GUARD_INTERVAL`]. A binary of its own
//! without the test harness, so that nothing else allocates beside it.

use std::alloc::System;
use std::ops::ControlFlow;
use std::path::Path;

use nalgebra::{DefaultAllocator, DimMin, DimMul, U3};
use spacemanip::commands::run::{monitor_for, steps_at_least};
use spacemanip::config::scenario::{LoopVisitor, Scenario, base_dir};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_sim::{
    ClosedLoop, Error, Eval, LoopState, LoopStorage, Observer, Recorder, Stats, Trajectory,
};
use stats_alloc::{INSTRUMENTED_SYSTEM, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// Accepted observations before the counted window (set-up: workspaces, the first
/// Jacobian, the factorisation cache filling) and in it.
const WARM_UP: u64 = 50;
const WINDOW: u64 = 300;

/// The stability guard's period under RK4 `[s]`: with `dt = 2e-7 s` the window spans
/// `t ∈ [1e-5, 7e-5] s`, so the checks at 2e-5, 4e-5 and 6e-5 s fall in it.
const GUARD_INTERVAL: f64 = 2e-5;

/// Guard checks an RK4 or DOPRI5 run must have made by the window's end (RK4: at t = 0
/// and the three in the window).
const GUARD_CHECKS: u64 = 4;

/// Heap allocations and reallocations over the window of one run, and the steps and guard
/// checks it took;
/// with `record`, a recorder reserved as the runner reserves it also observes, every `record`
/// seconds: each row it records inside the window is a copy of the observation (its
/// run-time-sized vectors allocated, as many as one copy of it takes, counted before the
/// window), and nothing else may allocate — its row buffer must not grow, its copy of the
/// last state reuses its vectors.
struct Window<'a> {
    scenario: &'a Scenario,
    built: &'a spacemanip::config::scenario::Built,
    record: Option<f64>,
}

impl LoopVisitor for Window<'_> {
    type Output = (usize, u64, u64);

    fn visit<P, T>(
        self,
        cl: &ClosedLoop<P, AnyController, T>,
        x0: &LoopState<P::Nv>,
    ) -> Self::Output
    where
        P: Plant,
        P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        window(self.scenario, cl, x0, self.built, self.record)
    }
}

fn window<P, T>(
    scenario: &Scenario,
    cl: &ClosedLoop<P, AnyController, T>,
    x0: &LoopState<P::Nv>,
    built: &spacemanip::config::scenario::Built,
    record: Option<f64>,
) -> (usize, u64, u64)
where
    P: Plant,
    P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    let mut monitor = monitor_for(scenario);
    // The monitor keeps one chattering sample per step: the room the runner reserves.
    let t_end = built.options.t_end;
    monitor.reserve(steps_at_least(&built.method, t_end));
    let mut recorder = record.map(|i| Recorder::<P>::with_capacity(i, t_end));
    let (mut seen, mut at_start, mut at_end) = (0u64, None, None);
    let mut span = (0.0, 0.0);
    // Allocations of one copy of an observation; rows recorded at the window's ends.
    let (mut per_copy, mut rows) = (0, (0, 0));
    let mut observer = |ev: &Eval<P>| -> ControlFlow<()> {
        monitor.observe(ev)?;
        if let Some(r) = recorder.as_mut() {
            r.observe(ev)?;
        }
        seen += 1;
        if seen == WARM_UP {
            let before = GLOBAL.stats();
            drop(std::hint::black_box(ev.clone()));
            per_copy = GLOBAL.stats().allocations - before.allocations;
            rows.0 = recorder.as_ref().map_or(0, |r| r.decimated().len());
            at_start = Some(GLOBAL.stats());
            span.0 = ev.t;
        }
        if seen == WARM_UP + WINDOW {
            at_end = Some(GLOBAL.stats());
            rows.1 = recorder.as_ref().map_or(0, |r| r.decimated().len());
            span.1 = ev.t;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    };
    let mut stats = Stats::default();
    // Through the runner's run function: a flight computer's scenario runs scheduled.
    let (result, _) = spacemanip::commands::flight::run_loop(
        built,
        cl,
        x0,
        &built.options,
        &mut observer,
        &mut stats,
        false,
    );
    assert!(
        matches!(result, Err(Error::Interrupted { .. })),
        "{}: the run ended before the window closed: {result:?}",
        scenario.name
    );
    let (a, b) = match (at_start, at_end) {
        (Some(a), Some(b)) => (a, b),
        _ => panic!(
            "{}: the run stopped after {seen} accepted steps, before the window closed: \
             {result:?} (runaway: {:?})",
            scenario.name,
            monitor.summary().runaway
        ),
    };
    // A warning is recorded once per run, not per step: its message and the list's growth,
    // two allocations for each one first recorded inside the window.
    let warnings = stats
        .warnings
        .iter()
        .filter(|w| w.t >= span.0 && w.t <= span.1)
        .count();
    let allocations = match (record, &recorder) {
        (None, _) => ((b.allocations - a.allocations) + (b.reallocations - a.reallocations))
            .saturating_sub(2 * warnings),
        (Some(_), Some(r)) => {
            assert!(
                r.decimated().len() > 16,
                "{}: too few recorded rows ({}) for the buffer to have grown",
                scenario.name,
                r.decimated().len()
            );
            let copies = (rows.1 - rows.0) * per_copy;
            ((b.allocations - a.allocations) + (b.reallocations - a.reallocations))
                .saturating_sub(copies + 2 * warnings)
        }
        (Some(_), None) => unreachable!(),
    };
    (allocations, stats.steps, stats.guard_checks)
}

fn main() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    // A flight computer at 200 kHz (5 µs, which the paper's stiff loop survives over the
    // window) with noisy sensors and PWM valves with a rise time: samples, applications and
    // valve edges inside the window.
    const FLIGHT: &str = "flight={rate=2e5, delay=2e-6, \
        sensors={base_position_sigma=1e-6, base_rate_sigma=[1e-6, 1e-6], gyro_bias_walk=1e-6, \
        joint_angle_quantum=1e-7, joint_rate_sigma=1e-6}, \
        thrusters={mode=\"on-off\", max_force=5.0, min_on_time=4e-7, carry_remainder=true, \
        rise_time=1e-6}}";
    let integrators: [(&str, &[&str]); 7] = [
        ("rosenbrock", &[]),
        ("dopri5", &["integrator.method=\"dopri5\""]),
        ("rosenbrock, control_dt", &["integrator.control_dt=1e-4"]),
        (
            "rk4",
            &[
                "integrator.method=\"rk4\"",
                "integrator.dt=2e-7",
                "integrator.on_unstable=\"warn\"",
            ],
        ),
        (
            "rk4, control_dt",
            &[
                "integrator.method=\"rk4\"",
                "integrator.dt=2e-7",
                "integrator.control_dt=1e-6",
                "integrator.on_unstable=\"warn\"",
            ],
        ),
        ("rosenbrock, flight", &[FLIGHT]),
        (
            "rk4, flight",
            &[
                "integrator.method=\"rk4\"",
                "integrator.dt=2e-7",
                "integrator.on_unstable=\"warn\"",
                FLIGHT,
            ],
        ),
    ];
    // Computed torque (its LU of Ĵ) on the run-time sized robots, and the recorder.
    let computed_torque: &[&str] =
        &["controller={ kind = \"computed-torque\", kp = 100.0, kd = 20.0 }"];
    let extra: [(&str, &str, &[&str], Option<f64>); 4] = [
        ("paper-urdf", "computed torque", computed_torque, None),
        ("freeflyer-arm3", "computed torque", computed_torque, None),
        ("paper-urdf", "recorder", &[], Some(2e-6)),
        ("freeflyer-arm3", "recorder", &[], Some(2e-6)),
    ];
    let cases = ["paper", "paper-urdf", "freeflyer-arm3", "two-arm-hub"]
        .into_iter()
        .flat_map(|name| integrators.map(|(label, o)| (name, label, o, None)))
        .chain(extra);
    let (mut passed, mut failed) = (0, 0);
    for (name, label, overrides, record) in cases {
        let path = configs.join(format!("{name}.toml"));
        {
            // Without the runaway cut-off: the paper's law under a 10 kHz hold, or on
            // two-arm-hub's on/off valves, runs away within the window (its ‖ė‖ passes the
            // cut-off's rate bound), and the window needs the loop to go on.
            let overrides: Vec<String> = overrides
                .iter()
                .map(|s| s.to_string())
                .chain(["integrator.runaway=inf".to_string()])
                .collect();
            let scenario = Scenario::load(&path, &overrides).expect("the example loads");
            let mut built = scenario
                .build(&base_dir(&path), 0)
                .expect("the example builds");
            // The explicit methods' guards.
            let explicit = label.starts_with("rk4") || label.starts_with("dopri5");
            if explicit {
                built.options.guard.interval = GUARD_INTERVAL;
            }
            let (allocations, steps, guard_checks) = built.closed_loop.visit(Window {
                scenario: &scenario,
                built: &built,
                record,
            });
            if explicit && guard_checks < GUARD_CHECKS {
                failed += 1;
                eprintln!(
                    "{name} ({label}): {guard_checks} guard checks, fewer than {GUARD_CHECKS}: \
                     the window did not cover the guard"
                );
            } else if allocations == 0 {
                passed += 1;
            } else {
                failed += 1;
                eprintln!(
                    "{name} ({label}): {allocations} allocations over {WINDOW} accepted steps \
                     ({steps} steps in all)"
                );
            }
        }
    }
    println!("no_alloc: {passed} passed, {failed} failed");
    if failed > 0 {
        std::process::exit(1);
    }
}
