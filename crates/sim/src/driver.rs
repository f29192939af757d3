//! The one driver of every stepper: [`simulate`] owns the stop times, the zero-order hold
//! of the control, the input's breakpoints, the observers and the cancel flag; a stepper
//! ([`crate::stepper`]) only advances the state.
//!
//! - [`Method::Rk4`]: classic fixed-step RK4, the law evaluated at every stage (continuous
//!   control, as the paper simulates it) or held over a control period (zero-order hold).
//!   Explicit: stable only for `dt ≲ 2.785/|λ_max|`; the [`StabilityGuard`] estimates
//!   `λ_max` from the system's Jacobian and refuses or flags a step outside the stability
//!   region.
//! - [`Method::Rosenbrock`]: the L-stable, stiffly accurate four-stage Rosenbrock–W method
//!   ROS34PW2 with an embedded second-order solution for error control
//!   ([`crate::Ros34pw2`]), stepping exactly onto every stop time, input breakpoint and
//!   control tick, with a Jacobian whose smooth part is a finite difference reused across
//!   steps and whose non-smooth part is analytic at every step
//!   ([`crate::System::analytic_jacobian`]).
//! - [`Method::Dopri5`]: the adaptive explicit Dormand–Prince 5(4) method ([`crate::AdaptiveDopri5`])
//!   for loops that are not stiff (the PD baseline, slow gains), landing on the same bounds;
//!   the stability guard warns where stability rather than accuracy limits its step.
//!
//! Every accepted state is handed to an [`Observer`] with its full observation, which the
//! stepper uses as its first stage (no extra right-hand-side evaluation).

use std::ops::ControlFlow;

use nalgebra::DefaultAllocator;
use nalgebra::allocator::Allocator;

use crate::Error;
use crate::integrator::{Drive, Method};
use crate::stepper::{JacobianPolicy, Stepper};
use crate::system::{Cancel, Observed, Observer, System};

/// What to do when a fixed step lies outside the stability region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum OnUnstable {
    /// Refuse before the run / stop the run with [`Error::Unstable`]. The default.
    #[default]
    Error,
    /// Run on and record a [`Warning`].
    Warn,
    /// Do not check.
    Ignore,
}

/// The stability guard of explicit integrators: the fastest closed-loop mode is estimated
/// from the eigenvalues of a finite-difference Jacobian of `f(t, x)` before the run and
/// every `interval` seconds during it, and compared with RK4's stability region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityGuard {
    /// Policy. By default [`OnUnstable::Error`].
    pub on_unstable: OnUnstable,
    /// Period of the checks during the run `[s]`. By default 0.25 s.
    pub interval: f64,
}

impl Default for StabilityGuard {
    fn default() -> Self {
        Self {
            on_unstable: OnUnstable::Error,
            interval: 0.25,
        }
    }
}

/// A recorded, non-fatal finding of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// Time `[s]`.
    pub t: f64,
    /// What happened.
    pub message: String,
}

/// Run-time settings besides the method.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Options {
    /// Final time `[s]`.
    pub t_end: f64,
    /// Times the adaptive integrator must land on exactly (e.g. the summary's 1, 3, 10 s).
    pub stop_times: Vec<f64>,
    /// Stability guard of the explicit integrators (RK4, DOPRI5).
    pub guard: StabilityGuard,
    /// A flag that stops the run at its next accepted step ([`Error::Interrupted`]).
    pub cancel: Option<Cancel>,
    /// The adaptive method's Jacobian policy. By default [`JacobianPolicy::default`].
    pub jacobian: JacobianPolicy,
}

/// Counters and findings of one run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps (adaptive method).
    pub rejected: u64,
    /// Right-hand-side evaluations, including those for Jacobians and guard checks.
    pub rhs_evaluations: u64,
    /// Finite-difference Jacobians formed.
    pub jacobians: u64,
    /// LU factorisations of the iteration matrix.
    pub factorisations: u64,
    /// Largest spectral-radius estimate `|λ|` of `∂f/∂x` seen by the guard `[1/s]`.
    pub lambda_max: f64,
    /// Smallest stable step of the explicit method (RK4, DOPRI5) implied by the guard's
    /// estimates `[s]` (∞ if not checked).
    pub dt_stable: f64,
    /// Guard checks performed.
    pub guard_checks: u64,
    /// Non-fatal findings.
    pub warnings: Vec<Warning>,
    /// What the loop looked like at a numerical fault and its likely cause
    /// ([`System::diagnose`]); `None` for a run without one.
    pub diagnosis: Option<crate::Diagnosis>,
}

/// Simulates `sys` from `x0` at `t = 0` to `options.t_end`.
///
/// # Errors
/// Invalid settings, numerical faults (with the time and the state), an unstable step
/// under [`OnUnstable::Error`], or [`Error::Interrupted`] if the observer or the cancel
/// flag stops the run.
pub fn simulate<S: System>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    method: &Method,
    options: &Options,
    observer: &mut dyn Observer<S::Observation>,
) -> Result<Stats, Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let mut stats = Stats::default();
    simulate_counting(sys, x0, method, options, observer, &mut stats).map(|()| stats)
}

/// As [`simulate`], with the counters written to `stats` as the run goes, so that they
/// survive a failure (steps and evaluations up to the fault or the interruption).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_counting<S: System>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    method: &Method,
    options: &Options,
    observer: &mut dyn Observer<S::Observation>,
    stats: &mut Stats,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    simulate_with(
        sys,
        x0,
        method,
        options,
        Hold::Period(method.control_dt()),
        observer,
        stats,
    )
}

/// [`simulate_counting`] and [`simulate_scheduled`]: `method` validated, `stats` reset, its
/// stepper driven with the control held by `hold`; a fault's diagnosis completed with the
/// guard's verdict on a fixed step.
fn simulate_with<S: System>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    method: &Method,
    options: &Options,
    hold: Hold<'_, S>,
    observer: &mut dyn Observer<S::Observation>,
    stats: &mut Stats,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    method.validate(options.t_end)?;
    *stats = Stats {
        dt_stable: f64::INFINITY,
        ..Stats::default()
    };
    let run = Run {
        sys,
        x0,
        hold,
        options,
        observer,
        stats: &mut *stats,
    };
    let result = method.drive(sys, options, run);
    // A fixed step the guard found unstable (and was told to let run) explains the fault;
    // a guard told not to check is asked once, at t = 0.
    if let (Err(_), Some(dt)) = (&result, method.fixed_step())
        && stats.diagnosis.is_some()
    {
        let dt_stable = if stats.guard_checks > 0 {
            stats.dt_stable
        } else {
            stable_step_at_start(sys, x0)
        };
        if dt > dt_stable
            && let Some(d) = stats.diagnosis.as_mut()
        {
            d.unstable_step = Some((dt, dt_stable));
            d.classify();
        }
    }
    result
}

/// The stability guard's largest stable RK4 step at `(0, x0)` `[s]` (∞ if it cannot tell):
/// one guard check, by a run of one tiny step under [`OnUnstable::Warn`].
fn stable_step_at_start<S: System>(sys: &S, x0: &nalgebra::OVector<f64, S::Nx>) -> f64
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let probe = Method::rk4(1e-9);
    let options = Options {
        t_end: 1e-9,
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            ..StabilityGuard::default()
        },
        ..Options::default()
    };
    let mut stats = Stats::default();
    let mut ignore = |_: &S::Observation| ControlFlow::Continue(());
    match simulate_counting(sys, x0, &probe, &options, &mut ignore, &mut stats) {
        Ok(()) => stats.dt_stable,
        Err(_) => f64::INFINITY,
    }
}

/// A sampled controller whose held control changes at instants of its own (the flight
/// computer of [`crate::flight`]): its samples, the application of each command, valve
/// edges. The driver lands every step on them (an adaptive stepper exactly; a fixed step
/// must put them on its grid) and lets the schedule update the held control there, before
/// the observation of that instant.
pub trait Schedule<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The first instant after `t` `[s]` at which the held control changes, if any.
    fn next_event(&self, t: f64) -> Option<f64>;

    /// At `t = 0` and at each instant [`Schedule::next_event`] gave: updates `held` (created
    /// the first time) from the true state `x` at `t`.
    ///
    /// # Errors
    /// A numerical fault of the system's evaluation.
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        t: f64,
        reference: &S::Reference,
        x: &nalgebra::OVector<f64, S::Nx>,
        input: &spacemanip_disturbance::Force,
        held: &mut Option<S::Held>,
        stats: &mut Stats,
    ) -> Result<(), Error>;
}

/// As [`simulate_counting`], with the held control set by `schedule` at its own instants
/// instead of a control period (`method`'s `control_dt` must be absent).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_scheduled<S: System>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    method: &Method,
    options: &Options,
    schedule: &mut dyn Schedule<S>,
    observer: &mut dyn Observer<S::Observation>,
    stats: &mut Stats,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    match method.control_dt() {
        None => simulate_with(
            sys,
            x0,
            method,
            options,
            Hold::Scheduled(schedule),
            observer,
            stats,
        ),
        Some(c) => Err(Error::InvalidSetting(crate::InvalidConfig::new(
            "control_dt",
            format!("{c:?}"),
            "absent with a scheduled controller (the schedule holds the control)",
        ))),
    }
}

/// A run of [`drive`] waiting for its stepper: the registry ([`Method::drive`]) hands it the
/// chosen method's.
struct Run<'a, 'h, S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    sys: &'a S,
    x0: &'a nalgebra::OVector<f64, S::Nx>,
    hold: Hold<'h, S>,
    options: &'a Options,
    observer: &'a mut dyn Observer<S::Observation>,
    stats: &'a mut Stats,
}

impl<S: System> Drive<S> for Run<'_, '_, S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    fn drive<St: Stepper<S>>(self, stepper: St) -> Result<(), Error> {
        drive(
            self.sys,
            self.x0,
            stepper,
            self.hold,
            self.options,
            self.observer,
            self.stats,
        )
    }
}

/// Who holds the control: nobody (the law at every stage), a control period, a schedule.
enum Hold<'a, S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    Period(Option<f64>),
    Scheduled(&'a mut dyn Schedule<S>),
}

/// Hands an observation to the observer; then the cancel flag stops the run as a `Break`
/// does (the observers have seen the state the run stops at).
fn observe<O: Observed<D>, D: nalgebra::Dim>(
    observer: &mut dyn Observer<O>,
    obs: &O,
    cancel: Option<&Cancel>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<D>,
{
    let flow = observer.observe(obs);
    if flow.is_break() || cancel.is_some_and(Cancel::is_cancelled) {
        return Err(Error::Interrupted { t: obs.time() });
    }
    Ok(())
}

/// The driver loop: at each accepted time, the step's end bound (the next stop time, input
/// breakpoint or control tick), the held control when a control period begins, the
/// observation, the stepper's checks, the observer, then one step.
fn drive<S: System, St: Stepper<S>>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    stepper: St,
    hold: Hold<'_, S>,
    options: &Options,
    observer: &mut dyn Observer<S::Observation>,
    stats: &mut Stats,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let mut ws = sys.workspace();
    let mut obs = sys.observation();
    let result = drive_from(
        sys, x0, stepper, hold, options, observer, stats, &mut ws, &mut obs,
    );
    // An observer's stop (not the cancel flag): the observer judged the run (e.g. the
    // monitor's runaway cut-off), and the loop is read at the state it stopped at for the
    // likely cause, as at a numerical fault.
    if matches!(result, Err(Error::Interrupted { .. }))
        && !options.cancel.as_ref().is_some_and(Cancel::is_cancelled)
    {
        stats.diagnosis = sys.diagnose(&mut ws, obs.time(), obs.state());
    }
    // A numerical fault: its state reported as (q, v, z), and the loop read there (or, if
    // it cannot be evaluated, at the last accepted state) for the likely cause.
    result.map_err(|mut e| {
        let t = e.time().unwrap_or(0.0);
        if let Some(state) = e.state_mut() {
            let x = nalgebra::OVector::<f64, S::Nx>::from_iterator_generic(
                sys.nx(),
                nalgebra::U1,
                state.iter().copied(),
            );
            stats.diagnosis = sys
                .diagnose(&mut ws, t, &x)
                .or_else(|| sys.diagnose(&mut ws, obs.time(), obs.state()));
            *state = sys.reported_state(&ws, state);
        }
        e
    })
}

/// [`drive`]'s loop, in the workspace and observation buffers `ws` and `obs`.
#[allow(clippy::too_many_arguments)]
fn drive_from<S: System, St: Stepper<S>>(
    sys: &S,
    x0: &nalgebra::OVector<f64, S::Nx>,
    mut stepper: St,
    mut hold: Hold<'_, S>,
    options: &Options,
    observer: &mut dyn Observer<S::Observation>,
    stats: &mut Stats,
    ws: &mut S::Workspace,
    obs: &mut S::Observation,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    let t_end = options.t_end;
    let mut stops: Vec<f64> = options
        .stop_times
        .iter()
        .copied()
        .filter(|&t| t > 0.0 && t < t_end)
        .collect();
    stops.push(t_end);
    stops.sort_by(f64::total_cmp);
    let mut next_stop = 0usize;
    let mut t = 0.0;
    let mut x = x0.clone();
    let mut reference = sys.reference(0.0);
    let mut held: Option<S::Held> = None;
    let mut next_hold = 0.0;
    let mut t_prev_event = 0.0;
    let heeds_bound = stepper.heeds_bound();
    loop {
        // Where this step must end: the next stop time, input breakpoint or control tick.
        while next_stop < stops.len() && stops[next_stop] <= t * (1.0 + 1e-12) {
            next_stop += 1;
        }
        let mut bound = stops.get(next_stop).copied().unwrap_or(t_end);
        if heeds_bound && let Some(b) = sys.next_breakpoint(t) {
            bound = bound.min(b);
        }
        let input = sys.input_at(t);
        if let Hold::Scheduled(schedule) = &mut hold {
            // An event within 1e-9 of the gap since the last one (and the rounding of `t`)
            // is this instant: a fixed step's grid `k dt` and the schedule's own `k T + d`
            // round differently.
            if t >= next_hold - (1e-9 * (next_hold - t_prev_event) + 1e-13 * next_hold) {
                schedule.update(sys, ws, t, &reference, &x, &input, &mut held, stats)?;
                t_prev_event = t;
                next_hold = schedule.next_event(t).unwrap_or(f64::INFINITY);
            }
            bound = bound.min(next_hold);
        } else if let Hold::Period(Some(c)) = hold {
            if t >= next_hold - 1e-9 * c {
                sys.observe(ws, t, &reference, &x, &input, None, false, obs)?;
                stats.rhs_evaluations += 1;
                match held.as_mut() {
                    Some(h) => sys.hold_into(obs, h),
                    None => held = Some(sys.hold(obs)),
                }
                next_hold = ((t / c + 1e-9).floor() + 1.0) * c;
            }
            bound = bound.min(next_hold);
        }
        let hd = held.as_ref();
        sys.observe(
            ws,
            t,
            &reference,
            &x,
            &input,
            hd,
            stepper.wants_analytic_jacobian(),
            obs,
        )?;
        stats.rhs_evaluations += 1;
        stepper.check(sys, ws, obs, hd, stats)?;
        observe(observer, obs, options.cancel.as_ref())?;
        if t >= t_end * (1.0 - 1e-12) {
            return Ok(());
        }
        let step = stepper.step(sys, ws, obs, hd, bound, &mut reference, &mut x, stats)?;
        t = step.t;
        if !step.reference_ready {
            sys.reference_into(t, &mut reference);
        }
        sys.recenter(ws, &mut x);
    }
}
