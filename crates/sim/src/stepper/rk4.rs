//! Classic fixed-step RK4 with its stability guard.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, OVector};

use super::guard::{Guard, Region, warn_once};
use super::{Step, Stepper};
use crate::integrator::{Integrator, invalid, two_digits};
use crate::system::{Observed, System};
use crate::{Error, IntegratorConfig, InvalidConfig, OnUnstable, Options, StabilityGuard, Stats};

/// Real-axis stability limit of classic RK4: `|R(z)| ≤ 1` for `z ∈ [−2.785, 0]`.
pub const RK4_REAL_STABILITY_LIMIT: f64 = 2.785_293_563_405_282;

/// Fixed-step RK4's settings ([`crate::Method::Rk4`], `integrator.method = "rk4"`): the
/// step, and the zero-order hold of the law's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    /// Step `[s]`.
    pub dt: f64,
    /// Zero-order-hold period of the controller `[s]`, if given; else the law is evaluated
    /// at every stage.
    pub control_dt: Option<f64>,
}

impl Integrator for Rk4 {
    const NAME: &'static str = "rk4";

    fn from_config(c: &IntegratorConfig) -> Self {
        Self {
            dt: c.dt,
            control_dt: c.control_dt,
        }
    }

    fn write_config(&self, c: &mut IntegratorConfig) {
        c.dt = self.dt;
        c.control_dt = self.control_dt;
    }

    fn validate(&self, t_end: f64) -> Result<(), InvalidConfig> {
        let dt = self.dt;
        if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
            return Err(invalid(
                "dt",
                dt,
                format!("0 < dt <= t_end = {t_end:?} [s]"),
            ));
        }
        Ok(())
    }

    fn control_dt(&self) -> Option<f64> {
        self.control_dt
    }

    fn fixed_step(&self) -> Option<f64> {
        Some(self.dt)
    }

    fn longest_step(&self) -> f64 {
        self.dt
    }

    fn label(&self) -> String {
        format!("rk4 dt={:e}", self.dt)
    }

    /// 0.45 and 0.7 of the stable step (inside the stability region) and 1.1 of it (just
    /// outside, run with `on_unstable = "warn"` to show what a silent wrong answer looks
    /// like), each rounded down to two digits; none without a stable step.
    fn sweep(base: &IntegratorConfig, dt_stable: f64) -> Vec<Self> {
        if !(dt_stable.is_finite() && dt_stable > 0.0) {
            return Vec::new();
        }
        [1.1, 0.7, 0.45]
            .into_iter()
            .map(|f| Self {
                dt: two_digits(f * dt_stable),
                ..Self::from_config(base)
            })
            .collect()
    }

    fn stepper<S: System>(&self, sys: &S, options: &Options) -> impl Stepper<S>
    where
        DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
    {
        FixedRk4::new(sys, self.dt, options.t_end, options.guard)
    }
}

/// RK4's stability region for the guard.
pub(crate) const RK4_REGION: Region = Region {
    amplification: rk4_amplification,
    reach: 3.0,
};

/// RK4 at the fixed steps `t_k = k dt` (no accumulated rounding; the last step may be
/// shorter), every stage evaluated with the input at its own time (the step does not stop at
/// the input's breakpoints). Its [`StabilityGuard`] estimates the fastest mode from a
/// finite-difference Jacobian every `interval` seconds and refuses or flags a step outside
/// RK4's stability region. Its stage buffers and the guard's Jacobian and eigenvalue
/// workspace are allocated once, at construction.
pub struct FixedRk4<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    dt: f64,
    t_end: f64,
    /// Steps taken.
    k: u64,
    guard: Guard<S>,
    /// The stages `k2`, `k3`, `k4` and a stage's argument.
    stages: [OVector<f64, S::Nx>; 4],
    /// The time sample at the step's midpoint.
    mid: S::Reference,
}

impl<S: System> FixedRk4<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// Steps of `dt` `[s]` to `t_end` `[s]` for `sys` under the guard `guard`.
    pub fn new(sys: &S, dt: f64, t_end: f64, guard: StabilityGuard) -> Self {
        let n = sys.nx();
        let zero = || OVector::<f64, S::Nx>::zeros_generic(n, nalgebra::U1);
        Self {
            dt,
            t_end,
            k: 0,
            guard: Guard::new(sys, guard, RK4_REGION),
            stages: [zero(), zero(), zero(), zero()],
            mid: sys.reference(0.0),
        }
    }
}

/// `|R(z)|` of classic RK4, `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`.
fn rk4_amplification(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

impl<S: System> Stepper<S> for FixedRk4<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    fn wants_analytic_jacobian(&self) -> bool {
        false
    }

    fn heeds_bound(&self) -> bool {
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
        let Some((rho, h_max)) = self.guard.check(sys, ws, obs, held, self.t_end, stats)? else {
            return Ok(());
        };
        let dt = self.dt;
        if dt > h_max {
            let err = Error::Unstable {
                method: "rk4",
                dt,
                lambda: rho,
                dt_max: h_max,
                t: obs.time(),
            };
            match self.guard.settings.on_unstable {
                OnUnstable::Error => return Err(err),
                OnUnstable::Warn => warn_once(stats, "step dt", obs.time(), || err.to_string()),
                OnUnstable::Ignore => {}
            }
        }
        Ok(())
    }

    #[inline]
    fn step(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        _bound: f64,
        reference: &mut S::Reference,
        x_new: &mut OVector<f64, S::Nx>,
        stats: &mut Stats,
    ) -> Result<Step, Error> {
        let (k, dt) = (self.k, self.dt);
        let t = k as f64 * dt;
        let t1 = ((k + 1) as f64 * dt).min(self.t_end);
        let h = t1 - t;
        let x = obs.state();
        // A steady input over the step is used at every stage; else each stage's own.
        let steady = sys.input_on(t, t1);
        let f_at = |s: f64| steady.unwrap_or_else(|| sys.input_at(s));
        let k1 = obs.rate();
        let (t_mid, f_mid) = (t + 0.5 * h, f_at(t + 0.5 * h));
        sys.reference_into(t_mid, &mut self.mid);
        let [k2, k3, k4, xs] = &mut self.stages;
        let half = 0.5 * h;
        xs.zip_zip_apply(x, k1, |s, x, k| *s = x + k * half);
        sys.rhs(ws, t_mid, &self.mid, xs, &f_mid, held, k2)?;
        xs.zip_zip_apply(x, k2, |s, x, k| *s = x + k * half);
        sys.rhs(ws, t_mid, &self.mid, xs, &f_mid, held, k3)?;
        // The trajectory at a step's end is the next step's start: sampled once.
        sys.reference_into(t1, reference);
        // The last stage sits on t1: with a steady input it uses the step's value.
        xs.zip_zip_apply(x, k3, |s, x, k| *s = x + k * h);
        sys.rhs(
            ws,
            t1,
            reference,
            xs,
            &steady.unwrap_or_else(|| sys.input_at(t1)),
            held,
            k4,
        )?;
        let sixth = h / 6.0;
        for i in 0..x.len() {
            x_new[i] = x[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * sixth;
        }
        stats.rhs_evaluations += 3;
        stats.steps += 1;
        self.k += 1;
        Ok(Step {
            t: t1,
            reference_ready: true,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::eigen::Eigenvalues;
    use super::super::guard::stable_step;
    use super::*;

    fn rk4_stable_step(eig: &[nalgebra::Complex<f64>]) -> (f64, f64) {
        stable_step(eig, RK4_REGION)
    }

    #[test]
    fn rk4_real_stability_limit() {
        let z = |x: f64| nalgebra::Complex::new(x, 0.0);
        assert!(rk4_amplification(z(-RK4_REAL_STABILITY_LIMIT + 1e-9)) <= 1.0);
        assert!(rk4_amplification(z(-RK4_REAL_STABILITY_LIMIT - 1e-6)) > 1.0);
        // A diagonal Jacobian with λ = −1e5: h_max = 2.785e-5.
        let mut jac = nalgebra::DMatrix::zeros(3, 3);
        jac[(0, 0)] = -1e5;
        jac[(1, 1)] = -1.0;
        let mut eigen = Eigenvalues::new(3);
        let (rho, h) = rk4_stable_step(eigen.compute(&jac, 10_000).unwrap());
        assert_eq!(rho, 1e5);
        assert!((h * 1e5 - RK4_REAL_STABILITY_LIMIT).abs() < 1e-9, "{h}");
    }

    /// The stable step of slow modes too (`|λ| < 3`, where the bisection's bracket `3/|λ|`
    /// exceeds a second), real and complex: `h* |λ|` is the limit along each ray.
    #[test]
    fn rk4_stable_step_of_slow_modes() {
        let real = nalgebra::Complex::new(-0.5, 0.0);
        let (rho, h) = rk4_stable_step(&[real]);
        assert_eq!(rho, 0.5);
        assert!((h * 0.5 - RK4_REAL_STABILITY_LIMIT).abs() < 1e-9, "{h}");
        // A damped oscillation of |λ| = 0.8 (the ray at 135°): h* is where |R(hλ)| crosses 1.
        let ray = nalgebra::Complex::new(-1.0, 1.0) * (0.8 / 2f64.sqrt());
        let (_, h) = rk4_stable_step(&[ray]);
        let z = ray * h;
        assert!((rk4_amplification(z) - 1.0).abs() < 1e-9, "{h}");
        assert!(rk4_amplification(ray * (h * 1.001)) > 1.0, "{h}");
    }
}
