//! Integrators of the closed loop and the stability guard.
//!
//! - [`Method::Rk4`]: classic fixed-step RK4, the law evaluated at every stage
//!   (continuous-time control, as the paper simulates it) or held over a control period
//!   (zero-order hold). Explicit: stable only for `dt ≲ 2.785/|λ_max|`; the
//!   [`StabilityGuard`] estimates `λ_max` from the closed loop's Jacobian and refuses or
//!   flags a step outside the stability region.
//! - [`Method::Rosenbrock`]: the L-stable, stiffly accurate four-stage Rosenbrock–W method
//!   ROS34PW2 (Rang & Angermann 2005, order 3 for any Jacobian approximation) with an
//!   embedded second-order solution for error control ([`Ros34pw2`]). It steps exactly
//!   onto every breakpoint of the force grid and of the control grid, so the
//!   piecewise-constant inputs never jump inside a step, splitting a cell into `n` equal
//!   steps; it filters its error estimate through `(I − γhW)⁻¹`, so that the fast
//!   transient after each force jump (which the L-stable solution damps) does not drive
//!   the step size. Its `W` is the smooth part of the Jacobian by finite differences,
//!   reused across steps, plus the non-smooth part — the cusps of `sig(·)^α` in `ż` and in
//!   the bound `W` of (14) — analytic at every step ([`ClosedLoop::evaluate_with_cusp`]), and
//!   its 18×18 iteration matrix is solved as one 6×6 system ([`KinematicLu`]).
//!
//! Every accepted state is handed to an [`Observer`] together with its full [`Eval`], which
//! the integrator computes anyway as its first stage (no extra right-hand-side evaluation).

use std::ops::ControlFlow;

use nalgebra::{SMatrix, SVector};

use crate::Error;
use crate::Trajectory;
use crate::closed_loop::{ClosedLoop, CuspJacobian, Eval, Held, STATE_DIM, State};

type Jac = SMatrix<f64, STATE_DIM, STATE_DIM>;
type State6 = SVector<f64, 6>;

/// Real-axis stability limit of classic RK4: `|R(z)| ≤ 1` for `z ∈ [−2.785, 0]`.
pub const RK4_REAL_STABILITY_LIMIT: f64 = 2.785_293_563_405_282;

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
        /// Recompute the Jacobian after this many accepted steps (and after a rejection).
        jacobian_reuse: u32,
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
    /// after a rejection; the W-method keeps its order with a stale Jacobian).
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
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] naming the setting.
    pub fn validate(&self, t_end: f64) -> Result<(), Error> {
        let bad = |name, value, expected| {
            Err(Error::InvalidSetting {
                name,
                value,
                expected,
            })
        };
        if !(t_end.is_finite() && t_end > 0.0) {
            return bad("t_end", t_end, "a finite time > 0 [s]");
        }
        let cdt = match *self {
            Self::Rk4 { dt, control_dt } => {
                if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
                    return bad("dt", dt, "0 < dt <= t_end [s]");
                }
                control_dt
            }
            Self::Rosenbrock {
                rtol,
                atol,
                h_max,
                control_dt,
                ..
            } => {
                if !(rtol.is_finite() && rtol > 0.0) {
                    return bad("rtol", rtol, "a finite tolerance > 0");
                }
                if !(atol.is_finite() && atol > 0.0) {
                    return bad("atol", atol, "a finite tolerance > 0");
                }
                if !(h_max.is_finite() && h_max > 0.0) {
                    return bad("h_max", h_max, "a finite step > 0 [s]");
                }
                control_dt
            }
        };
        if let Some(c) = cdt
            && !(c.is_finite() && c > 0.0)
        {
            return bad("control_dt", c, "a finite period > 0 [s]");
        }
        Ok(())
    }
}

/// What to do when a fixed step lies outside the stability region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
    /// Stability guard of the explicit integrator.
    pub guard: StabilityGuard,
}

/// Receives every accepted state, in time order, starting with `t = 0`.
pub trait Observer {
    /// Called with the full evaluation at each accepted time; `Break` stops the run with
    /// [`Error::Interrupted`].
    fn observe(&mut self, ev: &Eval) -> ControlFlow<()>;
}

impl<F: FnMut(&Eval) -> ControlFlow<()>> Observer for F {
    fn observe(&mut self, ev: &Eval) -> ControlFlow<()> {
        self(ev)
    }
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
    /// Smallest stable RK4 step implied by the guard's estimates `[s]` (∞ if not checked).
    pub dt_stable: f64,
    /// Guard checks performed.
    pub guard_checks: u64,
    /// Non-fatal findings.
    pub warnings: Vec<Warning>,
}

/// The force over `(t0, t1)`, or `None` if it jumps inside.
fn force_on(cl: &ClosedLoop, t0: f64, t1: f64) -> Option<[f64; 2]> {
    cl.force.on_interval(t0, t1)
}

/// Forward-difference Jacobian `∂f/∂x` at `(t, x)` given `f0 = f(t, x)`; with
/// `bound_rate`, of [`ClosedLoop::rhs_fixed_bound_rate`] instead (the smooth part).
#[allow(clippy::too_many_arguments)]
fn fd_jacobian(
    cl: &ClosedLoop,
    t: f64,
    x: &State,
    f0: &State,
    force: [f64; 2],
    held: Option<&Held>,
    bound_rate: Option<&State6>,
    stats: &mut Stats,
) -> Result<Jac, Error> {
    let mut jac = Jac::zeros();
    for j in 0..STATE_DIM {
        let delta = 1e-8 * x[j].abs().max(1e-3);
        let mut xp = *x;
        xp[j] += delta;
        let fp = match bound_rate {
            Some(z) => cl.rhs_fixed_bound_rate(t, &xp, force, held, z)?,
            None => cl.rhs(t, &xp, force, held)?,
        };
        stats.rhs_evaluations += 1;
        jac.set_column(j, &((fp - f0) / delta));
    }
    stats.jacobians += 1;
    Ok(jac)
}

/// The smooth part of the Jacobian `∂f/∂x` and of the time derivative `∂f/∂t` (force held)
/// by forward differences of [`ClosedLoop::rhs_fixed_bound_rate`], the `ż` inside `W` held
/// at its value in `ev` (for a baseline, of the plain right-hand side).
fn fd_jacobian_t(
    cl: &ClosedLoop,
    ev: &Eval,
    force: [f64; 2],
    held: Option<&Held>,
    stats: &mut Stats,
) -> Result<(Jac, State), Error> {
    let (t, x, f0) = (ev.t, &ev.x, &ev.x_dot);
    let z_dot: State6 = ev.x_dot.fixed_rows::<6>(12).into();
    let jac = fd_jacobian(cl, t, x, f0, force, held, Some(&z_dot), stats)?;
    let dt = 1e-7 * t.abs().max(1.0);
    let f_t = (cl.rhs_fixed_bound_rate(t + dt, x, force, held, &z_dot)? - f0) / dt;
    stats.rhs_evaluations += 1;
    Ok((jac, f_t))
}

/// `|R(z)|` of classic RK4, `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`.
fn rk4_amplification(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

/// Largest `h` such that `|R(hλ)| ≤ 1` for every eigenvalue `λ` that the integrator must
/// damp (`Re λ < 0`, `|λ|` above a millionth of the spectral radius). Returns
/// `(spectral radius, h_max)`.
fn rk4_stable_step(jac: &Jac) -> (f64, f64) {
    let eig = jac.complex_eigenvalues();
    let rho = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let mut h_max = f64::INFINITY;
    for l in eig.iter().filter(|l| l.re < 0.0 && l.norm() > 1e-6 * rho) {
        // |R(hλ)| ≤ 1 holds on [0, h*] and fails just after: bisection for h*.
        let (mut lo, mut hi) = (0.0, 3.0 / l.norm());
        if rk4_amplification(l * hi) <= 1.0 {
            continue;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if rk4_amplification(l * mid) <= 1.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        h_max = h_max.min(lo);
    }
    (rho, h_max)
}

/// Runs the stability guard at `(t, x)`; returns an error if the policy says so.
fn guard_check(
    cl: &ClosedLoop,
    ev: &Eval,
    dt: f64,
    held: Option<&Held>,
    guard: &StabilityGuard,
    stats: &mut Stats,
) -> Result<(), Error> {
    if guard.on_unstable == OnUnstable::Ignore {
        return Ok(());
    }
    let jac = fd_jacobian(cl, ev.t, &ev.x, &ev.x_dot, ev.force, held, None, stats)?;
    let (rho, h_max) = rk4_stable_step(&jac);
    stats.guard_checks += 1;
    stats.lambda_max = stats.lambda_max.max(rho);
    stats.dt_stable = stats.dt_stable.min(h_max);
    if dt > h_max {
        let err = Error::Unstable {
            method: "rk4",
            dt,
            lambda: rho,
            dt_max: h_max,
            t: ev.t,
        };
        match guard.on_unstable {
            OnUnstable::Error => return Err(err),
            OnUnstable::Warn => {
                if stats
                    .warnings
                    .iter()
                    .all(|w| !w.message.starts_with("step dt"))
                {
                    stats.warnings.push(Warning {
                        t: ev.t,
                        message: err.to_string(),
                    });
                }
            }
            OnUnstable::Ignore => {}
        }
    }
    Ok(())
}

/// Simulates the closed loop from `x0` at `t = 0` to `options.t_end`.
///
/// # Errors
/// Invalid settings, numerical faults (with the time and the state), an unstable step
/// under [`OnUnstable::Error`], or [`Error::Interrupted`] if the observer stops the run.
pub fn simulate(
    cl: &ClosedLoop,
    x0: &State,
    method: &Method,
    options: &Options,
    observer: &mut dyn Observer,
) -> Result<Stats, Error> {
    let mut stats = Stats::default();
    simulate_counting(cl, x0, method, options, observer, &mut stats).map(|()| stats)
}

/// As [`simulate`], with the counters written to `stats` as the run goes, so that they
/// survive a failure (steps and evaluations up to the fault or the interruption).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_counting(
    cl: &ClosedLoop,
    x0: &State,
    method: &Method,
    options: &Options,
    observer: &mut dyn Observer,
    stats: &mut Stats,
) -> Result<(), Error> {
    method.validate(options.t_end)?;
    *stats = Stats {
        dt_stable: f64::INFINITY,
        ..Stats::default()
    };
    match *method {
        Method::Rk4 { dt, control_dt } => rk4(cl, x0, dt, control_dt, options, observer, stats),
        Method::Rosenbrock {
            rtol,
            atol,
            h_max,
            control_dt,
            jacobian_reuse,
        } => {
            let settings = RosSettings {
                rtol,
                atol,
                h_max,
                control_dt,
                jacobian_reuse: jacobian_reuse.max(1),
            };
            ros2(cl, x0, &settings, options, observer, stats)
        }
    }
}

/// The zero-order-held law output at `(t, x)`.
fn hold_at(cl: &ClosedLoop, t: f64, x: &State, force: [f64; 2]) -> Result<Held, Error> {
    let ev = cl.evaluate(t, x, force, None)?;
    Ok(Held {
        u: ev.u,
        v_cmd: ev.v_cmd,
    })
}

fn observe(observer: &mut dyn Observer, ev: &Eval) -> Result<(), Error> {
    match observer.observe(ev) {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(Error::Interrupted { t: ev.t }),
    }
}

fn rk4(
    cl: &ClosedLoop,
    x0: &State,
    dt: f64,
    control_dt: Option<f64>,
    options: &Options,
    observer: &mut dyn Observer,
    stats: &mut Stats,
) -> Result<(), Error> {
    let t_end = options.t_end;
    // Steps at t_k = k dt (no accumulated rounding); the last one may be shorter.
    let n = (t_end / dt - 1e-9).ceil().max(1.0) as u64;
    let mut x = *x0;
    let mut held: Option<Held> = None;
    let mut next_hold = 0.0;
    let mut next_guard = 0.0;
    // The trajectory at a step's end is the next step's start: sampled once.
    let mut reference = cl.trajectory.eval(0.0);
    for k in 0..n {
        let t = k as f64 * dt;
        let t1 = ((k + 1) as f64 * dt).min(t_end);
        let h = t1 - t;
        let steady = force_on(cl, t, t1);
        let f_at = |s: f64| steady.unwrap_or_else(|| cl.force.at(s));
        if let Some(c) = control_dt
            && t >= next_hold - 1e-12 * c
        {
            held = Some(hold_at(cl, t, &x, f_at(t))?);
            stats.rhs_evaluations += 1;
            next_hold = ((t / c + 1e-9).floor() + 1.0) * c;
        }
        let hd = held.as_ref();
        // Borrowed from the result, not moved out of it: an `Eval` is a kilobyte.
        let evaluated = cl.evaluate_at(t, &reference, &x, f_at(t), hd);
        let ev = match &evaluated {
            Ok(ev) => ev,
            Err(_) => return evaluated.map(drop),
        };
        stats.rhs_evaluations += 4;
        if t >= next_guard {
            guard_check(cl, ev, dt, hd, &options.guard, stats)?;
            next_guard += options.guard.interval;
        }
        observe(observer, ev)?;
        let k1 = ev.x_dot;
        let (t_mid, f_mid) = (t + 0.5 * h, f_at(t + 0.5 * h));
        let mid = cl.trajectory.eval(t_mid);
        let k2 = cl.rhs_at(t_mid, &mid, &(x + k1 * (0.5 * h)), f_mid, hd)?;
        let k3 = cl.rhs_at(t_mid, &mid, &(x + k2 * (0.5 * h)), f_mid, hd)?;
        reference = cl.trajectory.eval(t1);
        // The last stage sits on t1: with a steady force it uses the cell's value.
        let k4 = cl.rhs_at(
            t1,
            &reference,
            &(x + k3 * h),
            steady.unwrap_or_else(|| cl.force.at(t1)),
            hd,
        )?;
        x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        stats.steps += 1;
    }
    let ev = cl.evaluate(t_end, &x, cl.force.at(t_end), held.as_ref())?;
    stats.rhs_evaluations += 1;
    observe(observer, &ev)
}

struct RosSettings {
    rtol: f64,
    atol: f64,
    h_max: f64,
    control_dt: Option<f64>,
    jacobian_reuse: u32,
}

/// ROS34PW2 (Rang & Angermann 2005): four stages, order 3, embedded order 2, L-stable,
/// stiffly accurate, a W-method (order kept with an approximate Jacobian). In the form
/// `(I − γhW) k_i = h f(t + c_i h, x + Σ a_ij k_j) + hW Σ g_ij k_j + γ_i h² f_t`,
/// `x₁ = x + Σ b_i k_i`, error estimate `Σ (b_i − b̂_i) k_i`.
const W_GAMMA: f64 = 4.358_665_215_084_590_0e-1;
const W_A: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [8.717_330_430_169_180_1e-1, 0.0, 0.0],
    [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0],
    [0.0, 0.0, 1.0],
];
const W_G: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-8.717_330_430_169_180_1e-1, 0.0, 0.0],
    [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, 0.0],
    [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        5.452_602_553_351_021_4e-1,
    ],
];
const W_B: [f64; 4] = [
    2.421_238_070_609_534_6e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102_0,
    4.358_665_215_084_590_0e-1,
];
const W_BHAT: [f64; 4] = [
    3.781_090_314_581_936_9e-1,
    -9.604_229_221_242_317_8e-2,
    0.5,
    2.179_332_607_542_295_0e-1,
];

/// The coefficients of the matrix-vector-free form of ROS34PW2 (Hairer & Wanner, *Solving
/// ODEs II*, IV.7): with `u_i = Σ_{j≤i} Γ_ij k_j`, `Γ = γI + (g_ij)`, a stage reads
/// `(I/(γh) − W) u_i = f(t + c_i h, x + Σ_j α̃_ij u_j) + Σ_j (μ_ij/h) u_j + γ_i h f_t`,
/// so that no product with `W` is formed; `x₁ = x + Σ m_i u_i` and the embedded error is
/// `Σ ê_i u_i`.
struct Transformed {
    /// `α̃ = A Γ⁻¹` (strictly lower).
    alpha: [[f64; 4]; 4],
    /// `μ = −(Γ⁻¹ − I/γ)` (strictly lower).
    mu: [[f64; 4]; 4],
    /// `c_i = Σ_j a_ij`.
    c: [f64; 4],
    /// `γ_i = γ + Σ_j g_ij`.
    gamma: [f64; 4],
    /// `m = bᵀ Γ⁻¹`.
    m: [f64; 4],
    /// `ê = (b − b̂)ᵀ Γ⁻¹`.
    e: [f64; 4],
}

const fn transformed() -> Transformed {
    // Γ⁻¹ of the lower-triangular Γ by forward substitution, column by column.
    let mut gamma_full = [[0.0; 4]; 4];
    let mut i = 0;
    while i < 4 {
        let mut j = 0;
        while j < i {
            gamma_full[i][j] = W_G[i][j];
            j += 1;
        }
        gamma_full[i][i] = W_GAMMA;
        i += 1;
    }
    let mut inv = [[0.0; 4]; 4];
    let mut col = 0;
    while col < 4 {
        let mut r = col;
        while r < 4 {
            let mut acc = if r == col { 1.0 } else { 0.0 };
            let mut k = col;
            while k < r {
                acc -= gamma_full[r][k] * inv[k][col];
                k += 1;
            }
            inv[r][col] = acc / gamma_full[r][r];
            r += 1;
        }
        col += 1;
    }
    let mut t = Transformed {
        alpha: [[0.0; 4]; 4],
        mu: [[0.0; 4]; 4],
        c: [0.0; 4],
        gamma: [0.0; 4],
        m: [0.0; 4],
        e: [0.0; 4],
    };
    let mut i = 0;
    while i < 4 {
        let mut j = 0;
        while j < 4 {
            let mut acc = 0.0;
            let mut k = 0;
            while k < 3 {
                acc += W_A[i][k] * inv[k][j];
                k += 1;
            }
            t.alpha[i][j] = acc;
            if j < i {
                t.mu[i][j] = -inv[i][j];
            }
            t.m[j] += W_B[i] * inv[i][j];
            t.e[j] += (W_B[i] - W_BHAT[i]) * inv[i][j];
            j += 1;
        }
        let mut k = 0;
        t.gamma[i] = W_GAMMA;
        while k < 3 {
            t.c[i] += W_A[i][k];
            t.gamma[i] += W_G[i][k];
            k += 1;
        }
        i += 1;
    }
    t
}

const ROS: Transformed = transformed();

/// The result of one [`Ros34pw2::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RosStep<const D: usize> {
    /// The third-order solution `x₁ = x + Σ b_i k_i`.
    pub x: SVector<f64, D>,
    /// The filtered embedded error estimate `(I − γhW)⁻¹ Σ (b_i − b̂_i) k_i`: `O(h³)` on
    /// the non-stiff components, damped by `1/(γh|λ|)` on the stiff ones.
    pub error: SVector<f64, D>,
}

/// A factorised iteration matrix `σI − W` (`σ = 1/(γh)`) of a Rosenbrock–W step.
pub trait IterationMatrix<const D: usize>: Sized {
    /// Factorises `σI − jac`.
    fn factor(jac: &SMatrix<f64, D, D>, sigma: f64) -> Self;
    /// `(σI − W)⁻¹ b`, or `None` if the matrix is singular.
    fn solve(&self, b: &SVector<f64, D>) -> Option<SVector<f64, D>>;
}

/// LU factorisation with partial pivoting `P A = L U` of a small dense matrix, written out
/// on arrays (`L` unit lower and `U` stored together, column by column, so that both
/// substitutions run as contiguous column updates without a serial dependency chain).
/// `solve` returns `None` if a pivot is zero or not finite. As an [`IterationMatrix`] it
/// factorises the whole `D × D` matrix.
#[derive(Debug, Clone)]
pub struct DenseLu<const D: usize> {
    /// `cols[c][r]` = `(L + U − I)[r, c]`.
    cols: [[f64; D]; D],
    /// `1 / U[k, k]`.
    inv_pivot: [f64; D],
    perm: [usize; D],
    singular: bool,
}

impl<const D: usize> DenseLu<D> {
    /// Factorises `a`.
    pub fn new(a: &SMatrix<f64, D, D>) -> Self {
        // Row-major working copy for the elimination (row swaps are cheap).
        let mut lu = [[0.0; D]; D];
        for r in 0..D {
            for c in 0..D {
                lu[r][c] = a[(r, c)];
            }
        }
        let mut perm = [0; D];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        let mut singular = false;
        for k in 0..D {
            let mut p = k;
            for r in k + 1..D {
                if lu[r][k].abs() > lu[p][k].abs() {
                    p = r;
                }
            }
            if !(lu[p][k] != 0.0 && lu[p][k].is_finite()) {
                singular = true;
                break;
            }
            lu.swap(k, p);
            perm.swap(k, p);
            let inv = 1.0 / lu[k][k];
            let (top, bottom) = lu.split_at_mut(k + 1);
            let pivot_row = &top[k];
            for row in bottom.iter_mut() {
                let m = row[k] * inv;
                row[k] = m;
                if m != 0.0 {
                    for c in k + 1..D {
                        row[c] -= m * pivot_row[c];
                    }
                }
            }
        }
        let mut cols = [[0.0; D]; D];
        for r in 0..D {
            for c in 0..D {
                cols[c][r] = lu[r][c];
            }
        }
        let mut inv_pivot = [0.0; D];
        for (k, p) in inv_pivot.iter_mut().enumerate() {
            *p = 1.0 / cols[k][k];
        }
        Self {
            cols,
            inv_pivot,
            perm,
            singular,
        }
    }

    /// `A⁻¹ b`, or `None` if `A` is singular.
    pub fn solve(&self, b: &SVector<f64, D>) -> Option<SVector<f64, D>> {
        if self.singular {
            return None;
        }
        let mut x = [0.0; D];
        for (xi, &p) in x.iter_mut().zip(&self.perm) {
            *xi = b[p];
        }
        // L y = P b, column by column.
        for k in 0..D {
            let xk = x[k];
            let col = &self.cols[k];
            for i in k + 1..D {
                x[i] -= col[i] * xk;
            }
        }
        // U x = y, column by column from the last.
        for k in (0..D).rev() {
            let col = &self.cols[k];
            x[k] *= self.inv_pivot[k];
            let xk = x[k];
            for i in 0..k {
                x[i] -= col[i] * xk;
            }
        }
        Some(SVector::from(x))
    }
}

impl<const D: usize> IterationMatrix<D> for DenseLu<D> {
    fn factor(jac: &SMatrix<f64, D, D>, sigma: f64) -> Self {
        Self::new(&(SMatrix::<f64, D, D>::identity() * sigma - jac))
    }

    fn solve(&self, b: &SVector<f64, D>) -> Option<SVector<f64, D>> {
        DenseLu::solve(self, b)
    }
}

/// The iteration matrix of the closed loop's structure, reduced to 6 × 6. With `u = (a, b,
/// c)` and `r` split as `x = (q, q̇, z)`, the Jacobian is
/// `W = [[0, I, 0], [A_q, A_q̇, A_z], [Z_q, Z_q̇, 0]]`: the first six rows of `f` are `q̇`
/// itself, and `ż` (12) does not depend on `z`. Eliminating `a` and `c` from
/// `(σI − W) u = r` leaves
/// `S b = r_b + σ⁻¹ (A_q r_a + A_z (r_c + σ⁻¹ Z_q r_a))`,
/// `S = σI − A_q̇ − σ⁻¹ A_q − σ⁻¹ A_z (σ⁻¹ Z_q + Z_q̇)`,
/// then `a = (r_a + b)/σ`, `c = (r_c + Z_q a + Z_q̇ b)/σ`. The rows 0..6 and the block
/// `∂ż/∂z` of the given Jacobian are not read.
#[derive(Debug, Clone)]
pub struct KinematicLu {
    lu: DenseLu<6>,
    a_q: Mat6,
    a_z: Mat6,
    z_q: Mat6,
    z_qd: Mat6,
    inv_sigma: f64,
}

type Mat6 = SMatrix<f64, 6, 6>;
type Vec6 = SVector<f64, 6>;

impl IterationMatrix<STATE_DIM> for KinematicLu {
    fn factor(jac: &Jac, sigma: f64) -> Self {
        let inv_sigma = 1.0 / sigma;
        let block = |r: usize, c: usize| Mat6::from_fn(|i, j| jac[(r + i, c + j)]);
        let (a_q, a_z) = (block(6, 0), block(6, 12));
        let (z_q, z_qd) = (block(12, 0), block(12, 6));
        // S = σI − A_q̇ − σ⁻¹ (A_q + A_z G), G = σ⁻¹ Z_q + Z_q̇, written out on arrays.
        let mut g = [[0.0; 6]; 6];
        for (k, row) in g.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = z_q[(k, j)] * inv_sigma + z_qd[(k, j)];
            }
        }
        let mut s = Mat6::zeros();
        for i in 0..6 {
            let mut acc = [0.0; 6];
            for (k, g_k) in g.iter().enumerate() {
                let a = a_z[(i, k)];
                for (acc_j, g_kj) in acc.iter_mut().zip(g_k) {
                    *acc_j += a * g_kj;
                }
            }
            for (j, acc_j) in acc.iter().enumerate() {
                s[(i, j)] = -jac[(6 + i, 6 + j)] - (a_q[(i, j)] + acc_j) * inv_sigma;
            }
            s[(i, i)] += sigma;
        }
        Self {
            lu: DenseLu::new(&s),
            a_q,
            a_z,
            z_q,
            z_qd,
            inv_sigma,
        }
    }

    fn solve(&self, r: &State) -> Option<State> {
        let r_a: Vec6 = r.fixed_rows::<6>(0).into();
        let r_b: Vec6 = r.fixed_rows::<6>(6).into();
        let r_c: Vec6 = r.fixed_rows::<6>(12).into();
        let w = r_c + self.z_q * (r_a * self.inv_sigma);
        let b = self
            .lu
            .solve(&(r_b + (self.a_q * r_a + self.a_z * w) * self.inv_sigma))?;
        let a = (r_a + b) * self.inv_sigma;
        let c = (r_c + self.z_q * a + self.z_qd * b) * self.inv_sigma;
        let mut u = State::zeros();
        u.fixed_rows_mut::<6>(0).copy_from(&a);
        u.fixed_rows_mut::<6>(6).copy_from(&b);
        u.fixed_rows_mut::<6>(12).copy_from(&c);
        Some(u)
    }
}

/// How many iteration matrices `σI − W` a [`Ros34pw2`] keeps factorised.
const LU_CACHE: usize = 4;

/// The ROS34PW2 Rosenbrock–W stepper for `ẋ = f(t, x)`, `x ∈ R^D`, with its Jacobian
/// approximation `W ≈ ∂f/∂x`, `f_t ≈ ∂f/∂t`, and a small cache of factorised iteration
/// matrices (of type `S`: dense by default, [`KinematicLu`] for the closed loop).
///
/// The cache is keyed by the step: a step `h` within a relative `1e-9` of a cached `h_c`
/// reuses `(I − γ h_c W)`, i.e. takes the W-method step with the matrix `(h_c/h) W` —
/// legitimate, since ROS34PW2 keeps its order for any `W` — so equal sub-steps of a force
/// cell that differ only by rounding never refactorise.
#[derive(Debug, Clone)]
pub struct Ros34pw2<const D: usize, S = DenseLu<D>> {
    jac: SMatrix<f64, D, D>,
    f_t: SVector<f64, D>,
    lus: Vec<(f64, S)>,
    factorisations: u64,
}

impl<const D: usize> Ros34pw2<D> {
    /// A stepper with Jacobian approximation `jac` (D×D) and time derivative `f_t`, and
    /// dense factorisations.
    pub fn new(jac: SMatrix<f64, D, D>, f_t: SVector<f64, D>) -> Self {
        Self::with_solver(jac, f_t)
    }
}

impl<const D: usize, S: IterationMatrix<D>> Ros34pw2<D, S> {
    /// A stepper with Jacobian approximation `jac`, time derivative `f_t` and the
    /// iteration-matrix type `S`.
    pub fn with_solver(jac: SMatrix<f64, D, D>, f_t: SVector<f64, D>) -> Self {
        Self {
            jac,
            f_t,
            lus: Vec::with_capacity(LU_CACHE),
            factorisations: 0,
        }
    }

    /// Replaces the Jacobian approximation (and drops the factorisations).
    pub fn set_jacobian(&mut self, jac: SMatrix<f64, D, D>, f_t: SVector<f64, D>) {
        self.jac = jac;
        self.f_t = f_t;
        self.lus.clear();
    }

    /// The Jacobian approximation and `∂f/∂t`, to edit in place (drops the factorisations).
    pub fn jacobian_mut(&mut self) -> (&mut SMatrix<f64, D, D>, &mut SVector<f64, D>) {
        self.lus.clear();
        (&mut self.jac, &mut self.f_t)
    }

    /// LU factorisations of `I − γhW` so far.
    pub fn factorisations(&self) -> u64 {
        self.factorisations
    }

    /// The index of a factorisation usable for step `h`, factorising if needed.
    fn factorised(&mut self, h: f64) -> usize {
        if let Some(i) = self
            .lus
            .iter()
            .position(|(hc, _)| (hc - h).abs() <= 1e-9 * h)
        {
            return i;
        }
        if self.lus.len() == LU_CACHE {
            self.lus.remove(0);
        }
        self.lus
            .push((h, S::factor(&self.jac, 1.0 / (W_GAMMA * h))));
        self.factorisations += 1;
        self.lus.len() - 1
    }

    /// One step of size `h` `[s]` from `(t, x)` given `f0 = f(t, x)`:
    /// `(I − γ h W) k_i = h f(t + c_i h, x + Σ a_ij k_j) + h W Σ g_ij k_j + γ_i h² f_t`,
    /// computed in the equivalent matrix-vector-free form of Hairer & Wanner (`u_i = Σ_j Γ_ij
    /// k_j`), without products by `W`.
    ///
    /// Returns `Ok(None)` if the iteration matrix is singular.
    ///
    /// # Errors
    /// Whatever `f` returns at a stage.
    pub fn step<E>(
        &mut self,
        mut f: impl FnMut(f64, &SVector<f64, D>) -> Result<SVector<f64, D>, E>,
        t: f64,
        x: &SVector<f64, D>,
        f0: &SVector<f64, D>,
        h: f64,
    ) -> Result<Option<RosStep<D>>, E> {
        let idx = self.factorised(h);
        // The cached matrix belongs to h_c ≈ h: with W' = (h_c/h) W, σ'I − W' = (h_c/h)(σ_c I
        // − W), so the stages of the W-method with W' are the cached solves scaled by h/h_c.
        let (hc, lu) = &self.lus[idx];
        let (hc, ratio, inv_h) = (*hc, h / *hc, 1.0 / h);
        let mut u = [SVector::<f64, D>::zeros(); 4];
        for i in 0..4 {
            let mut xi = *x;
            let mut rhs = self.f_t * (ROS.gamma[i] * h);
            for j in 0..i {
                if ROS.alpha[i][j] != 0.0 {
                    xi += u[j] * ROS.alpha[i][j];
                }
                rhs += u[j] * (ROS.mu[i][j] * inv_h);
            }
            let fi = if i == 0 {
                *f0
            } else {
                f(t + ROS.c[i] * h, &xi)?
            };
            rhs += fi;
            match lu.solve(&rhs) {
                Some(ui) => u[i] = ui * ratio,
                None => return Ok(None),
            }
        }
        let mut x_new = *x;
        let mut error = SVector::<f64, D>::zeros();
        for i in 0..4 {
            x_new += u[i] * ROS.m[i];
            error += u[i] * ROS.e[i];
        }
        // Filter the estimate through (I − γhW)⁻¹ = σ(σI − W)⁻¹ (Shampine's device, as in
        // RADAU5): the embedded solution is not L-stable, and its raw difference would chase
        // the fast transient (τ ≈ 4 µs) that every force jump excites and the L-stable x₁
        // damps. Non-stiff components (|hλ| ≪ 1) keep their estimate.
        let Some(error) = lu.solve(&error) else {
            return Ok(None);
        };
        Ok(Some(RosStep {
            x: x_new,
            error: error / (W_GAMMA * hc),
        }))
    }
}

/// Hands the stepper `W = W_fd + W_cusp`: the smooth part `fd = (∂f/∂x, ∂f/∂t)` from
/// finite differences (refreshed every `jacobian_reuse` steps) and the analytic non-smooth
/// part `cusp` at the step's state ([`ClosedLoop::evaluate_with_cusp`]) — the rows of `ż`
/// and the rank-one bound term of the rows of `q̈` — at every step: the cusps of `sig(·)^α`
/// make those slopes change faster than any reuse period, and a finite difference cannot
/// resolve them.
fn install_jacobian(
    stepper: &mut Ros34pw2<STATE_DIM, KinematicLu>,
    fd: &(Jac, State),
    cusp: Option<&CuspJacobian>,
) {
    let (jac, f_t) = stepper.jacobian_mut();
    jac.copy_from(&fd.0);
    f_t.copy_from(&fd.1);
    let Some(c) = cusp else {
        return;
    };
    jac.fixed_view_mut::<6, 6>(12, 0).copy_from(&c.z_q);
    jac.fixed_view_mut::<6, 6>(12, 6).copy_from(&c.z_qd);
    jac.fixed_view_mut::<6, 6>(12, 12).fill(0.0);
    f_t.fixed_rows_mut::<6>(12).copy_from(&c.z_t);
    for r in 0..6 {
        for k in 0..6 {
            jac[(6 + r, k)] += c.qdd_w[r] * c.w_q[k];
            jac[(6 + r, 6 + k)] += c.qdd_w[r] * c.w_qd[k];
        }
        f_t[6 + r] += c.qdd_w[r] * c.w_t;
    }
}

fn ros2(
    cl: &ClosedLoop,
    x0: &State,
    s: &RosSettings,
    options: &Options,
    observer: &mut dyn Observer,
    stats: &mut Stats,
) -> Result<(), Error> {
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
    let mut x = *x0;
    let mut h = s.h_max.min(1e-5);
    let mut held: Option<Held> = None;
    let mut next_hold = 0.0;
    let mut stepper = Ros34pw2::<STATE_DIM, KinematicLu>::with_solver(Jac::zeros(), State::zeros());
    let mut since_jac = u32::MAX;
    let mut err_prev: f64 = 1.0;
    let mut fd = (Jac::zeros(), State::zeros());

    loop {
        // Where this step must end: the next stop time, force breakpoint or control tick.
        while next_stop < stops.len() && stops[next_stop] <= t * (1.0 + 1e-12) {
            next_stop += 1;
        }
        let mut bound = stops.get(next_stop).copied().unwrap_or(t_end);
        if let Some(b) = cl.force.next_breakpoint(t) {
            bound = bound.min(b);
        }
        let force = cl.force.at(t);
        if let Some(c) = s.control_dt {
            if t >= next_hold - 1e-9 * c {
                held = Some(hold_at(cl, t, &x, force)?);
                stats.rhs_evaluations += 1;
                next_hold = ((t / c + 1e-9).floor() + 1.0) * c;
            }
            bound = bound.min(next_hold);
        }
        let hd = held.as_ref();
        let (ev, cusp) = cl.evaluate_with_cusp(t, &x, force, hd)?;
        stats.rhs_evaluations += 1;
        observe(observer, &ev)?;
        if t >= t_end * (1.0 - 1e-12) {
            return Ok(());
        }
        let f0 = ev.x_dot;
        if since_jac >= s.jacobian_reuse {
            fd = fd_jacobian_t(cl, &ev, force, hd, stats)?;
            since_jac = 0;
        }
        install_jacobian(&mut stepper, &fd, cusp.as_ref());
        loop {
            h = h.min(s.h_max);
            // Land exactly on the bound in n equal steps rather than steps and a sliver.
            let to_bound = bound - t;
            let n = (to_bound / h - 1e-9).ceil().max(1.0);
            let (h_step, t1) = if n == 1.0 {
                (to_bound, bound)
            } else {
                (to_bound / n, t + to_bound / n)
            };
            if h_step < 1e-14 * t_end.max(1.0) {
                return Err(Error::StepSizeUnderflow {
                    t,
                    h: h_step,
                    state: x.iter().copied().collect(),
                });
            }
            let before = stepper.factorisations();
            let outcome = stepper.step(
                |tc, xc: &State| {
                    stats.rhs_evaluations += 1;
                    cl.rhs(tc, xc, force, hd)
                },
                t,
                &x,
                &f0,
                h_step,
            );
            stats.factorisations += stepper.factorisations() - before;
            let outcome = match outcome {
                Ok(Some(step)) => Ok((step.x, step.error)),
                Ok(None) => {
                    return Err(Error::NonFinite {
                        what: "Rosenbrock iteration matrix (singular)",
                        t,
                        state: x.iter().copied().collect(),
                    });
                }
                Err(e) => Err(e),
            };
            let err = match &outcome {
                Ok((x_new, est)) => {
                    let sum: f64 = (0..STATE_DIM)
                        .map(|i| {
                            let sc = s.atol + s.rtol * x[i].abs().max(x_new[i].abs());
                            (est[i] / sc).powi(2)
                        })
                        .sum();
                    (sum / STATE_DIM as f64).sqrt()
                }
                // A trial point outside the model's domain counts as a failed step.
                Err(_) => f64::INFINITY,
            };
            // PI step-size control (Gustafsson), exponents for an order-2 error estimate.
            let fac = if err == 0.0 {
                4.0
            } else if err.is_finite() {
                (0.9 * err.powf(-0.7 / 3.0) * err_prev.powf(0.4 / 3.0)).clamp(0.2, 4.0)
            } else {
                0.25
            };
            if err <= 1.0 {
                let (x_new, _) = outcome.expect("finite error implies a step");
                let truncated = h_step < h;
                t = if t1 == bound { bound } else { t1 };
                x = x_new;
                stats.steps += 1;
                since_jac = since_jac.saturating_add(1);
                err_prev = err.max(1e-4);
                h = if truncated {
                    h.max(h_step * fac)
                } else {
                    h_step * fac
                };
                break;
            }
            stats.rejected += 1;
            h = h_step * fac.min(0.5);
            if since_jac > 0 {
                // A stale Jacobian may be the cause: refresh it before shrinking further.
                fd = fd_jacobian_t(cl, &ev, force, hd, stats)?;
                since_jac = 0;
                install_jacobian(&mut stepper, &fd, cusp.as_ref());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_lu_solves_like_nalgebra_and_flags_singular() {
        let a = Jac::from_fn(|r, c| (((r * 18 + c) * (r + 3 * c + 1)) as f64 * 0.37).sin());
        let b = State::from_fn(|i, _| i as f64 - 7.0);
        let x = DenseLu::new(&a).solve(&b).unwrap();
        let want = a.lu().solve(&b).unwrap();
        assert!(
            (x - want).amax() < 1e-9 * want.amax(),
            "{}",
            (x - want).amax()
        );
        assert!((a * x - b).amax() < 1e-9);
        let mut sing = a;
        let row = sing.row(2).into_owned();
        sing.set_row(5, &row);
        let lu = DenseLu::new(&sing);
        assert!(lu.singular || lu.solve(&b).is_some_and(|x| x.amax() > 1e10));
    }

    #[test]
    fn kinematic_lu_solves_the_full_iteration_matrix() {
        // A Jacobian with the closed loop's structure: rows 0..6 are [0 I 0], ∂ż/∂z = 0.
        let mut w = Jac::from_fn(|r, c| (((r * 18 + c) * (r + 3 * c + 1)) as f64 * 0.37).sin());
        for r in 0..6 {
            for c in 0..STATE_DIM {
                w[(r, c)] = if c == r + 6 { 1.0 } else { 0.0 };
            }
        }
        // ż does not depend on z.
        w.fixed_view_mut::<6, 6>(12, 12).fill(0.0);
        let b = State::from_fn(|i, _| i as f64 - 7.0);
        for sigma in [0.5, 3.0, 1e4] {
            let want = DenseLu::factor(&w, sigma).solve(&b).unwrap();
            let got = KinematicLu::factor(&w, sigma).solve(&b).unwrap();
            assert!(
                (got - want).amax() < 1e-11 * want.amax(),
                "σ = {sigma}: {}",
                (got - want).amax()
            );
        }
    }

    #[test]
    fn rk4_real_stability_limit() {
        let z = |x: f64| nalgebra::Complex::new(x, 0.0);
        assert!(rk4_amplification(z(-RK4_REAL_STABILITY_LIMIT + 1e-9)) <= 1.0);
        assert!(rk4_amplification(z(-RK4_REAL_STABILITY_LIMIT - 1e-6)) > 1.0);
        // A diagonal Jacobian with λ = −1e5: h_max = 2.785e-5.
        let mut jac = Jac::zeros();
        jac[(0, 0)] = -1e5;
        jac[(1, 1)] = -1.0;
        let (rho, h) = rk4_stable_step(&jac);
        assert_eq!(rho, 1e5);
        assert!((h * 1e5 - RK4_REAL_STABILITY_LIMIT).abs() < 1e-9, "{h}");
    }
}
