//! The stability guard of the explicit steppers (RK4, DOPRI5): the fastest closed-loop modes
//! from the eigenvalues of a finite-difference Jacobian, every `interval` seconds, and the
//! largest step for which the method's stability function damps all of them. Each stepper
//! gives its own verdict on the step it takes.

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DefaultAllocator, Dim, OMatrix};

use super::eigen::Eigenvalues;
use super::{FdBuffers, fd_jacobian};
use crate::system::{Observed, System};
use crate::{Error, OnUnstable, StabilityGuard, Stats, Warning};

/// QR sweeps the guard's eigenvalues may take (nalgebra's `complex_eigenvalues` is unbounded:
/// a Jacobian the iteration cannot reduce would hang the run).
const GUARD_MAX_SWEEPS: usize = 10_000;

/// An explicit method's linear stability: `|R(z)|` of its stability function, and a reach
/// `r` beyond the region on every ray of the left half-plane (`|R| > 1` at `|z| = r`:
/// `every_region_ends_within_its_reach`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Region {
    /// `|R(z)|`.
    pub amplification: fn(Complex<f64>) -> f64,
    /// The bracket of the bisection along a ray.
    pub reach: f64,
}

/// Largest `h` such that `|R(hλ)| ≤ 1` for every eigenvalue `λ` that the integrator must
/// damp (`Re λ < 0`, `|λ|` above a millionth of the spectral radius). Returns
/// `(spectral radius, h_max)` of the eigenvalues `eig`.
pub(crate) fn stable_step(eig: &[Complex<f64>], region: Region) -> (f64, f64) {
    let amplification = region.amplification;
    let rho = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let mut h_max = f64::INFINITY;
    for l in eig.iter().filter(|l| l.re < 0.0 && l.norm() > 1e-6 * rho) {
        // |R(hλ)| ≤ 1 holds on [0, h*] and fails just after, and before the reach: bisection
        // for h*.
        let (mut lo, mut hi) = (0.0, region.reach / l.norm());
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if amplification(l * mid) <= 1.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        h_max = h_max.min(lo);
    }
    (rho, h_max)
}

/// A stepper's guard: its settings, the time of the next check, and the buffers of the
/// Jacobian and its eigenvalues (allocated once).
pub(crate) struct Guard<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    pub settings: StabilityGuard,
    region: Region,
    next: f64,
    jac: OMatrix<f64, S::Nx, S::Nx>,
    fd_buffers: FdBuffers<S>,
    eigen: Eigenvalues,
}

impl<S: System> Guard<S>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// The guard of a method with stability region `region` for `sys`.
    pub fn new(sys: &S, settings: StabilityGuard, region: Region) -> Self {
        let n = sys.nx();
        Self {
            settings,
            region,
            next: 0.0,
            jac: OMatrix::<f64, S::Nx, S::Nx>::zeros_generic(n, n),
            fd_buffers: FdBuffers::new(sys),
            eigen: Eigenvalues::new(n.value()),
        }
    }

    /// At an observed state before a step (none at `t_end`, after which no step follows):
    /// every `interval` seconds, unless told to ignore, the spectral radius and the largest
    /// stable step `(ρ, h*)`, recorded in `stats`. `None` between checks, or when the
    /// eigenvalues did not converge (a warning then says the state was not checked).
    ///
    /// # Errors
    /// A numerical fault of the Jacobian's evaluations.
    pub fn check(
        &mut self,
        sys: &S,
        ws: &mut S::Workspace,
        obs: &S::Observation,
        held: Option<&S::Held>,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<Option<(f64, f64)>, Error> {
        let t = obs.time();
        if !(t < t_end * (1.0 - 1e-12) && t >= self.next) {
            return Ok(None);
        }
        self.next += self.settings.interval;
        if self.settings.on_unstable == OnUnstable::Ignore {
            return Ok(None);
        }
        fd_jacobian(
            sys,
            ws,
            obs,
            held,
            false,
            stats,
            &mut self.fd_buffers,
            &mut self.jac,
        )?;
        let Some(eig) = self.eigen.compute(&self.jac, GUARD_MAX_SWEEPS) else {
            const UNCHECKED: &str = "stability guard: the Jacobian's eigenvalues";
            warn_once(stats, UNCHECKED, t, || {
                format!(
                    "{UNCHECKED} did not converge in {GUARD_MAX_SWEEPS} QR sweeps at t = {t} s: \
                     the step was not checked"
                )
            });
            return Ok(None);
        };
        let (rho, h_max) = stable_step(eig, self.region);
        stats.guard_checks += 1;
        stats.lambda_max = stats.lambda_max.max(rho);
        stats.dt_stable = stats.dt_stable.min(h_max);
        Ok(Some((rho, h_max)))
    }
}

/// Records the warning `message()` once per run: when none starts as `prefix` yet (the
/// message is only formatted then: the guard's checks allocate nothing after the first).
pub(crate) fn warn_once(stats: &mut Stats, prefix: &str, t: f64, message: impl FnOnce() -> String) {
    if stats
        .warnings
        .iter()
        .all(|w| !w.message.starts_with(prefix))
    {
        stats.warnings.push(Warning {
            t,
            message: message(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::super::dopri5::DOPRI5_REGION;
    use super::super::rk4::RK4_REGION;
    use super::*;

    /// Each region's reach lies beyond its boundary on every ray of the left half-plane, so
    /// the bisection's bracket holds the boundary (which `stable_step` takes for granted): `|R| > 1` at the reach, at the angles
    /// from the imaginary axis to the negative real axis.
    #[test]
    fn every_region_ends_within_its_reach() {
        for region in [RK4_REGION, DOPRI5_REGION] {
            for k in 0..=180 {
                let theta = std::f64::consts::FRAC_PI_2 * (1.0 + k as f64 / 180.0);
                let z = Complex::from_polar(region.reach, theta);
                assert!((region.amplification)(z) > 1.0, "θ = {theta}");
            }
        }
    }

    /// Undamped and growing modes (`Re λ ≥ 0`: an undamped one faster than the damped mode
    /// here) do not limit the step: the stable step is the damped fast mode's alone.
    #[test]
    fn only_damped_modes_limit_the_step() {
        let fast = Complex::new(-1e5, 0.0);
        let (_, alone) = stable_step(&[fast], RK4_REGION);
        let others = [fast, Complex::new(0.0, 2e5), Complex::new(1e3, 0.0)];
        let (rho, h) = stable_step(&others, RK4_REGION);
        assert_eq!((rho, h), (2e5, alone));
        // Damped a little, the fast oscillation limits it: RK4's region ends near 2.83 on
        // that ray.
        let (_, h) = stable_step(&[fast, Complex::new(-1.0, 2e5)], RK4_REGION);
        assert!((h * 2e5 - 2.828).abs() < 1e-3, "{}", h * 2e5);
    }
}
