//! One run of a sweep, observed on the common grid.

use std::ops::ControlFlow;
use std::path::Path;

use nalgebra::{DefaultAllocator, DimMin, DimMul, U3};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::{Built, LoopVisitor, Scenario};
use spacemanip_scenario::seeds::{Stream, stream_seed};
use spacemanip_sim::{
    Cancel, ClosedLoop, Eval, LoopState, LoopStorage, Monitor, Observer, Options, Trajectory,
};

use super::plan::{Redraw, grid_times};
use super::rows::RunRow;
use crate::claims::{Claims, RunEnd};
use crate::flight::run_loop;
use crate::run::e_norm_at;

/// Observer keeping `log10 ‖e‖` at the first accepted time at or after each grid time.
struct GridObserver {
    times: Vec<f64>,
    next: usize,
    values: Vec<f64>,
}

impl GridObserver {
    /// An accepted `(t, ‖e‖)`.
    fn observe(&mut self, t: f64, e_norm: f64) -> ControlFlow<()> {
        while self.next < self.times.len() && t >= self.times[self.next] * (1.0 - 1e-12) {
            self.values.push(e_norm.max(1e-300).log10());
            self.next += 1;
        }
        ControlFlow::Continue(())
    }
}

/// A sweep's run of the loop: the monitor and the grid observe it; gives the run's result
/// and, with a flight computer, its propellant `[kg]`.
struct Sweep<'a> {
    built: &'a Built,
    options: &'a Options,
    monitor: &'a mut Monitor,
    grid: &'a mut GridObserver,
}

impl LoopVisitor for Sweep<'_> {
    type Output = (Result<(), spacemanip_sim::Error>, Option<f64>);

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
        let Self {
            built,
            options,
            monitor,
            grid,
        } = self;
        let mut both = |ev: &Eval<P>| -> ControlFlow<()> {
            monitor.observe(ev)?;
            grid.observe(ev.t, ev.e_norm())
        };
        let mut stats = spacemanip_sim::Stats::default();
        let (result, computer) = run_loop(built, cl, x0, options, &mut both, &mut stats, false);
        let t = monitor.t_final();
        (result, computer.map(|c| c.propellant_until(t).iter().sum()))
    }
}

/// Runs run `run` of the Monte Carlo.
pub(super) fn one_run(
    scenario: &Scenario,
    base: &Path,
    redraw: Redraw,
    run: u64,
    cancel: &Cancel,
) -> Result<RunRow, InputError> {
    let draws = redraw.draws(run);
    let mut monitor = crate::run::monitor_for(scenario);
    monitor.reserve(crate::run::steps_at_least(
        &scenario.integrator.method(),
        scenario.integrator.t_end,
    ));
    let times = grid_times(scenario.integrator.t_end);
    let mut grid = GridObserver {
        values: Vec::with_capacity(times.len()),
        times,
        next: 0,
    };
    let start = std::time::Instant::now();
    // A run not started when the sweep is interrupted is not built either: its draws (a
    // long force grid) would delay the stop by their cost, once per remaining run.
    let (result, propellant_kg) = if cancel.is_cancelled() {
        (Err(spacemanip_sim::Error::Interrupted { t: 0.0 }), None)
    } else {
        let built = scenario.build_draws(base, draws)?;
        let options = Options {
            cancel: Some(cancel.clone()),
            ..built.options.clone()
        };
        built.closed_loop.visit(Sweep {
            built: &built,
            options: &options,
            monitor: &mut monitor,
            grid: &mut grid,
        })
    };
    let wall_s = start.elapsed().as_secs_f64();
    let result = monitor.result(result);
    let s = monitor.summary();
    let end = RunEnd::of(result.as_ref().err(), &s);
    let mut values = grid.values;
    values.resize(grid.times.len(), f64::NAN);
    let ok = result.is_ok();
    let claims = Claims::evaluate(&s, end);
    Ok(RunRow {
        run,
        force_seed: stream_seed(scenario.seed, draws.force, Stream::Force),
        uncertainty_seed: stream_seed(scenario.seed, draws.uncertainty, Stream::Uncertainty),
        status: end.status().into(),
        error: result
            .as_ref()
            .err()
            .map(ToString::to_string)
            .unwrap_or_default(),
        e_norm_max_after_3s: match (ok, s.e_norm_max_after_settle) {
            (true, Some(e)) => e,
            _ => f64::NAN,
        },
        e_norm_initial: if s.observations > 0 {
            s.e_norm_initial
        } else {
            f64::NAN
        },
        e_norm_at: scenario
            .checkpoints()
            .iter()
            .map(|&t| e_norm_at(&s, t).unwrap_or(f64::NAN))
            .collect(),
        thrust_min: s.thrust_min,
        thrust_max: s.thrust_max,
        joint_torque_absmax: s.joint_torque_absmax,
        tracking: claims.tracking,
        thrust: claims.thrust,
        wall_s,
        propellant_kg,
        grid: values,
    })
}
