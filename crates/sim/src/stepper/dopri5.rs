//! The adaptive explicit Dormand–Prince 5(4) stepper, for non-stiff loops.
//!
//! Dormand & Prince, "A family of embedded Runge–Kutta formulae", J. Comput. Appl. Math. 6
//! (1980); the coefficients of Hairer, Nørsett & Wanner, *Solving Ordinary Differential
//! Equations I*, §II.5, Table 5.2: seven stages, the fifth-order solution propagated (local
//! extrapolation), the difference to the embedded fourth-order one as the error estimate.

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DefaultAllocator, Dim, OVector};

use super::control::{StepControl, error_norm, stage_rate};
use super::guard::{Guard, Region, warn_once};
use super::{Step, Stepper};
use crate::integrator::{Integrator, check_error_control};
use crate::system::{Observed, System};
use crate::{Error, IntegratorConfig, InvalidConfig, OnUnstable, Options, StabilityGuard, Stats};

/// The nodes `c_2 … c_5` (`c_6 = c_7 = 1`).
const C: [f64; 4] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0];
const A21: f64 = 1.0 / 5.0;
const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
const A5: [f64; 4] = [
    19372.0 / 6561.0,
    -25360.0 / 2187.0,
    64448.0 / 6561.0,
    -212.0 / 729.0,
];
const A6: [f64; 5] = [
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
];
/// The fifth-order weights `b_1, b_3 … b_6` (`b_2 = b_7 = 0`), also the last stage's row.
const B: [f64; 5] = [
    35.0 / 384.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// `b_i − b̂_i` of the error estimate for `i = 1, 3, 4, 5, 6, 7`.
const E: [f64; 6] = [
    71.0 / 57600.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// The guard's verdict: stability limits the step where the mean accepted step between two
/// checks exceeds this fraction of the stable step. The error control of a run that
/// stability limits holds the step just under the stable step: measured 0.96 of it on the
/// paper's TSM loop at `rtol = 1e-4`, 0.98 on the PD baseline at `1e-4`; at `1e-6` and
/// `1e-8` the baseline's steps are at most 0.71 and 0.33 of it.
const STIFF_FRACTION: f64 = 0.85;

/// DOPRI5's stability region for the guard: `R(z) = Σ_{j≤5} z^j/j! + z⁶/600`, which
/// reaches `−3.307` on the real axis and nowhere beyond `|z| = 3.4`.
pub(crate) const DOPRI5_REGION: Region = Region {
    amplification: dopri5_amplification,
    reach: 4.0,
};

/// `|R(z)|` of DOPRI5's fifth-order solution.
fn dopri5_amplification(z: Complex<f64>) -> f64 {
    let one = Complex::new(1.0, 0.0);
    let tail = one / 120.0 + z / 600.0;
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z * (one / 24.0 + z * tail))))).norm()
}

/// The stage buffers of one Dormand–Prince step: `k_2 … k_7`, a stage's argument, the new
/// state and the error estimate.
pub(crate) struct Dp54<Nx: Dim>
where
    DefaultAllocator: Allocator<Nx>,
{
    k: [OVector<f64, Nx>; 6],
    arg: OVector<f64, Nx>,
    pub x_new: OVector<f64, Nx>,
    pub error: OVector<f64, Nx>,
}

impl<Nx: Dim> Dp54<Nx>
where
    DefaultAllocator: Allocator<Nx>,
{
    /// Buffers for states of dimension `n`.
    pub fn new(n: Nx) -> Self {
        let zero = || OVector::<f64, Nx>::zeros_generic(n, nalgebra::U1);
        Self {
            k: [zero(), zero(), zero(), zero(), zero(), zero()],
            arg: zero(),
            x_new: zero(),
            error: zero(),
        }
    }

    /// One step of `h` from `(t, x)` with the rate `k1 = f(t, x)`, ending at `t1` (`t + h`
    /// up to rounding: the last two stages are evaluated there), into `x_new` and `error`;
    /// `f(t, x, out)` evaluates the rate.
    ///
    /// # Errors
    /// The first failed evaluation of `f`.
    pub fn step<F>(
        &mut self,
        mut f: F,
        t: f64,
        t1: f64,
        x: &OVector<f64, Nx>,
        k1: &OVector<f64, Nx>,
        h: f64,
    ) -> Result<(), Error>
    where
        F: FnMut(f64, &OVector<f64, Nx>, &mut OVector<f64, Nx>) -> Result<(), Error>,
    {
        let Self {
            k,
            arg,
            x_new,
            error,
        } = self;
        let [k2, k3, k4, k5, k6, k7] = k;
        let n = x.len();
        for i in 0..n {
            arg[i] = x[i] + h * (A21 * k1[i]);
        }
        f(t + C[0] * h, arg, k2)?;
        for i in 0..n {
            arg[i] = x[i] + h * (A3[0] * k1[i] + A3[1] * k2[i]);
        }
        f(t + C[1] * h, arg, k3)?;
        for i in 0..n {
            arg[i] = x[i] + h * (A4[0] * k1[i] + A4[1] * k2[i] + A4[2] * k3[i]);
        }
        f(t + C[2] * h, arg, k4)?;
        for i in 0..n {
            arg[i] = x[i] + h * (A5[0] * k1[i] + A5[1] * k2[i] + A5[2] * k3[i] + A5[3] * k4[i]);
        }
        f(t + C[3] * h, arg, k5)?;
        for i in 0..n {
            arg[i] = x[i]
                + h * (A6[0] * k1[i]
                    + A6[1] * k2[i]
                    + A6[2] * k3[i]
                    + A6[3] * k4[i]
                    + A6[4] * k5[i]);
        }
        f(t1, arg, k6)?;
        for i in 0..n {
            x_new[i] = x[i]
                + h * (B[0] * k1[i] + B[1] * k3[i] + B[2] * k4[i] + B[3] * k5[i] + B[4] * k6[i]);
        }
        f(t1, x_new, k7)?;
        for i in 0..n {
            error[i] = h
                * (E[0] * k1[i]
                    + E[1] * k3[i]
                    + E[2] * k4[i]
                    + E[3] * k5[i]
                    + E[4] * k6[i]
                    + E[5] * k7[i]);
        }
        Ok(())
    }
}

/// DOPRI5's settings ([`crate::Method::Dopri5`], `integrator.method = "dopri5"`): those of
/// its error control, as the Rosenbrock method's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dopri5 {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (same units as the state).
    pub atol: f64,
    /// Largest step `[s]`.
    pub h_max: f64,
    /// Zero-order-hold period of the controller `[s]`, if any.
    pub control_dt: Option<f64>,
}

impl Integrator for Dopri5 {
    const NAME: &'static str = "dopri5";
    const STABLE_STEP_KEY: &'static str = "dt_stable_dopri5";

    fn from_config(c: &IntegratorConfig) -> Self {
        Self {
            rtol: c.rtol,
            atol: c.atol,
            h_max: c.h_max,
            control_dt: c.control_dt,
        }
    }

    fn write_config(&self, c: &mut IntegratorConfig) {
        c.rtol = self.rtol;
        c.atol = self.atol;
        c.h_max = self.h_max;
        c.control_dt = self.control_dt;
    }

    fn validate(&self, _t_end: f64) -> Result<(), InvalidConfig> {
        check_error_control(self.rtol, self.atol, self.h_max)
    }

    fn control_dt(&self) -> Option<f64> {
        self.control_dt
    }

    fn longest_step(&self) -> f64 {
        self.h_max
    }

    fn label(&self) -> String {
        format!("dopri5 rtol={:e} atol={:e}", self.rtol, self.atol)
    }

    /// `1e-6`/`1e-10` and `1e-8`/`1e-12` where the reference is RK4 (an explicit method
    /// too: on a stiff loop its steps are of the order of the stable step whatever the
    /// tolerance, and its guard says so); none beside a Rosenbrock reference.
    fn sweep(base: &IntegratorConfig, dt_stable: f64) -> Vec<Self> {
        if !(dt_stable.is_finite() && dt_stable > 0.0) {
            return Vec::new();
        }
        [(1e-6, 1e-10), (1e-8, 1e-12)]
            .into_iter()
            .map(|(rtol, atol)| Self {
                rtol,
                atol,
                ..Self::from_config(base)
            })
            .collect()
    }

    fn stepper<S: System>(&self, sys: &S, options: &Options) -> impl Stepper<S>
    where
        DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
    {
        AdaptiveDopri5::new(
            sys,
            self.rtol,
            self.atol,
            self.h_max,
            options.t_end,
            options.guard,
        )
    }
}

/// DOPRI5 with the PI step-size control of the adaptive steppers (Gustafsson, exponents of a
/// fourth-order estimate) on the error of its embedded solution, landing exactly on the
/// driver's bounds in equal steps. An attempt evaluates stages 2–7 (six right-hand sides); an
/// accepted step adds the driver's observation at the new state, which is the next step's
/// first stage. The first-same-as-last saving is not taken: the seventh stage sits at that
/// state and is evaluated for the error estimate all the same.
///
/// Explicit, so its steps are bounded by stability as well as accuracy: where the loop is
/// stiff the error control keeps the run stable at steps of about the stable step `h*`, many
/// of them rejected. Its [`StabilityGuard`] estimates `h*` every `interval` seconds from the
/// Jacobian's eigenvalues (recorded in [`Stats::dt_stable`]) and warns once when the mean
/// step since its last check exceeds 0.85 of it: stability, not accuracy, sets the cost
/// there, and the Rosenbrock method would take longer steps. The verdict is a warning under
/// `on_unstable = "error"` and `"warn"` alike (the answer is not wrong, only dear);
/// `"ignore"` skips the checks.
pub struct AdaptiveDopri5<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    rtol: f64,
    atol: f64,
    t_end: f64,
    control: StepControl,
    /// The time `[s]` and the accepted steps at the guard's last check.
    last_check: (f64, u64),
    tableau: Dp54<S::Nx>,
    /// The time sample of a stage.
    stage_reference: S::Reference,
    guard: Guard<S>,
}

impl<S: System> AdaptiveDopri5<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The stepper for `sys` with relative and absolute tolerances, the largest step
    /// `h_max` `[s]`, the final time `t_end` `[s]` and the stability guard `guard`.
    pub fn new(
        sys: &S,
        rtol: f64,
        atol: f64,
        h_max: f64,
        t_end: f64,
        guard: StabilityGuard,
    ) -> Self {
        Self {
            rtol,
            atol,
            t_end,
            // A fourth-order error estimate.
            control: StepControl::new(h_max, t_end, 5.0),
            last_check: (0.0, 0),
            tableau: Dp54::new(sys.nx()),
            stage_reference: sys.reference(0.0),
            guard: Guard::new(sys, guard, DOPRI5_REGION),
        }
    }
}

impl<S: System> Stepper<S> for AdaptiveDopri5<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    fn wants_analytic_jacobian(&self) -> bool {
        false
    }

    fn check(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        stats: &mut Stats,
    ) -> Result<(), Error> {
        let Some((rho, h_star)) = self.guard.check(sys, ws, obs, held, self.t_end, stats)? else {
            return Ok(());
        };
        // The mean accepted step since the last check against the stable step now.
        let t = obs.time();
        let (t_last, steps_last) = std::mem::replace(&mut self.last_check, (t, stats.steps));
        // (At the first check, at t = 0, no step has been taken: the mean is 0.)
        let mean_step = (t - t_last) / stats.steps.saturating_sub(steps_last).max(1) as f64;
        if mean_step > STIFF_FRACTION * h_star
            && self.guard.settings.on_unstable != OnUnstable::Ignore
        {
            const STIFF: &str = "dopri5: the step is limited by stability";
            warn_once(stats, STIFF, t, || {
                format!(
                    "{STIFF} at t = {t} s (mean step {mean_step:e} s since t = {t_last} s, stable \
                     step {h_star:e} s for |λ| = {rho:e} 1/s): \
                     stability, not the tolerance, sets the step here (the loop is stiff for this \
                     tolerance); the Rosenbrock method is not limited so"
                )
            });
        }
        Ok(())
    }

    fn step(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        bound: f64,
        _reference: &mut S::Reference,
        x_out: &mut OVector<f64, S::Nx>,
        stats: &mut Stats,
    ) -> Result<Step, Error> {
        let (t, x, k1, force) = (obs.time(), obs.state(), obs.rate(), obs.input());
        loop {
            let trial = self.control.trial(t, bound, x.as_slice())?;
            let rate = stage_rate(sys, ws, &mut self.stage_reference, &force, held, stats);
            let outcome = self.tableau.step(rate, t, trial.t1, x, k1, trial.h_step);
            let err = match outcome {
                Ok(()) => {
                    let Dp54 { x_new, error, .. } = &self.tableau;
                    let (x, x_new, est) = (x.as_slice(), x_new.as_slice(), error.as_slice());
                    error_norm(x, x_new, est, self.atol, self.rtol)
                }
                // A trial point outside the model's domain counts as a failed step.
                Err(_) => f64::INFINITY,
            };
            let fac = self.control.factor(err);
            if err <= 1.0 {
                stats.steps += 1;
                self.control.accept(&trial, err, fac);
                x_out.copy_from(&self.tableau.x_new);
                return Ok(Step {
                    t: trial.t1,
                    reference_ready: false,
                });
            }
            stats.rejected += 1;
            self.control.reject(&trial, fac);
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{SVector, Vector2};

    use super::super::guard::stable_step;
    use super::*;

    /// The tableau's own conditions: rows summing to their nodes, the weights to 1, the
    /// estimate's weights to 0.
    #[test]
    fn the_tableau_is_consistent() {
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        close(A21, C[0]);
        close(A3.iter().sum(), C[1]);
        close(A4.iter().sum(), C[2]);
        close(A5.iter().sum(), C[3]);
        close(A6.iter().sum(), 1.0);
        close(B.iter().sum(), 1.0);
        close(E.iter().sum(), 0.0);
    }

    /// `n` equal steps of `ẏ = f(t, y)` from `y0` at 0 to `t_end`.
    fn integrate<const N: usize>(
        f: impl Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
        y0: SVector<f64, N>,
        t_end: f64,
        n: usize,
    ) -> SVector<f64, N> {
        let mut dp = Dp54::new(nalgebra::Const::<N>);
        let h = t_end / n as f64;
        let mut y = y0;
        for k in 0..n {
            let t = k as f64 * h;
            let k1 = f(t, &y);
            dp.step(
                |tc, xc: &SVector<f64, N>, out: &mut SVector<f64, N>| {
                    *out = f(tc, xc);
                    Ok(())
                },
                t,
                t + h,
                &y,
                &k1,
                h,
            )
            .unwrap();
            y = dp.x_new;
        }
        y
    }

    /// Fifth order on smooth problems: halving the step divides the global error by 2⁵ on
    /// `ẏ = y` and on the pendulum `θ̈ = −sin θ` with a time-dependent drive (against a run
    /// of 16 times as many steps).
    #[test]
    fn the_order_is_five_on_smooth_problems() {
        let order = |e1: f64, e2: f64| (e1 / e2).log2();
        let growth = |_: f64, y: &SVector<f64, 1>| *y;
        let exact = std::f64::consts::E;
        let err = |n| (integrate(growth, SVector::<f64, 1>::new(1.0), 1.0, n)[0] - exact).abs();
        let (e10, e20, e40) = (err(10), err(20), err(40));
        for p in [order(e10, e20), order(e20, e40)] {
            assert!(
                (4.8..5.3).contains(&p),
                "order {p} ({e10:e}, {e20:e}, {e40:e})"
            );
        }
        let pendulum =
            |t: f64, y: &Vector2<f64>| Vector2::new(y[1], -y[0].sin() + 0.3 * (2.0 * t).cos());
        let y0 = Vector2::new(1.0, 0.0);
        let fine = integrate(pendulum, y0, 3.0, 16 * 160);
        let err = |n| (integrate(pendulum, y0, 3.0, n) - fine).norm();
        // Measured: 2.2e-9, 6.1e-11, 1.8e-12 (orders 5.2, 5.1; 5.7 and 5.4 from 10 steps,
        // before the asymptotic range).
        let (e40, e80, e160) = (err(40), err(80), err(160));
        for p in [order(e40, e80), order(e80, e160)] {
            assert!(
                (4.7..5.4).contains(&p),
                "order {p} ({e40:e}, {e80:e}, {e160:e})"
            );
        }
    }

    /// The embedded estimate is the local error of the fourth-order solution: `O(h⁵)`, so
    /// halving the step divides it by about 2⁵; it is zero for a constant rate.
    #[test]
    fn the_error_estimate_is_of_order_five_locally() {
        let mut dp = Dp54::new(nalgebra::Const::<1>);
        let mut estimate = |h: f64| {
            let y = SVector::<f64, 1>::new(1.0);
            dp.step(
                |_, xc: &SVector<f64, 1>, out: &mut SVector<f64, 1>| {
                    *out = *xc;
                    Ok(())
                },
                0.0,
                h,
                &y,
                &y,
                h,
            )
            .unwrap();
            dp.error[0].abs()
        };
        let (a, b) = (estimate(0.1), estimate(0.05));
        let p = (a / b).log2();
        assert!((4.7..5.3).contains(&p), "{p}: {a:e}, {b:e}");
        let mut dp = Dp54::new(nalgebra::Const::<1>);
        let one = SVector::<f64, 1>::new(2.0);
        dp.step(
            |_, _: &SVector<f64, 1>, out: &mut SVector<f64, 1>| {
                *out = one;
                Ok(())
            },
            0.0,
            0.5,
            &SVector::zeros(),
            &one,
            0.5,
        )
        .unwrap();
        assert!((dp.x_new[0] - 1.0).abs() < 1e-15, "{}", dp.x_new[0]);
        assert!(dp.error[0].abs() < 1e-16, "{}", dp.error[0]);
    }

    /// The stability function is the method's: one step on `ẏ = λy` multiplies by `R(hλ)`,
    /// and the guard's stable step on the real axis is `3.3066/|λ|`.
    #[test]
    fn the_stability_region_is_the_methods() {
        let lambda = -7.0;
        let mut dp = Dp54::new(nalgebra::Const::<1>);
        let y = SVector::<f64, 1>::new(1.0);
        for h in [0.05, 0.3, 0.47] {
            dp.step(
                |_, xc: &SVector<f64, 1>, out: &mut SVector<f64, 1>| {
                    *out = xc * lambda;
                    Ok(())
                },
                0.0,
                h,
                &y,
                &(y * lambda),
                h,
            )
            .unwrap();
            let r = dopri5_amplification(Complex::new(h * lambda, 0.0));
            assert!((dp.x_new[0].abs() - r).abs() < 1e-14, "h = {h}");
        }
        let (rho, h) = stable_step(&[Complex::new(lambda, 0.0)], DOPRI5_REGION);
        assert_eq!(rho, 7.0);
        assert!(
            (h * 7.0 - 3.306_567_892_634_946).abs() < 1e-9,
            "{}",
            h * 7.0
        );
        // A damped oscillation: h* is where |R(hλ)| crosses 1 along its ray.
        let ray = Complex::new(-1.0, 2.0);
        let (_, h) = stable_step(&[ray], DOPRI5_REGION);
        assert!((dopri5_amplification(ray * h) - 1.0).abs() < 1e-9, "{h}");
        assert!(dopri5_amplification(ray * (h * 1.001)) > 1.0);
    }
}
