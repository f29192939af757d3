//! What a sweep runs: the draws each run redoes (`--redraw`), the runs this process takes
//! (`--shard`), and the common time grid on which each run's ‖e‖ is kept.

use serde::{Deserialize, Serialize};
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Draws;

/// Number of intervals of the common time grid on which ‖e‖ is kept per run.
pub(super) const GRID_INTERVALS: usize = 500;

/// Which draws a Monte Carlo run redoes; the others keep run 0's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Redraw {
    /// The force realisation.
    pub force: bool,
    /// ΔJ and ΔB.
    pub uncertainty: bool,
    /// The initial perturbation (`initial.q_sigma`).
    pub initial: bool,
}

impl Redraw {
    /// Parses `force,uncertainty,initial` (any subset, or `all`/`none`).
    ///
    /// # Errors
    /// [`InputError::Argument`] naming the unknown word.
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let mut r = Self {
            force: false,
            uncertainty: false,
            initial: false,
        };
        for word in text.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            match word {
                "all" => {
                    r = Self {
                        force: true,
                        uncertainty: true,
                        initial: true,
                    }
                }
                "none" => {}
                "force" => r.force = true,
                "uncertainty" => r.uncertainty = true,
                "initial" => r.initial = true,
                other => {
                    return Err(InputError::Argument {
                        name: "--redraw".into(),
                        value: other.into(),
                        expected:
                            "a comma-separated subset of force, uncertainty, initial (or all, none)"
                                .into(),
                    });
                }
            }
        }
        Ok(r)
    }

    /// The `--redraw` words: `force,uncertainty,initial`, a subset, or `none`.
    pub fn words(&self) -> String {
        let words: Vec<&str> = [
            (self.force, "force"),
            (self.uncertainty, "uncertainty"),
            (self.initial, "initial"),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, w)| *w)
        .collect();
        if words.is_empty() {
            "none".into()
        } else {
            words.join(",")
        }
    }

    /// The stream indices of run `run`.
    pub fn draws(&self, run: u64) -> Draws {
        let pick = |b: bool| if b { run } else { 0 };
        Draws {
            force: pick(self.force),
            uncertainty: pick(self.uncertainty),
            initial: pick(self.initial),
            // A flight computer's sensor noise is redrawn by every run.
            sensors: run,
        }
    }
}

/// `--shard i/K`: this process runs the run indices `r` with `r mod K = i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based shard index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// Parses `i/K` with `0 ≤ i < K`.
    ///
    /// # Errors
    /// [`InputError::Argument`].
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let bad = || InputError::Argument {
            name: "--shard".into(),
            value: text.into(),
            expected: "i/K with integers 0 <= i < K, e.g. 0/4".into(),
        };
        let (i, k) = text.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = k.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// The common grid `t_k = k t_end / GRID_INTERVALS`.
pub(super) fn grid_times(t_end: f64) -> Vec<f64> {
    (0..=GRID_INTERVALS)
        .map(|k| t_end * k as f64 / GRID_INTERVALS as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_and_redraw_parse() {
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
        let r = Redraw::parse("force,initial").unwrap();
        assert!(r.force && r.initial && !r.uncertainty);
        assert_eq!(
            r.draws(7),
            Draws {
                force: 7,
                uncertainty: 0,
                initial: 7,
                sensors: 7,
            }
        );
        assert!(Redraw::parse("forces").is_err());
    }
}
