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
//! - [`Method::Dopri5`]: the adaptive explicit Dormand–Prince 5(4) method ([`crate::Dopri5`])
//!   for loops that are not stiff (the PD baseline, slow gains), landing on the same bounds;
//!   the stability guard warns where stability rather than accuracy limits its step.
//!
//! Every accepted state is handed to an [`Observer`] with its full observation, which the
//! stepper uses as its first stage (no extra right-hand-side evaluation).

use std::ops::ControlFlow;

use nalgebra::DefaultAllocator;
use nalgebra::allocator::Allocator;

use crate::Error;
use crate::stepper::{Adaptive, Dopri5, FixedRk4, JacobianPolicy, Stepper};
use crate::system::{Cancel, Observed, Observer, System};

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Fixed-step RK4 with step `dt` `[s]`; `control_dt` `[s]`, if given, holds the law's
    /// output over that period (zero-order hold), else the law is evaluated at every stage.
    Rk4 {
        /// Step `[s]`.
        dt: f64,
        /// Zero-order-hold period of the controller `[s]`.
        control_dt: Option<f64>,
    },
    /// Adaptive ROS34PW2 Rosenbrock–W with error control.
    Rosenbrock {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (same units as the state).
        atol: f64,
        /// Largest step `[s]`.
        h_max: f64,
        /// Zero-order-hold period of the controller `[s]`, if any.
        control_dt: Option<f64>,
        /// Recompute the Jacobian after this many accepted steps (and after rejections as
        /// [`Options::jacobian`] says).
        jacobian_reuse: u32,
    },
    /// Adaptive explicit Dormand–Prince 5(4) with error control, for loops that are not
    /// stiff.
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (same units as the state).
        atol: f64,
        /// Largest step `[s]`.
        h_max: f64,
        /// Zero-order-hold period of the controller `[s]`, if any.
        control_dt: Option<f64>,
    },
}

impl Method {
    /// Default relative tolerance of [`Method::rosenbrock_default`]. With
    /// [`Method::ROSENBROCK_ATOL`], measured against RK4 at `dt = 2e-6` s on the 25 s paper
    /// scenario, `‖e‖` at 1, 3, 10, 25 s is within 1 % for both `examples/paper.rs` (model
    /// error seed 1, force seed 2: within 0.15 %) and `configs/paper.toml` (seed 1: within
    /// 0.84 %, at `‖e‖(25 s) = 2.9e-9` m); `1e-5`/`1e-9` keeps the latter within 0.2 % (the
    /// figures of `spacemanip converge`, docs/results.md). Over 200 Monte Carlo realisations,
    /// against runs at `1e-6`/`1e-10`: the largest `‖e‖` after 3 s within 0.68 %, `‖e‖(25 s)`
    /// within 2.8 % in 95 % of them (a single instant, often in a dip of `‖e‖(t)`).
    pub const ROSENBROCK_RTOL: f64 = 1e-4;
    /// Default absolute tolerance of [`Method::rosenbrock_default`] (same units as the
    /// state; it governs the small `q̇` and `z`). See [`Method::ROSENBROCK_RTOL`].
    pub const ROSENBROCK_ATOL: f64 = 1e-8;

    /// Default largest step of [`Method::rosenbrock`] `[s]`: the default force grid `h_F`.
    pub const ROSENBROCK_H_MAX: f64 = 1e-3;
    /// Default Jacobian refresh period of [`Method::rosenbrock`] (accepted steps).
    pub const ROSENBROCK_JACOBIAN_REUSE: u32 = 100;

    /// The adaptive method with the given tolerances and the defaults for the rest:
    /// `h_max = 1e-3` s (the default force grid `h_F`; steps never cross a cell boundary
    /// anyway), no zero-order hold, and a Jacobian refreshed every 100 accepted steps (and
    /// after rejections as [`Options::jacobian`] says; the W-method keeps its order with a
    /// stale Jacobian).
    pub const fn rosenbrock(rtol: f64, atol: f64) -> Self {
        Self::Rosenbrock {
            rtol,
            atol,
            h_max: Self::ROSENBROCK_H_MAX,
            control_dt: None,
            jacobian_reuse: Self::ROSENBROCK_JACOBIAN_REUSE,
        }
    }

    /// [`Method::rosenbrock`] at [`Method::ROSENBROCK_RTOL`], [`Method::ROSENBROCK_ATOL`].
    pub const fn rosenbrock_default() -> Self {
        Self::rosenbrock(Self::ROSENBROCK_RTOL, Self::ROSENBROCK_ATOL)
    }

    /// Short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Rk4 { .. } => "rk4",
            Self::Rosenbrock { .. } => "ros34pw2",
            Self::Dopri5 { .. } => "dopri5",
        }
    }

    /// Checks the settings for a run to `t_end` (the ranges of
    /// [`crate::IntegratorConfig::validate`], which checks every field of a configuration
    /// whatever its method).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] naming the setting.
    pub fn validate(&self, t_end: f64) -> Result<(), Error> {
        let bad = |name, value: f64, expected: String| {
            Err(Error::InvalidSetting {
                name,
                value,
                expected,
            })
        };
        if !(t_end.is_finite() && t_end > 0.0) {
            return bad("t_end", t_end, "a finite time > 0 [s]".into());
        }
        let within = format!("<= t_end = {t_end:?} [s]");
        // The settings of an adaptive method's error control.
        let adaptive = |rtol: f64, atol: f64, h_max: f64| {
            for (name, v) in [("rtol", rtol), ("atol", atol)] {
                if !(v.is_finite() && v > 0.0 && v < 1.0) {
                    return bad(name, v, "a tolerance in (0, 1)".into());
                }
            }
            if !(h_max.is_finite() && h_max > 0.0) {
                return bad("h_max", h_max, "a finite step > 0 [s]".into());
            }
            Ok(())
        };
        let cdt = match *self {
            Self::Rk4 { dt, control_dt } => {
                if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
                    return bad("dt", dt, format!("0 < dt {within}"));
                }
                control_dt
            }
            Self::Rosenbrock {
                rtol,
                atol,
                h_max,
                control_dt,
                jacobian_reuse,
            } => {
                adaptive(rtol, atol, h_max)?;
                if jacobian_reuse == 0 {
                    return bad("jacobian_reuse", 0.0, "an integer >= 1".into());
                }
                control_dt
            }
            Self::Dopri5 {
                rtol,
                atol,
                h_max,
                control_dt,
            } => {
                adaptive(rtol, atol, h_max)?;
                control_dt
            }
        };
        if let Some(c) = cdt
            && !(c.is_finite() && c > 0.0 && c <= t_end)
        {
            return bad("control_dt", c, format!("0 < control_dt {within}"));
        }
        Ok(())
    }
}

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
    let control_dt = match *method {
        Method::Rk4 { control_dt, .. }
        | Method::Rosenbrock { control_dt, .. }
        | Method::Dopri5 { control_dt, .. } => control_dt,
    };
    simulate_with(
        sys,
        x0,
        method,
        options,
        Hold::Period(control_dt),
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
    let result = match *method {
        Method::Rk4 { dt, .. } => drive(
            sys,
            x0,
            FixedRk4::new(sys, dt, options.t_end, options.guard),
            hold,
            options,
            observer,
            stats,
        ),
        Method::Rosenbrock {
            rtol,
            atol,
            h_max,
            jacobian_reuse,
            ..
        } => drive(
            sys,
            x0,
            Adaptive::<S, S::Solver>::new(sys, rtol, atol, h_max, jacobian_reuse, options.t_end)
                .with_policy(options.jacobian),
            hold,
            options,
            observer,
            stats,
        ),
        Method::Dopri5 {
            rtol, atol, h_max, ..
        } => drive(
            sys,
            x0,
            Dopri5::new(sys, rtol, atol, h_max, options.t_end, options.guard),
            hold,
            options,
            observer,
            stats,
        ),
    };
    // A fixed step the guard found unstable (and was told to let run) explains the fault;
    // a guard told not to check is asked once, at t = 0.
    if let (Err(_), Method::Rk4 { dt, .. }) = (&result, method)
        && stats.diagnosis.is_some()
    {
        let dt_stable = if stats.guard_checks > 0 {
            stats.dt_stable
        } else {
            stable_step_at_start(sys, x0)
        };
        if *dt > dt_stable
            && let Some(d) = stats.diagnosis.as_mut()
        {
            d.unstable_step = Some((*dt, dt_stable));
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
    let probe = Method::Rk4 {
        dt: 1e-9,
        control_dt: None,
    };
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
    match *method {
        Method::Rk4 {
            control_dt: None, ..
        }
        | Method::Rosenbrock {
            control_dt: None, ..
        }
        | Method::Dopri5 {
            control_dt: None, ..
        } => simulate_with(
            sys,
            x0,
            method,
            options,
            Hold::Scheduled(schedule),
            observer,
            stats,
        ),
        _ => Err(Error::InvalidSetting {
            name: "control_dt",
            value: f64::NAN,
            expected: "absent with a scheduled controller (the schedule holds the control)".into(),
        }),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The names reports and `summary.json` use.
    #[test]
    fn methods_are_named_for_reports() {
        let rk4 = Method::Rk4 {
            dt: 1e-4,
            control_dt: None,
        };
        assert_eq!(rk4.name(), "rk4");
        assert_eq!(Method::rosenbrock_default().name(), "ros34pw2");
    }

    /// Each refusal names its setting; the edges of each range are where its doc puts them.
    #[test]
    fn settings_are_validated_by_name() {
        let refused = |m: Method, t_end: f64| match m.validate(t_end) {
            Err(Error::InvalidSetting { name, .. }) => name,
            other => panic!("{m:?} at t_end = {t_end}: {other:?}"),
        };
        let rk4 = |dt, control_dt| Method::Rk4 { dt, control_dt };
        assert_eq!(rk4(1e-3, None).validate(1.0), Ok(()));
        assert_eq!(rk4(1.0, Some(1.0)).validate(1.0), Ok(()));
        for t_end in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            assert_eq!(refused(rk4(1e-3, None), t_end), "t_end");
        }
        for dt in [0.0, -1e-3, 1.5, f64::NAN] {
            assert_eq!(refused(rk4(dt, None), 1.0), "dt");
        }
        for c in [0.0, 1.5, f64::INFINITY] {
            assert_eq!(refused(rk4(1e-3, Some(c)), 1.0), "control_dt");
        }
        let ros = |rtol, atol, h_max, jacobian_reuse, control_dt| Method::Rosenbrock {
            rtol,
            atol,
            h_max,
            control_dt,
            jacobian_reuse,
        };
        assert_eq!(ros(1e-4, 1e-8, 1e-3, 1, Some(0.5)).validate(1.0), Ok(()));
        // h_max may exceed t_end (the last step is cut short).
        assert_eq!(ros(1e-4, 1e-8, 5.0, 1, None).validate(1.0), Ok(()));
        for v in [0.0, 1.0, -1e-4, f64::NAN] {
            assert_eq!(refused(ros(v, 1e-8, 1e-3, 1, None), 1.0), "rtol");
            assert_eq!(refused(ros(1e-4, v, 1e-3, 1, None), 1.0), "atol");
        }
        for h in [0.0, -1.0, f64::INFINITY] {
            assert_eq!(refused(ros(1e-4, 1e-8, h, 1, None), 1.0), "h_max");
        }
        assert_eq!(
            refused(ros(1e-4, 1e-8, 1e-3, 0, None), 1.0),
            "jacobian_reuse"
        );
        assert_eq!(
            refused(ros(1e-4, 1e-8, 1e-3, 1, Some(2.0)), 1.0),
            "control_dt"
        );
    }
}
