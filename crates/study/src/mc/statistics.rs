//! A sweep's summary: the claims' and the divergence's rates with their Wilson intervals, and
//! percentiles of every column.

use serde_json::{Value, json};

use super::McMeta;
use super::rows::RunRow;
use crate::run::num;

/// Nearest-rank percentile of sorted finite values.
pub(super) fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// The 5, 50 and 95 % percentiles, the range and the count of the finite values.
fn percentiles(values: impl Iterator<Item = f64>) -> Value {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    json!({
        "p5": num(percentile(&v, 5.0)),
        "p50": num(percentile(&v, 50.0)),
        "p95": num(percentile(&v, 95.0)),
        "min": num(v.first().copied().unwrap_or(f64::NAN)),
        "max": num(v.last().copied().unwrap_or(f64::NAN)),
        "n": v.len(),
    })
}

/// A claim's success rate over the runs that evaluated it, with its 95 % Wilson score
/// interval; `not_evaluated` counts the others (runs that ended before 3 s, interrupted runs
/// that had not violated the claim), which are neither successes nor failures.
fn claim_rate(verdicts: impl Iterator<Item = Option<bool>>) -> Value {
    let (mut successes, mut n, mut not_evaluated) = (0, 0, 0);
    for v in verdicts {
        match v {
            Some(holds) => {
                n += 1;
                successes += usize::from(holds);
            }
            None => not_evaluated += 1,
        }
    }
    let mut r = rate(successes, n);
    r["not_evaluated"] = json!(not_evaluated);
    r
}

/// The fraction of the `n` finished runs that diverged (status `diverged`: the error grew
/// past its start, or the run blew up or ran away), with its 95 % Wilson interval.
fn divergence_rate(diverged: usize, n: usize) -> Value {
    let mut r = rate(diverged, n);
    let map = r.as_object_mut().expect("an object");
    map.remove("successes");
    map.insert("diverged".into(), json!(diverged));
    r
}

/// A success rate `successes / n` with its 95 % Wilson score interval
/// `(p + z²/2n ± z √(p(1−p)/n + z²/4n²)) / (1 + z²/n)`, `z = Φ⁻¹(0.975)`.
fn rate(successes: usize, n: usize) -> Value {
    if n == 0 {
        return json!({"successes": 0, "n": 0, "rate": null, "wilson95": null});
    }
    let (k, n_f) = (successes as f64, n as f64);
    let z = 1.959_963_984_540_054;
    let p = k / n_f;
    let denom = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt() / denom;
    json!({"successes": successes, "n": n, "rate": p, "wilson95": [centre - half, centre + half]})
}

/// The Monte Carlo summary: success rates (with Wilson intervals) and percentiles.
pub(super) fn aggregate(meta: &McMeta, rows: &[RunRow]) -> Value {
    let n = rows.len();
    let both = |r: &RunRow| match (r.tracking.as_bool(), r.thrust.as_bool()) {
        (Some(false), _) | (_, Some(false)) => Some(false),
        (Some(true), Some(true)) => Some(true),
        _ => None,
    };
    let count = |status: &str| rows.iter().filter(|r| r.status == status).count();
    let interrupted = count("interrupted") > 0;
    let checkpoints = meta.scenario.checkpoints();
    let mut at = serde_json::Map::new();
    for (k, t) in checkpoints.iter().enumerate() {
        at.insert(
            format!("{t}"),
            percentiles(rows.iter().map(|r| r.e_norm_at[k])),
        );
    }
    let mut summary = json!({
        "status": if interrupted { "interrupted" } else { "ok" },
        "runs": n,
        "runs_requested": meta.runs,
        "statuses": {
            "ok": count("ok"),
            "diverged": count("diverged"),
            "failed": count("failed"),
            "interrupted": count("interrupted"),
        },
        "divergence": divergence_rate(count("diverged"), n - count("interrupted")),
        "redraw": meta.redraw,
        "seed": meta.scenario.seed,
        "success": {
            "e_norm_le_1e-6_after_3s": claim_rate(rows.iter().map(|r| r.tracking.as_bool())),
            "thrust_in_0_1_N": claim_rate(rows.iter().map(|r| r.thrust.as_bool())),
            "both": claim_rate(rows.iter().map(both)),
        },
        "e_norm_max_after_3s": percentiles(rows.iter().map(|r| r.e_norm_max_after_3s)),
        "e_norm_initial": percentiles(rows.iter().map(|r| r.e_norm_initial)),
        "e_norm_at": at,
        "thrust_min": percentiles(rows.iter().map(|r| r.thrust_min)),
        "thrust_max": percentiles(rows.iter().map(|r| r.thrust_max)),
        "joint_torque_absmax": percentiles(rows.iter().map(|r| r.joint_torque_absmax)),
        "scenario": serde_json::to_value(&meta.scenario).expect("scenario serialises"),
    });
    if meta.scenario.flight.is_some() {
        summary["propellant_kg"] =
            percentiles(rows.iter().map(|r| r.propellant_kg.unwrap_or(f64::NAN)));
    }
    summary
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_rates() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 5.0), 5.0);
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 95.0), 95.0);
        // Textbook 95 % Wilson score intervals (e.g. Brown, Cai & DasGupta 2001):
        // the centre correction shows at the ends (0/10 is not (0, 0), 10/10 not (1, 1)).
        for (k, n, lo, hi) in [
            (50, 100, 0.4038, 0.5962),
            (0, 10, 0.0, 0.2775),
            (9, 10, 0.5958, 0.9821),
            (10, 10, 0.7225, 1.0),
        ] {
            let r = rate(k, n);
            let ci = r["wilson95"].as_array().unwrap();
            let (got_lo, got_hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
            assert!(
                (got_lo - lo).abs() < 1e-4 && (got_hi - hi).abs() < 1e-4,
                "{k}/{n}: ({got_lo}, {got_hi}) vs ({lo}, {hi})"
            );
            assert_eq!(r["rate"].as_f64().unwrap(), k as f64 / n as f64);
        }
        assert!(rate(0, 0)["rate"].is_null());
        // Runs that did not evaluate a claim are neither successes nor failures.
        let r = claim_rate([Some(true), None, Some(false), None, Some(true)].into_iter());
        assert_eq!(
            (r["successes"].as_u64(), r["n"].as_u64()),
            (Some(2), Some(3))
        );
        assert_eq!(r["not_evaluated"].as_u64(), Some(2));
        let r = claim_rate([None, None].into_iter());
        assert!(r["rate"].is_null() && r["wilson95"].is_null());
        // The divergence rate counts diverged runs with the same interval.
        let r = divergence_rate(9, 10);
        assert_eq!(
            (r["diverged"].as_u64(), r["n"].as_u64()),
            (Some(9), Some(10))
        );
        assert!(r.get("successes").is_none());
        let ci = r["wilson95"].as_array().unwrap();
        assert!((ci[0].as_f64().unwrap() - 0.5958).abs() < 1e-4);
        assert!((ci[1].as_f64().unwrap() - 0.9821).abs() < 1e-4);
    }
}
