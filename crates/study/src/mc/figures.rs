//! A sweep's figures: the band of `log10 ‖e‖(t)` and the histogram of the largest thrust.

use std::collections::BTreeMap;
use std::path::Path;

use spacemanip_report::figures::{Figure, Series, render};

use super::rows::RunRow;
use super::statistics::percentile;

/// 5/50/95 % band of `log10 ‖e‖(t)` over the runs (at each time, over the runs still going:
/// a failed run has no values after its failure).
pub(super) fn band_figure(out: &Path, times: &[f64], rows: &[RunRow]) -> Result<(), String> {
    let mut bands = [Vec::new(), Vec::new(), Vec::new()];
    for (k, &t) in times.iter().enumerate() {
        let mut col: Vec<f64> = rows
            .iter()
            .map(|r| r.grid[k])
            .filter(|x| x.is_finite())
            .collect();
        if col.is_empty() {
            continue;
        }
        col.sort_by(f64::total_cmp);
        for (b, p) in bands.iter_mut().zip([5.0, 50.0, 95.0]) {
            b.push((t, percentile(&col, p)));
        }
    }
    let [p5, p50, p95] = bands;
    let fig = Figure {
        stem: "mc_log10_e_norm_band",
        title: "Monte Carlo: log10 ||e|| (5, 50, 95 % of runs)",
        x_label: "t [s]",
        y_label: "log10 ||e|| [-]",
        series: vec![
            Series {
                label: "95 %",
                points: p95,
                colour: 1,
            },
            Series {
                label: "50 %",
                points: p50,
                colour: 0,
            },
            Series {
                label: "5 %",
                points: p5,
                colour: 2,
            },
        ],
        hline: Some(-6.0),
    };
    render(out, &fig).map(|_| ())
}

/// Histogram of the largest applied thruster force per run, as a step line.
pub(super) fn histogram_figure(out: &Path, rows: &[RunRow]) -> Result<(), String> {
    // Diverged runs reach absurd forces: the histogram is over the runs that finished, on a
    // log scale (some finished runs still command enormous thrusts).
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r.status == "ok")
        .map(|r| r.thrust_max.log10())
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return Ok(());
    }
    let title = format!(
        "Monte Carlo: largest applied thruster force ({} finished runs of {})",
        v.len(),
        rows.len()
    );
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let bins = 30usize;
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for &x in &v {
        let k = (((x - lo) / width) as usize).min(bins - 1);
        *counts.entry(k).or_default() += 1;
    }
    let mut points = Vec::new();
    for k in 0..bins {
        let c = counts.get(&k).copied().unwrap_or(0) as f64;
        let x0 = lo + k as f64 * width;
        points.push((x0, c));
        points.push((x0 + width, c));
    }
    let fig = Figure {
        stem: "mc_thrust_max_histogram",
        title: &title,
        x_label: "log10 max_i,t v_i [log10 N]",
        y_label: "runs",
        series: vec![Series {
            label: "",
            points,
            colour: 0,
        }],
        hline: None,
    };
    render(out, &fig).map(|_| ())
}
