//! Classic fixed-step RK4 with its stability guard.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

use super::eigen::Eigenvalues;
use super::{FdBuffers, Step, Stepper, fd_jacobian};
use crate::system::{Observed, System};
use crate::{Error, OnUnstable, StabilityGuard, Stats, Warning};

/// QR sweeps the guard's eigenvalues may take (nalgebra's `complex_eigenvalues` is unbounded:
/// a Jacobian the iteration cannot reduce would hang the run).
const GUARD_MAX_SWEEPS: usize = 10_000;

/// Real-axis stability limit of classic RK4: `|R(z)| ≤ 1` for `z ∈ [−2.785, 0]`.
pub const RK4_REAL_STABILITY_LIMIT: f64 = 2.785_293_563_405_282;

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
    guard: StabilityGuard,
    next_guard: f64,
    /// The stages `k2`, `k3`, `k4` and a stage's argument.
    stages: [OVector<f64, S::Nx>; 4],
    /// The time sample at the step's midpoint.
    mid: S::Reference,
    /// The guard's Jacobian and its buffers.
    jac: OMatrix<f64, S::Nx, S::Nx>,
    fd_buffers: FdBuffers<S>,
    /// The workspace of the Jacobian's eigenvalues.
    eigen: Eigenvalues,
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
            guard,
            next_guard: 0.0,
            stages: [zero(), zero(), zero(), zero()],
            mid: sys.reference(0.0),
            jac: OMatrix::<f64, S::Nx, S::Nx>::zeros_generic(n, n),
            fd_buffers: FdBuffers::new(sys),
            eigen: Eigenvalues::new(n.value()),
        }
    }
}

/// `|R(z)|` of classic RK4, `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`.
fn rk4_amplification(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

/// Largest `h` such that `|R(hλ)| ≤ 1` for every eigenvalue `λ` that the integrator must
/// damp (`Re λ < 0`, `|λ|` above a millionth of the spectral radius). Returns
/// `(spectral radius, h_max)` of the eigenvalues `eig`.
fn rk4_stable_step(eig: &[nalgebra::Complex<f64>]) -> (f64, f64) {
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

/// The stability guard at an observed state; an error if the policy says so. (Its
/// eigenvalues are computed in `eigen`, every `guard.interval` seconds; if their iteration
/// does not converge, a warning says the state was not checked.)
fn guard_check<S: System>(
    sys: &S,
    ws: &mut S::Workspace,
    obs: &S::Observation,
    dt: f64,
    held: Option<&S::Held>,
    guard: &StabilityGuard,
    stats: &mut Stats,
    buf: &mut FdBuffers<S>,
    jac: &mut OMatrix<f64, S::Nx, S::Nx>,
    eigen: &mut Eigenvalues,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    if guard.on_unstable == OnUnstable::Ignore {
        return Ok(());
    }
    fd_jacobian(sys, ws, obs, held, false, stats, buf, jac)?;
    let Some(eig) = eigen.compute(jac, GUARD_MAX_SWEEPS) else {
        const UNCHECKED: &str = "stability guard: the Jacobian's eigenvalues";
        if stats
            .warnings
            .iter()
            .all(|w| !w.message.starts_with(UNCHECKED))
        {
            stats.warnings.push(Warning {
                t: obs.time(),
                message: format!(
                    "{UNCHECKED} did not converge in {GUARD_MAX_SWEEPS} QR sweeps at t = {} s: \
                     the step was not checked",
                    obs.time()
                ),
            });
        }
        return Ok(());
    };
    let (rho, h_max) = rk4_stable_step(eig);
    stats.guard_checks += 1;
    stats.lambda_max = stats.lambda_max.max(rho);
    stats.dt_stable = stats.dt_stable.min(h_max);
    if dt > h_max {
        let err = Error::Unstable {
            method: "rk4",
            dt,
            lambda: rho,
            dt_max: h_max,
            t: obs.time(),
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
                        t: obs.time(),
                        message: err.to_string(),
                    });
                }
            }
            OnUnstable::Ignore => {}
        }
    }
    Ok(())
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
        let t = obs.time();
        // Before each step (not at the final state, after which none follows).
        if t < self.t_end * (1.0 - 1e-12) && t >= self.next_guard {
            guard_check(
                sys,
                ws,
                obs,
                self.dt,
                held,
                &self.guard,
                stats,
                &mut self.fd_buffers,
                &mut self.jac,
                &mut self.eigen,
            )?;
            self.next_guard += self.guard.interval;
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
    use super::*;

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
        let (rho, h) = rk4_stable_step(eigen.compute(&jac, GUARD_MAX_SWEEPS).unwrap());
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
