//! The paper's two claims (Section 4, Figs 2–10), in one place: every command that reports
//! them (`sim`, `mc`, `compare`, `tune`) takes the thresholds and the verdicts from here.
//!
//! 1. **Tracking**: `‖e(t)‖ ≤ 1e-6` for every `t ≥ 3` s (Fig. 2).
//! 2. **Thrust**: `0 ≤ v_i ≤ 1` N for the post-processed thruster forces `v1..v8` over the
//!    whole run (Figs 3–10).
//!
//! A claim is a statement about a whole run, so a verdict needs one: a violation observed is
//! final ([`Verdict::Fails`]), a claim *holds* only on a run that reached its end, and a run
//! that diverged ([`RunEnd`]: its error grew, or its state ran away) or failed numerically
//! (singular `Ĵ`, …) fails both claims whenever it did. A run that ends before 3 s (`integrator.t_end < 3`) has no data for
//! the tracking claim, and an interrupted run that has not violated a claim has not
//! established it: both are [`Verdict::NotEvaluated`], `null` in JSON, and are left out of a
//! Monte Carlo's success rates (they are neither successes nor failures).

use serde_json::Value;
use spacemanip_sim::{Error as SimError, Summary};

/// The tracking claim's settling time `[s]`: `‖e‖` is bounded for `t ≥ SETTLE_TIME`.
pub const SETTLE_TIME: f64 = 3.0;
/// The tracking claim's bound on `‖e‖` `[m, rad]`.
pub const E_NORM_BOUND: f64 = 1e-6;
/// The thrust claim's range of every applied thruster force `[N]`.
pub const THRUST_RANGE: (f64, f64) = (0.0, 1.0);

/// How a run ended: its `status` in every output (`summary.json`, `runs.csv`, the tables of
/// `compare`, `converge` and `tune`) and what the claims make of it.
///
/// A run **diverged** when the loop did not hold the error it started with: it reached
/// `t_end` with `‖e(t_end)‖ > max(‖e(0)‖, 1e-6)` (the tracking claim's bound, so that a run
/// starting on the trajectory is not called diverged for an error it is allowed), or its
/// state stopped being finite, or the adaptive step size underflowed (the solution ran away
/// faster than any step can follow), or it passed the runaway cut-off (`integrator.runaway`:
/// by default `‖e‖ > B = 1000 max(‖e(0)‖, 1e-3)` or `‖ė‖ > B / 1 ms`), where it stops. Other
/// numerical failures (a singular `Ĵ`, a rank-deficient `B̂`, `M` not positive definite, a
/// step outside RK4's stability region) are **failed**: the simulation, not necessarily the law, could not go on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunEnd {
    /// The run reached `t_end` and kept its error.
    Completed,
    /// The loop diverged at time `t` `[s]` (`t_end` for a run that reached it).
    Diverged {
        /// Time at which the divergence was seen `[s]`.
        t: f64,
        /// Whether the run reached `t_end` (its error grew) rather than stopping there.
        reached_end: bool,
    },
    /// A numerical failure at time `t` `[s]`.
    Failed {
        /// Time of the failure `[s]`.
        t: f64,
    },
    /// Stopped from outside (Ctrl-C, SIGTERM) at time `t` `[s]`.
    Interrupted {
        /// Time reached `[s]`.
        t: f64,
    },
}

impl RunEnd {
    /// How a run that returned `error` (or none) ended, from its summary.
    pub fn of(error: Option<&SimError>, summary: &Summary) -> Self {
        match error {
            None if !(summary.e_norm_final <= summary.e_norm_initial.max(E_NORM_BOUND)) => {
                Self::Diverged {
                    t: summary.t_final,
                    reached_end: true,
                }
            }
            None => Self::Completed,
            Some(SimError::Interrupted { t }) => Self::Interrupted { t: *t },
            Some(
                e @ (SimError::NonFinite { .. }
                | SimError::StepSizeUnderflow { .. }
                | SimError::Runaway(_)),
            ) => Self::Diverged {
                t: e.time().unwrap_or(summary.t_final),
                reached_end: false,
            },
            Some(e) => Self::Failed {
                t: e.time().unwrap_or(summary.t_final),
            },
        }
    }

    /// `"ok"`, `"diverged"`, `"failed"` or `"interrupted"`.
    pub fn status(self) -> &'static str {
        match self {
            Self::Completed => "ok",
            Self::Diverged { .. } => "diverged",
            Self::Failed { .. } => "failed",
            Self::Interrupted { .. } => "interrupted",
        }
    }
}

/// The verdict on one claim.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The run reached its end and the claim held throughout.
    Holds,
    /// The claim was violated (or the run failed numerically).
    Fails,
    /// The run has no data that could settle the claim; the reason, for people.
    NotEvaluated(String),
}

impl Verdict {
    /// `true`, `false` or `null`.
    pub fn json(&self) -> Value {
        match self {
            Self::Holds => Value::Bool(true),
            Self::Fails => Value::Bool(false),
            Self::NotEvaluated(_) => Value::Null,
        }
    }

    /// `Some(holds)`, or `None` if not evaluated.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Self::Holds => Some(true),
            Self::Fails => Some(false),
            Self::NotEvaluated(_) => None,
        }
    }

    /// `"holds"`, `"does NOT hold"` or `"not evaluated (…)"`.
    pub fn describe(&self) -> String {
        match self {
            Self::Holds => "holds".into(),
            Self::Fails => "does NOT hold".into(),
            Self::NotEvaluated(why) => format!("not evaluated ({why})"),
        }
    }

    /// The CSV cell: `true`, `false`, or empty when not evaluated.
    pub fn csv(&self) -> &'static str {
        match self {
            Self::Holds => "true",
            Self::Fails => "false",
            Self::NotEvaluated(_) => "",
        }
    }

    /// Reads [`Verdict::csv`] back (`None` for anything else).
    pub fn from_csv(cell: &str) -> Option<Self> {
        match cell {
            "true" => Some(Self::Holds),
            "false" => Some(Self::Fails),
            "" => Some(Self::NotEvaluated("not evaluated in the shard".into())),
            _ => None,
        }
    }
}

/// Both claims of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// `‖e‖ ≤ 1e-6` for `t ≥ 3` s.
    pub tracking: Verdict,
    /// `0 ≤ v_i ≤ 1` N.
    pub thrust: Verdict,
}

impl Claims {
    /// The verdicts on a run that ended as `end`, from its [`Summary`] (every accepted step).
    pub fn evaluate(summary: &Summary, end: RunEnd) -> Self {
        let tracking = match (summary.e_norm_max_after_settle, end) {
            (_, RunEnd::Failed { .. } | RunEnd::Diverged { .. }) => Verdict::Fails,
            (Some(e), _) if !(e <= E_NORM_BOUND) => Verdict::Fails,
            (Some(_), RunEnd::Completed) => Verdict::Holds,
            (_, RunEnd::Interrupted { t }) => {
                Verdict::NotEvaluated(format!("the run was interrupted at t = {t} s"))
            }
            (None, RunEnd::Completed) => Verdict::NotEvaluated(format!(
                "the run ends at {} s, before t = {SETTLE_TIME} s",
                summary.t_final
            )),
        };
        let violated = summary.observations > 0
            && !(summary.thrust_min >= THRUST_RANGE.0 && summary.thrust_max <= THRUST_RANGE.1);
        let thrust = match end {
            RunEnd::Failed { .. } | RunEnd::Diverged { .. } => Verdict::Fails,
            _ if violated => Verdict::Fails,
            RunEnd::Completed if summary.observations > 0 => Verdict::Holds,
            RunEnd::Completed => Verdict::NotEvaluated("no accepted step".into()),
            RunEnd::Interrupted { t } => {
                Verdict::NotEvaluated(format!("the run was interrupted at t = {t} s"))
            }
        };
        Self { tracking, thrust }
    }

    /// The JSON object of `summary.json`'s `claims`.
    pub fn json(&self) -> Value {
        serde_json::json!({
            "e_norm_le_1e-6_after_3s": self.tracking.json(),
            "thrust_in_0_1_N": self.thrust.json(),
        })
    }

    /// The margin of `tune` over this run: decades of tracking margin
    /// `log10(1e-6 / max_{t≥3} ‖e‖)` or newtons of thrust margin `1 N − max v_i`, whichever
    /// is tighter, and the violation `min v_i < 0` if there is one; `−∞` for a run that failed
    /// or has no tracking data (a run that diverged but reached its end keeps its margin: its
    /// `‖e(t_end)‖ > 1e-6` makes it negative). The lower end of `0 ≤ v_i` counts only when violated:
    /// push-only (clip-and-double) thrusters sit at exactly 0 N whenever they are off, so its
    /// slack is 0 for every gain set and would make every feasible margin 0.
    pub fn margin(summary: &Summary, end: RunEnd) -> f64 {
        let below = summary.thrust_min - THRUST_RANGE.0;
        match (end, summary.e_norm_max_after_settle) {
            (
                RunEnd::Completed
                | RunEnd::Diverged {
                    reached_end: true, ..
                },
                Some(e),
            ) => (E_NORM_BOUND / e)
                .log10()
                .min(THRUST_RANGE.1 - summary.thrust_max)
                .min(if below < 0.0 { below } else { f64::INFINITY }),
            _ => f64::NEG_INFINITY,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(e_max: Option<f64>, thrust: (f64, f64), t_final: f64) -> Summary {
        Summary {
            e_norm_max_after_settle: e_max,
            thrust_min: thrust.0,
            thrust_max: thrust.1,
            t_final,
            observations: 10,
            ..Summary::default()
        }
    }

    #[test]
    fn a_completed_run_is_judged_on_its_data() {
        let ok = summary(Some(1e-7), (0.0, 0.9), 25.0);
        let c = Claims::evaluate(&ok, RunEnd::Completed);
        assert_eq!((c.tracking, c.thrust), (Verdict::Holds, Verdict::Holds));
        // Exactly at the bounds still holds; just above does not.
        let edge = summary(Some(1e-6), (0.0, 1.0), 25.0);
        let c = Claims::evaluate(&edge, RunEnd::Completed);
        assert_eq!((c.tracking, c.thrust), (Verdict::Holds, Verdict::Holds));
        let over = summary(Some(1.0000001e-6), (-1e-9, 0.5), 25.0);
        let c = Claims::evaluate(&over, RunEnd::Completed);
        assert_eq!((c.tracking, c.thrust), (Verdict::Fails, Verdict::Fails));
        let high = summary(Some(1e-7), (0.0, 1.0 + 1e-12), 25.0);
        assert_eq!(
            Claims::evaluate(&high, RunEnd::Completed).thrust,
            Verdict::Fails
        );
        // A NaN error is no proof of tracking.
        let nan = summary(Some(f64::NAN), (0.0, 0.5), 25.0);
        assert_eq!(
            Claims::evaluate(&nan, RunEnd::Completed).tracking,
            Verdict::Fails
        );
    }

    #[test]
    fn issue_14_a_run_ending_before_3_s_does_not_evaluate_the_tracking_claim() {
        let short = summary(None, (0.0, 0.5), 0.2);
        let c = Claims::evaluate(&short, RunEnd::Completed);
        assert_eq!(c.tracking.json(), Value::Null);
        assert_eq!(
            c.tracking.describe(),
            "not evaluated (the run ends at 0.2 s, before t = 3 s)"
        );
        assert_eq!(c.thrust, Verdict::Holds);
        assert_eq!(Claims::margin(&short, RunEnd::Completed), f64::NEG_INFINITY);
    }

    fn ended(e0: f64, e_final: f64) -> Summary {
        Summary {
            e_norm_initial: e0,
            e_norm_final: e_final,
            t_final: 20.0,
            ..summary(Some(e_final), (0.0, 0.5), 20.0)
        }
    }

    #[test]
    fn issue_25_a_run_whose_error_grew_diverged() {
        // ‖e‖ from 0.09 m to 1.6 m: diverged at t_end, and no claim holds on it.
        let end = RunEnd::of(None, &ended(0.09, 1.6));
        assert_eq!(
            end,
            RunEnd::Diverged {
                t: 20.0,
                reached_end: true
            }
        );
        assert_eq!(end.status(), "diverged");
        let c = Claims::evaluate(&ended(0.09, 1.6), end);
        assert_eq!((c.tracking, c.thrust), (Verdict::Fails, Verdict::Fails));
        // Its margin is its own (negative: ‖e‖ ended above 1e-6), not −∞: tune still ranks it.
        let m = Claims::margin(&ended(0.09, 1.6), end);
        assert!(m < 0.0 && m.is_finite(), "{m}");
        // Kept (and exactly kept) is ok; so is an error within the claim's bound from a
        // start on the trajectory; a NaN final error is no proof of anything.
        assert_eq!(RunEnd::of(None, &ended(0.09, 0.09)), RunEnd::Completed);
        assert_eq!(RunEnd::of(None, &ended(0.0, 1e-6)), RunEnd::Completed);
        assert_eq!(
            RunEnd::of(None, &ended(0.0, 1.0000001e-6)).status(),
            "diverged"
        );
        assert_eq!(
            RunEnd::of(None, &ended(0.09, f64::NAN)).status(),
            "diverged"
        );
        // A state that stops being finite, or a step that underflows, is a divergence at its
        // time; a singular Ĵ is a failure; an interrupt is neither.
        let s = ended(0.09, 0.01);
        let non_finite = SimError::NonFinite {
            what: "state",
            t: 4.5,
            state: vec![],
        };
        let blown = RunEnd::of(Some(&non_finite), &s);
        assert_eq!(
            blown,
            RunEnd::Diverged {
                t: 4.5,
                reached_end: false
            }
        );
        assert_eq!(Claims::margin(&s, blown), f64::NEG_INFINITY);
        let underflow = SimError::StepSizeUnderflow {
            t: 0.459,
            h: 1.6e-13,
            state: vec![],
        };
        assert_eq!(
            RunEnd::of(Some(&underflow), &s),
            RunEnd::Diverged {
                t: 0.459,
                reached_end: false
            }
        );
        let singular = SimError::JacobianSingular {
            t: 2.0,
            det: 0.0,
            state: vec![],
        };
        assert_eq!(RunEnd::of(Some(&singular), &s), RunEnd::Failed { t: 2.0 });
        let stop = SimError::Interrupted { t: 3.0 };
        assert_eq!(RunEnd::of(Some(&stop), &s).status(), "interrupted");
    }

    #[test]
    fn a_failed_run_fails_both_claims_whenever_it_failed() {
        for (e_max, t) in [(None, 0.5), (Some(1e-8), 7.0)] {
            let c = Claims::evaluate(&summary(e_max, (0.0, 0.5), t), RunEnd::Failed { t });
            assert_eq!((c.tracking, c.thrust), (Verdict::Fails, Verdict::Fails));
        }
    }

    #[test]
    fn an_interrupted_run_fails_only_what_it_violated() {
        let end = RunEnd::Interrupted { t: 4.0 };
        let c = Claims::evaluate(&summary(Some(1e-8), (0.0, 0.5), 4.0), end);
        assert!(c.tracking.as_bool().is_none() && c.thrust.as_bool().is_none());
        assert!(c.thrust.describe().contains("interrupted at t = 4 s"));
        let c = Claims::evaluate(&summary(Some(2e-6), (0.0, 1.5), 4.0), end);
        assert_eq!((c.tracking, c.thrust), (Verdict::Fails, Verdict::Fails));
    }

    #[test]
    fn margin_is_the_tightest_of_tracking_and_thrust() {
        // log10(1e-6 / 1e-8) = 2 decades; 1 − 0.7 = 0.3 N; min v = 0 N is no margin.
        let s = summary(Some(1e-8), (0.0, 0.7), 25.0);
        assert!((Claims::margin(&s, RunEnd::Completed) - 0.3).abs() < 1e-15);
        let s = summary(Some(1e-6 / 10f64.powf(0.25)), (0.0, 0.1), 25.0);
        assert!((Claims::margin(&s, RunEnd::Completed) - 0.25).abs() < 1e-12);
        // A negative thrust is a violation by its size.
        let s = summary(Some(1e-8), (-0.05, 0.7), 25.0);
        assert!((Claims::margin(&s, RunEnd::Completed) + 0.05).abs() < 1e-15);
        let s = summary(Some(1e-8), (0.0, 1.4), 25.0);
        assert!((Claims::margin(&s, RunEnd::Completed) + 0.4).abs() < 1e-12);
        let s = summary(Some(1e-6 * 10f64.powf(0.2)), (0.5, 0.7), 25.0);
        assert!((Claims::margin(&s, RunEnd::Completed) + 0.2).abs() < 1e-12);
        assert_eq!(
            Claims::margin(&s, RunEnd::Failed { t: 3.5 }),
            f64::NEG_INFINITY
        );
    }

    #[test]
    fn csv_cells_round_trip() {
        for v in [Verdict::Holds, Verdict::Fails] {
            assert_eq!(Verdict::from_csv(v.csv()), Some(v));
        }
        assert_eq!(
            Verdict::from_csv("").and_then(|v| v.as_bool()),
            None::<bool>
        );
        assert!(Verdict::from_csv("yes").is_none());
    }
}
