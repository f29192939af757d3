//! Step-size control shared by the adaptive steppers (ROS34PW2 and DOPRI5): the trial step
//! that lands on the driver's bound, the weighted error norm, Gustafsson's PI controller,
//! and the evaluation of a stage.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, OVector};
use spacemanip_disturbance::Force;

use crate::system::System;
use crate::{Error, Stats};

/// The step size of an adaptive stepper between attempts, and its PI memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StepControl {
    /// The next step size to try `[s]`.
    pub h: f64,
    /// The largest step `[s]`.
    pub h_max: f64,
    /// The previous accepted step's error norm (at least `1e-4`).
    pub err_prev: f64,
    /// The final time `[s]`, the scale of the underflow test.
    pub t_end: f64,
    /// `k = p̂ + 1` of an error estimate of order `p̂`: the PI exponents are `0.7/k`, `0.4/k`.
    pub k: f64,
}

/// One attempt's step: `h_step` `[s]` from `t` to `t1`, and the step `h` it was cut from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Trial {
    /// The step size tried `[s]`.
    pub h_step: f64,
    /// Where it ends `[s]` (exactly the bound on the last of the equal steps to it).
    pub t1: f64,
    /// The controller's step before landing on the bound `[s]`.
    pub h: f64,
}

impl StepControl {
    /// A controller starting at `min(h_max, 1e-5)` for an error estimate of order `k − 1`.
    pub fn new(h_max: f64, t_end: f64, k: f64) -> Self {
        Self {
            h: h_max.min(1e-5),
            h_max,
            err_prev: 1.0,
            t_end,
            k,
        }
    }

    /// The next attempt from `t` toward `bound` `[s]`: the way there is split into `n` equal
    /// steps rather than steps and a sliver, so that piecewise-constant inputs never jump
    /// inside a step.
    ///
    /// # Errors
    /// [`Error::StepSizeUnderflow`] at the state `x` when the step falls below
    /// `1e-14 max(t_end, 1)`.
    pub fn trial(&mut self, t: f64, bound: f64, x: &[f64]) -> Result<Trial, Error> {
        self.h = self.h.min(self.h_max);
        let h = self.h;
        let to_bound = bound - t;
        let n = (to_bound / h - 1e-9).ceil().max(1.0);
        let (h_step, t1) = if n == 1.0 {
            (to_bound, bound)
        } else {
            (to_bound / n, t + to_bound / n)
        };
        if h_step < 1e-14 * self.t_end.max(1.0) {
            return Err(Error::StepSizeUnderflow {
                t,
                h: h_step,
                state: x.to_vec(),
            });
        }
        Ok(Trial { h_step, t1, h })
    }

    /// The PI factor (Gustafsson) of the next step for the error norm `err` (∞: a trial point
    /// outside the model's domain), within `[0.2, 4]`.
    pub fn factor(&self, err: f64) -> f64 {
        if err == 0.0 {
            4.0
        } else if err.is_finite() {
            (0.9 * err.powf(-0.7 / self.k) * self.err_prev.powf(0.4 / self.k)).clamp(0.2, 4.0)
        } else {
            0.25
        }
    }

    /// After an accepted attempt `trial` with error norm `err` and factor `fac`: a step cut
    /// short by the bound does not shrink the next one.
    pub fn accept(&mut self, trial: &Trial, err: f64, fac: f64) {
        self.err_prev = err.max(1e-4);
        self.h = if trial.h_step < trial.h {
            trial.h.max(trial.h_step * fac)
        } else {
            trial.h_step * fac
        };
    }

    /// After a rejected attempt: at least halved.
    pub fn reject(&mut self, trial: &Trial, fac: f64) {
        self.h = trial.h_step * fac.min(0.5);
    }
}

/// The root mean square of `est_i / (atol + rtol max(|x_i|, |x_new_i|))`: the error norm of
/// a step from `x` to `x_new` with the local error estimate `est`.
pub(crate) fn error_norm(x: &[f64], x_new: &[f64], est: &[f64], atol: f64, rtol: f64) -> f64 {
    let sum: f64 = (0..x.len())
        .map(|i| {
            let sc = atol + rtol * x[i].abs().max(x_new[i].abs());
            (est[i] / sc).powi(2)
        })
        .sum();
    (sum / x.len() as f64).sqrt()
}

/// `f(t_c, x_c, out)`: a stage's rate written into `out`.
pub(crate) trait StageRate<Nx: nalgebra::Dim>:
    FnMut(f64, &OVector<f64, Nx>, &mut OVector<f64, Nx>) -> Result<(), Error>
where
    DefaultAllocator: Allocator<Nx>,
{
}

impl<Nx: nalgebra::Dim, F> StageRate<Nx> for F
where
    F: FnMut(f64, &OVector<f64, Nx>, &mut OVector<f64, Nx>) -> Result<(), Error>,
    DefaultAllocator: Allocator<Nx>,
{
}

/// A stage's rate `f(t_c, x_c)` for the adaptive steppers: the system's right-hand side at
/// the stage time, with the time sample taken into `reference`, the step's input `force`
/// (steady: the steps land on its breakpoints) and the held control, counted in `stats`.
pub(crate) fn stage_rate<'a, S: System>(
    sys: &'a S,
    ws: &'a mut S::Workspace,
    reference: &'a mut S::Reference,
    force: &'a Force,
    held: Option<&'a S::Held>,
    stats: &'a mut Stats,
) -> impl StageRate<S::Nx> + 'a
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    move |tc, xc, out| {
        stats.rhs_evaluations += 1;
        sys.reference_into(tc, reference);
        sys.rhs(ws, tc, reference, xc, force, held, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The way to a bound in equal steps; the last one exactly on it; underflow below
    /// `1e-14 max(t_end, 1)`.
    #[test]
    fn trials_land_on_the_bound_in_equal_steps() {
        let mut c = StepControl::new(1e-3, 25.0, 3.0);
        assert_eq!(c.h, 1e-5);
        // The step is capped at h_max = 1e-3: 1000 equal steps to the bound.
        c.h = 0.4;
        let t = c.trial(0.0, 1.0, &[]).unwrap();
        assert_eq!((t.h_step, t.t1, t.h), (1e-3, 1e-3, 1e-3));
        // ceil(1 / 0.4) = 3 steps of 1/3.
        c.h_max = 1.0;
        c.h = 0.4;
        let t = c.trial(0.0, 1.0, &[]).unwrap();
        assert_eq!((t.h_step, t.t1, t.h), (1.0 / 3.0, 1.0 / 3.0, 0.4));
        c.h = 2.0;
        let t = c.trial(0.5, 1.0, &[]).unwrap();
        assert_eq!((t.h_step, t.t1), (0.5, 1.0));
        assert_eq!(
            c.trial(1.0, 1.0 + 1e-14, &[2.0]),
            Err(Error::StepSizeUnderflow {
                t: 1.0,
                h: 1.0 + 1e-14 - 1.0,
                state: vec![2.0],
            })
        );
    }

    /// Gustafsson's factor: `0.9 err^(−0.7/k) err_prev^(0.4/k)` within `[0.2, 4]`; 4 at
    /// zero error, 1/4 at a failed trial; a truncated step does not shrink the next.
    #[test]
    fn the_pi_factor_and_its_updates() {
        let mut c = StepControl::new(1.0, 1.0, 5.0);
        c.err_prev = 0.5;
        let want = 0.9 * 0.3f64.powf(-0.14) * 0.5f64.powf(0.08);
        assert_eq!(c.factor(0.3), want);
        assert_eq!(c.factor(0.0), 4.0);
        assert_eq!(c.factor(f64::INFINITY), 0.25);
        assert_eq!(c.factor(1e-30), 4.0);
        assert_eq!(c.factor(1e30), 0.2);
        let trial = Trial {
            h_step: 0.1,
            t1: 0.1,
            h: 0.5,
        };
        c.accept(&trial, 1e-6, 2.0);
        assert_eq!((c.h, c.err_prev), (0.5, 1e-4));
        let full = Trial { h: 0.1, ..trial };
        c.accept(&full, 0.25, 2.0);
        assert_eq!((c.h, c.err_prev), (0.2, 0.25));
        // A full step accepted with a factor below 1 shrinks the next; a truncated one not.
        c.accept(&full, 0.95, 0.8);
        assert_eq!(c.h, 0.1 * 0.8);
        c.accept(&trial, 0.95, 0.8);
        assert_eq!(c.h, 0.5);
        c.reject(&full, 0.8);
        assert_eq!(c.h, 0.05);
        c.reject(&full, 0.3);
        assert_eq!(c.h, 0.1 * 0.3);
    }

    #[test]
    fn the_error_norm_is_a_weighted_root_mean_square() {
        let (atol, rtol) = (1e-3, 0.1);
        let want = (((0.5f64 / (1e-3 + 0.1 * 3.0)).powi(2) + 2.0f64.powi(2)) / 2.0).sqrt();
        let got = error_norm(&[1.0, 0.0], &[-3.0, 0.0], &[0.5, 2e-3], atol, rtol);
        assert!((got - want).abs() < 1e-15 * want, "{got} vs {want}");
    }
}
