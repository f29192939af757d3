//! End-effector disturbance forces for the space-manipulator simulations of
//! "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space".
//!
//! The paper's force (24) is `F = (0.3 + η1, 0.5 + η2)` `[N]`, world frame, with `η` a
//! Brownian-type process, `η(0) = 0`. It enters the plant through (23), `d = J_{e,xy}ᵀ F`
//! (that map lives in the model crate; this crate knows nothing of the robot). A force has
//! up to three components ([`Force`]): a planar robot's has two, `(x, y)`, and leaves `z` at
//! zero; a robot in space has three.
//!
//! A realisation lives on its **own time grid** of step `h_F` and is held constant within a
//! cell (zero-order hold), so that it does not change with the integrator's step; an
//! integrator that wants exact answers steps onto [`ForceSignal::next_breakpoint`].
//!
//! Generation is seeded by the caller: [`ForceProcess::realise`] takes `rng: &mut R`; the
//! library never creates or seeds a generator.
//!
//! ```
//! use rand::SeedableRng;
//! use spacemanip_disturbance::{ForceProcess, Increment};
//! let process = ForceProcess::brownian(&[0.3, 0.5], Increment::Paper, 1e-3).unwrap();
//! let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
//! let force = process.realise(25.0, &mut rng);
//! assert_eq!(force.at(0.0), [0.3, 0.5, 0.0]); // η(0) = 0
//! ```

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

mod config;

pub use config::{ForceConfig, ForceKind, ForceSource, InvalidConfig};

/// A world-frame force `[N]`: `(x, y, z)`; a planar process leaves `z = 0`.
pub type Force = [f64; 3];

/// Most components a force has.
pub const MAX_DIM: usize = 3;

/// `components` as a [`Force`], zero-padded.
///
/// # Panics
/// If there are more than [`MAX_DIM`] components.
pub fn force(components: &[f64]) -> Force {
    assert!(
        components.len() <= MAX_DIM,
        "a force has at most 3 components"
    );
    let mut f = [0.0; MAX_DIM];
    f[..components.len()].copy_from_slice(components);
    f
}

/// What can go wrong when building a force process.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is non-finite or out of range, or a force has no or more than three
    /// components (keys as [`ForceConfig`]'s).
    #[error(transparent)]
    InvalidSetting(#[from] InvalidConfig),
    /// A replayed series is empty, unordered or non-finite.
    #[error("replayed force series is invalid at row {row}: {reason}")]
    InvalidSeries {
        /// 0-based row of the series.
        row: usize,
        /// What is wrong.
        reason: String,
    },
}

/// How the Brownian increments of (24) are read (docs/interpretation.md). With
/// `X_k ~ N(0, 1)` independent per component and `t_k = k h_F`:
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Increment {
    /// The printed `dη = √t X dt` taken literally: `η_{k+1} = η_k + √t_k X_k h_F`.
    /// The spread depends on `h_F`. The default.
    #[default]
    Paper,
    /// Standard Brownian motion: `η_{k+1} = η_k + √h_F X_k`.
    Wiener,
    /// `dη = √t dW`: `η_{k+1} = η_k + √t_k √h_F X_k`.
    ScaledWiener,
}

/// A force process: how to produce a realisation [`ForceSignal`].
#[derive(Debug, Clone, PartialEq)]
pub enum ForceProcess {
    /// `F = mean + η(t)`, η Brownian with the given increment mode on a grid of step `h`.
    Brownian {
        /// The mean force `(0.3, 0.5)` `[N]` in the paper.
        mean: Force,
        /// Components that move (the others stay at their mean, zero for a planar robot's z).
        dim: usize,
        /// Increment mode.
        increment: Increment,
        /// Grid step `h_F` `[s]`.
        h: f64,
    },
    /// A constant force `[N]` (η ≡ 0).
    Constant(Force),
    /// Replay of a recorded series: at time `times[k]` the force becomes `values[k]` and is
    /// held until `times[k + 1]` (and after the last sample).
    Replay {
        /// Sample times `[s]`, strictly increasing, the first ≤ 0 or the force before it is
        /// `values[0]`.
        times: Vec<f64>,
        /// Forces `[N]`.
        values: Vec<Force>,
    },
}

impl ForceProcess {
    /// A Brownian process (24) around `mean` (1 to 3 components; each moves) on a grid of
    /// step `h` `[s]`.
    ///
    /// # Errors
    /// If `mean` has no or more than three components or is not finite, or `h` is not finite
    /// and > 0.
    pub fn brownian(mean: &[f64], increment: Increment, h: f64) -> Result<Self, Error> {
        let dim = mean.len();
        check_force("mean", mean)?;
        if !(h.is_finite() && h > 0.0) {
            return Err(InvalidConfig::number("h_f", h, "a finite grid step > 0 [s]").into());
        }
        Ok(Self::Brownian {
            mean: force(mean),
            dim,
            increment,
            h,
        })
    }

    /// A constant force (1 to 3 components).
    ///
    /// # Errors
    /// If it has no or more than three components, or one is not finite.
    pub fn constant(f0: &[f64]) -> Result<Self, Error> {
        check_force("f0", f0)?;
        Ok(Self::Constant(force(f0)))
    }

    /// A replayed series.
    ///
    /// # Errors
    /// If the series is empty, its times are not strictly increasing, or a value is not
    /// finite.
    pub fn replay(times: Vec<f64>, values: Vec<Force>) -> Result<Self, Error> {
        let bad = |row, reason: &str| {
            Err(Error::InvalidSeries {
                row,
                reason: reason.to_string(),
            })
        };
        if times.is_empty() || times.len() != values.len() {
            return bad(0, "expected at least one row, and as many times as forces");
        }
        for (k, (&t, f)) in times.iter().zip(&values).enumerate() {
            if !t.is_finite() || !f.iter().all(|x| x.is_finite()) {
                return bad(k, "expected finite t, F1, F2");
            }
            if k > 0 && t <= times[k - 1] {
                return bad(k, "expected strictly increasing times");
            }
        }
        Ok(Self::Replay { times, values })
    }

    /// Draws one realisation on `[0, t_end]` `[s]`. Only [`ForceProcess::Brownian`] draws
    /// from `rng`: one standard normal per moving component and grid cell, component 1
    /// first.
    pub fn realise<R: Rng + ?Sized>(&self, t_end: f64, rng: &mut R) -> ForceSignal {
        match self {
            Self::Brownian {
                mean,
                dim,
                increment,
                h,
            } => {
                let cells = (t_end / h).ceil().max(1.0) as usize + 1;
                let mut values = Vec::with_capacity(cells);
                let mut eta = [0.0f64; MAX_DIM];
                for k in 0..cells {
                    values.push(std::array::from_fn(|i| mean[i] + eta[i]));
                    let t = k as f64 * h;
                    let scale = match increment {
                        Increment::Paper => t.sqrt() * h,
                        Increment::Wiener => h.sqrt(),
                        Increment::ScaledWiener => (t * h).sqrt(),
                    };
                    for e in &mut eta[..*dim] {
                        let x: f64 = StandardNormal.sample(rng);
                        *e += scale * x;
                    }
                }
                ForceSignal::Grid { h: *h, values }
            }
            Self::Constant(f) => ForceSignal::Constant(*f),
            Self::Replay { times, values } => ForceSignal::Samples {
                times: times.clone(),
                values: values.clone(),
            },
        }
    }
}

fn check_force(name: &'static str, f: &[f64]) -> Result<(), Error> {
    if f.is_empty() || f.len() > MAX_DIM {
        let value = format!("{} numbers", f.len());
        return Err(InvalidConfig::new(name, value, "1 to 3 force components [N]").into());
    }
    if let Some(k) = f.iter().position(|v| !v.is_finite()) {
        let key = format!("{name}[{k}]");
        return Err(InvalidConfig::number(&key, f[k], "a finite force [N]").into());
    }
    Ok(())
}

/// One realisation of the force, piecewise constant in time (zero-order hold). Immutable.
#[derive(Debug, Clone, PartialEq)]
pub enum ForceSignal {
    /// The same force at every time.
    Constant(Force),
    /// `values[k]` on `[k h, (k + 1) h)`; the last value is held after the grid ends.
    Grid {
        /// Grid step `[s]`.
        h: f64,
        /// One force per cell `[N]`.
        values: Vec<Force>,
    },
    /// `values[k]` on `[times[k], times[k + 1])`.
    Samples {
        /// Change times `[s]`.
        times: Vec<f64>,
        /// Forces `[N]`.
        values: Vec<Force>,
    },
}

/// Relative tolerance used to decide on which side of a cell boundary a time lies: an
/// integrator that lands on `k h` up to rounding is taken to be exactly there.
const BOUNDARY_TOL: f64 = 1e-9;

impl ForceSignal {
    /// A constant force of 1 to 3 components (zero-padded).
    ///
    /// # Panics
    /// If there are more than three components.
    pub fn constant(components: &[f64]) -> Self {
        Self::Constant(force(components))
    }

    /// The force `[N]` at time `t` `[s]` (right-continuous: at a boundary, the new cell).
    pub fn at(&self, t: f64) -> Force {
        match self {
            Self::Constant(f) => *f,
            Self::Grid { h, values } => {
                // `as` truncates, which is `floor` on the non-negative values `max` leaves
                // (and maps NaN to 0): no call to libm's `floor` at every step.
                let k = (t / h + BOUNDARY_TOL).max(0.0) as usize;
                values[k.min(values.len() - 1)]
            }
            Self::Samples { times, values } => {
                let k = times.partition_point(|&tk| tk <= t + BOUNDARY_TOL * tk.abs().max(1.0));
                values[k.saturating_sub(1)]
            }
        }
    }

    /// The force held over the interval `(t0, t1)`, if it is constant there, i.e. if no
    /// breakpoint lies strictly inside it; `None` otherwise.
    pub fn on_interval(&self, t0: f64, t1: f64) -> Option<Force> {
        match self.next_breakpoint(t0) {
            Some(b) if b < t1 - BOUNDARY_TOL * t1.abs().max(1.0) => None,
            _ => Some(self.at(0.5 * (t0 + t1))),
        }
    }

    /// The first time `> t` `[s]` at which the force may jump, if any.
    pub fn next_breakpoint(&self, t: f64) -> Option<f64> {
        match self {
            Self::Constant(_) => None,
            Self::Grid { h, values } => {
                // floor(x) for x ≥ −1 without libm: truncation is floor for x ≥ 0, and every
                // x in [−1, 0) has floor −1.
                let x = t / h + BOUNDARY_TOL;
                let k = if x >= 0.0 { (x as u64) as f64 } else { -1.0 } + 1.0;
                (k < values.len() as f64).then(|| k * h)
            }
            Self::Samples { times, .. } => {
                let k = times.partition_point(|&tk| tk <= t + BOUNDARY_TOL * tk.abs().max(1.0));
                times.get(k).copied()
            }
        }
    }

    /// `max ‖F(t)‖₂` over the realisation `[N]`.
    pub fn max_norm(&self) -> f64 {
        let norm = |f: &Force| f[0].hypot(f[1]).hypot(f[2]);
        match self {
            Self::Constant(f) => norm(f),
            Self::Grid { values, .. } | Self::Samples { values, .. } => {
                values.iter().map(norm).fold(0.0, f64::max)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn zero_order_hold_and_breakpoints() {
        let s = ForceSignal::Grid {
            h: 0.1,
            values: vec![force(&[0.0, 0.0]), force(&[1.0, 1.0]), force(&[2.0, 2.0])],
        };
        assert_eq!(s.at(0.05), [0.0, 0.0, 0.0]);
        assert_eq!(s.at(0.1), [1.0, 1.0, 0.0]);
        assert_eq!(s.at(0.3 - 1e-15), [2.0, 2.0, 0.0]); // rounding at a boundary
        assert_eq!(s.at(7.0), [2.0, 2.0, 0.0]);
        assert_eq!(s.next_breakpoint(0.0), Some(0.1));
        assert_eq!(s.next_breakpoint(0.1), Some(0.2));
        assert_eq!(s.next_breakpoint(0.25), None);
        assert_eq!(s.on_interval(0.0, 0.1), Some([0.0, 0.0, 0.0]));
        assert!((s.max_norm() - 8f64.sqrt()).abs() < 1e-15);
        assert_eq!(s.on_interval(0.05, 0.15), None);
        // The value held on a later cell is the one at its middle, not at its start.
        assert_eq!(s.on_interval(0.1, 0.2), Some([1.0, 1.0, 0.0]));
        // Before the grid starts the next breakpoint is its start.
        assert_eq!(s.next_breakpoint(-0.05), Some(0.0));
    }

    #[test]
    fn replay_holds_samples() {
        let p =
            ForceProcess::replay(vec![0.0, 1.0], vec![[1.0, 2.0, 0.5], [3.0, 4.0, 0.0]]).unwrap();
        let s = p.realise(5.0, &mut Pcg64Mcg::seed_from_u64(0));
        assert_eq!(s.at(0.5), [1.0, 2.0, 0.5]);
        assert_eq!(s.at(1.0), [3.0, 4.0, 0.0]);
        assert_eq!(s.next_breakpoint(0.2), Some(1.0));
        assert!(ForceProcess::replay(vec![0.0, 0.0], vec![[0.0; 3]; 2]).is_err());
        // Each refusal on its own: no rows, a time without its force, a non-finite time, a
        // non-finite force component.
        let row = |times: Vec<f64>, values: Vec<Force>| match ForceProcess::replay(times, values) {
            Err(Error::InvalidSeries { row, .. }) => row,
            other => panic!("{other:?}"),
        };
        assert_eq!(row(vec![], vec![]), 0);
        assert_eq!(row(vec![0.0, 1.0], vec![[0.0; 3]]), 0);
        assert_eq!(row(vec![0.0, f64::NAN], vec![[0.0; 3]; 2]), 1);
        assert_eq!(
            row(vec![0.0, 1.0], vec![[0.0; 3], [0.0, f64::INFINITY, 0.0]]),
            1
        );
        assert_eq!(row(vec![0.0, 1.0, 0.5], vec![[0.0; 3]; 3]), 2);
        // A sample time is reached up to a relative rounding of 1e-9: at t = 1000 s a clock
        // 5e-7 s short of it (an accumulated step sum) holds the new sample, 5e-6 s short the
        // old one.
        let p = ForceProcess::replay(vec![0.0, 1000.0], vec![[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
            .unwrap();
        let s = p.realise(2000.0, &mut Pcg64Mcg::seed_from_u64(0));
        assert_eq!(s.at(1000.0 - 5e-7), [2.0, 0.0, 0.0]);
        assert_eq!(s.at(1000.0 - 5e-6), [1.0, 0.0, 0.0]);
        // The same relative tolerance for the breakpoints: reached up to rounding, the sample
        // at 1000 s is no longer ahead, and an interval ending within rounding of it holds.
        assert_eq!(s.next_breakpoint(999.0), Some(1000.0));
        assert_eq!(s.next_breakpoint(1000.0 - 5e-7), None);
        assert_eq!(s.next_breakpoint(1000.0 - 5e-6), Some(1000.0));
        assert_eq!(s.on_interval(900.0, 1000.0 + 5e-7), Some([1.0, 0.0, 0.0]));
        assert_eq!(s.on_interval(900.0, 1000.0 + 5e-6), None);
    }

    #[test]
    fn invalid_grid_step_is_named() {
        let err = ForceProcess::brownian(&[0.3, 0.5], Increment::Paper, 0.0).unwrap_err();
        assert!(err.to_string().contains("h_f"), "{err}");
        for bad in [&[][..], &[0.0; 4]] {
            let err = ForceProcess::brownian(bad, Increment::Paper, 1e-3).unwrap_err();
            assert!(err.to_string().contains("expected 1 to 3"), "{err}");
            assert!(err.to_string().starts_with("`mean` = "), "{err}");
        }
        assert!(ForceProcess::constant(&[0.0, f64::INFINITY]).is_err());
    }
}
