//! `spacemanip check SCENARIO.toml`: evaluates Theorem 1's hypotheses along a run —
//! `λ_min(Ĵ M⁻¹ Ĵᵀ)` against `a` (7), the two `|λ_min|` terms against `b1`, `b2` (8), `‖R‖`
//! against `W` (14), `‖d‖` against `α` (2) — and optionally estimates `a` as the paper
//! suggests (solve `f(q) = p_d(t)`, nominal `J` and `M`).

use std::ops::ControlFlow;
use std::path::Path;

use nalgebra::{DefaultAllocator, DimMin, DimMul, U3};
use serde_json::{Value, json};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_sim::hypotheses::{
    AEstimate, HypothesisChecker, HypothesisReport, HypothesisSample, estimate_a,
};
use spacemanip_sim::{
    Cancel, ClosedLoop, Eval, LoopState, LoopStorage, Observer, Summary, Trajectory,
};

use crate::console::Console;
use crate::run::num;
use spacemanip_report::figures::{Figure, Series, render};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::{Built, LoopVisitor, Scenario};

/// Errors of `check`.
pub enum CheckError {
    /// Bad input (exit 2).
    Input(InputError),
    /// The run or an evaluation failed numerically (exit 3); outputs up to then are written.
    Numerical(String),
    /// I/O (exit 1).
    Other(String),
}

/// Checks that `check` applies to `scenario` (the TSM law).
///
/// # Errors
/// [`InputError::Argument`].
pub fn applicable(scenario: &Scenario) -> Result<(), InputError> {
    if scenario.gains().is_none() {
        return Err(InputError::Argument {
            name: "controller.kind".into(),
            value: scenario.controller_name().into(),
            expected: "\"tsm\": the hypotheses are those of Theorem 1".into(),
        });
    }
    Ok(())
}

fn range(r: (f64, f64)) -> Value {
    json!([num(r.0), num(r.1)])
}

/// Runs the check and writes `check.csv`, `check.json` and `check_hypotheses.{png,svg}`.
///
/// # Errors
/// As [`CheckError`].
pub fn run(
    scenario: &Scenario,
    base: &Path,
    run_index: u64,
    estimate: bool,
    out: &Path,
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<(), CheckError> {
    let built = scenario.build(base, run_index).map_err(CheckError::Input)?;
    let checked = built.closed_loop.visit(CheckLoop {
        scenario,
        built: &built,
        estimate,
        cancel,
    })?;
    let Checked {
        report,
        samples,
        failure,
        a_est,
        summary,
        wall_s,
    } = checked;
    let g = scenario.gains().expect("applicable: the TSM law");
    let ff = report.first_failure;
    let doc = json!({
        "status": if failure.is_none() { "ok" } else { "failed" },
        "error": failure,
        "samples": report.samples,
        "constants": { "a": g.a, "b1": g.b1, "b2": g.b2, "w1": g.w1, "w2": g.w2, "f_bound": g.f_bound },
        "lambda_min_range": range(report.lambda_min_range),
        "b1_range": range(report.b1_range),
        "b2_range": range(report.b2_range),
        "r_over_w_max": num(report.r_over_w_max),
        "d_over_alpha_max": num(report.d_over_alpha_max),
        "tight_margin_min": num(report.tight_margin_min),
        "post_processing_ratio_max": num(report.post_processing_ratio_max),
        "first_failure": {
            "eq7_a": ff.eq7, "eq8_b1": ff.eq8_b1, "eq8_b2": ff.eq8_b2, "eq14_w": ff.eq14, "eq2_alpha": ff.eq2,
        },
        "hypotheses_hold": report.hypotheses_hold,
        "a_estimate": a_est.as_ref().map(|a| json!({
            "a": a.a, "t": a.t, "q": a.q, "a_max": a.a_max, "samples": a.samples,
        })),
        "run": {
            "e_norm_max_after_3s": summary.e_norm_max_after_settle.map(num),
            "thrust_max": num(summary.thrust_max),
            "t_final": summary.t_final,
        },
        "wall_s": wall_s,
        "scenario": serde_json::to_value(scenario).expect("scenario serialises"),
    });
    let io = CheckError::Other;
    let text = serde_json::to_string_pretty(&doc).expect("JSON") + "\n";
    write_atomic(&out.join("check.json"), text.as_bytes()).map_err(io)?;
    write_atomic(&out.join("check.csv"), &samples_csv(&samples)).map_err(CheckError::Other)?;
    if !samples.is_empty() {
        figure(out, &samples).map_err(CheckError::Other)?;
    }
    print_table(&report, &g, a_est.as_ref(), console);
    match failure {
        None => Ok(()),
        Some(m) => Err(CheckError::Numerical(m)),
    }
}

/// What a checked run gave.
struct Checked {
    report: HypothesisReport,
    samples: Vec<HypothesisSample>,
    failure: Option<String>,
    a_est: Option<AEstimate>,
    summary: Summary,
    wall_s: f64,
}

/// The check on the scenario's loop.
struct CheckLoop<'a> {
    scenario: &'a Scenario,
    built: &'a Built,
    estimate: bool,
    cancel: &'a Cancel,
}

impl LoopVisitor for CheckLoop<'_> {
    type Output = Result<Checked, CheckError>;

    fn visit<P, T>(
        self,
        cl: &ClosedLoop<P, AnyController, T>,
        x0: &LoopState<P::Nv>,
    ) -> Result<Checked, CheckError>
    where
        P: Plant,
        P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        let Self {
            scenario,
            built,
            estimate,
            cancel,
        } = self;
        let mut checker = HypothesisChecker::new(cl).map_err(|e| {
            CheckError::Input(InputError::Argument {
                name: "controller.kind".into(),
                value: scenario.controller_name().into(),
                expected: format!("the TSM law ({e})"),
            })
        })?;
        let mut monitor = crate::run::monitor_for(scenario);
        let interval = scenario.output.record_interval;
        let mut next = 0.0;
        let mut samples: Vec<HypothesisSample> = Vec::new();
        let mut sample_error = None;
        let start = std::time::Instant::now();
        let result = {
            let mut observers = |ev: &Eval<P>| -> ControlFlow<()> {
                monitor.observe(ev)?;
                checker.observe(ev)?;
                if ev.t >= next - 1e-9 * interval {
                    next = ((ev.t / interval + 1e-9).floor() + 1.0) * interval;
                    match HypothesisSample::from_eval(cl, ev) {
                        Ok(s) => samples.push(s),
                        Err(e) => {
                            sample_error = Some(e.to_string());
                            return ControlFlow::Break(());
                        }
                    }
                }
                ControlFlow::Continue(())
            };
            let options = spacemanip_sim::Options {
                cancel: Some(cancel.clone()),
                ..built.options.clone()
            };
            let mut stats = spacemanip_sim::Stats::default();
            let (result, _) =
                crate::flight::run_loop(built, cl, x0, &options, &mut observers, &mut stats, false);
            monitor.result(result).map(|()| stats)
        };
        let wall_s = start.elapsed().as_secs_f64();
        let report = checker.report();
        let a_est = if estimate {
            let times: Vec<f64> = (0..=250)
                .map(|k| scenario.integrator.t_end * k as f64 / 250.0)
                .collect();
            let q0 = cl.configuration(&cl.new_workspace(), x0);
            Some(
                estimate_a(cl.plant(), cl.trajectory(), &q0, &times)
                    .map_err(|e| CheckError::Numerical(e.to_string()))?,
            )
        } else {
            None
        };
        let failure = checker
            .error()
            .map(ToString::to_string)
            .or(sample_error)
            .or_else(|| result.as_ref().err().map(ToString::to_string));
        Ok(Checked {
            report,
            samples,
            failure,
            a_est,
            summary: monitor.summary(),
            wall_s,
        })
    }
}

fn samples_csv(samples: &[HypothesisSample]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "lambda_min",
        "a",
        "b1_term",
        "b1",
        "b2_term",
        "b2",
        "r_norm",
        "W",
        "d_norm",
        "alpha",
        "tight_margin",
        "s_norm",
    ])
    .expect("in-memory CSV");
    for s in samples {
        let f = |x: f64| format!("{x:e}");
        w.write_record([
            s.t.to_string(),
            f(s.lambda_min),
            f(s.a),
            f(s.b1_term),
            f(s.b1),
            f(s.b2_term),
            f(s.b2),
            f(s.r_norm),
            f(s.w_bound),
            f(s.d_norm),
            f(s.alpha),
            f(s.tight_margin()),
            f(s.s_norm),
        ])
        .expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

/// Each hypothesis as a log10 ratio that must be ≤ 0: `a/λ_min`, `b1_term/b1`, `b2_term/b2`,
/// `‖R‖/W`, `‖d‖/α`.
fn figure(out: &Path, samples: &[HypothesisSample]) -> Result<(), String> {
    let series =
        |label: &'static str, colour: usize, f: &dyn Fn(&HypothesisSample) -> f64| Series {
            label,
            points: samples.iter().map(|s| (s.t, f(s).log10())).collect(),
            colour,
        };
    let fig = Figure {
        stem: "check_hypotheses",
        title: "Theorem 1's hypotheses: log10 ratio, must be <= 0",
        x_label: "t [s]",
        y_label: "log10 ratio [-]",
        series: vec![
            series("(7) a / lambda_min", 0, &|s| s.a / s.lambda_min),
            series("(8) b1 term / b1", 1, &|s| s.b1_term / s.b1),
            series("(8) b2 term / b2", 2, &|s| s.b2_term / s.b2),
            series("(14) ||R|| / W", 3, &|s| s.r_norm / s.w_bound),
            series("(2) ||d|| / alpha", 4, &|s| s.d_norm / s.alpha),
        ],
        hline: Some(0.0),
    };
    render(out, &fig).map(|_| ())
}

fn print_table(
    r: &spacemanip_sim::hypotheses::HypothesisReport,
    g: &spacemanip_control::Gains,
    a: Option<&spacemanip_sim::hypotheses::AEstimate>,
    console: &dyn Console,
) {
    let first = |f: Option<f64>| f.map_or("never".to_string(), |t| format!("t = {t:.4} s"));
    let ff = r.first_failure;
    console.result(&format!(
        "{:<34} {:>12} {:>12} {:>10}   first failure",
        "hypothesis", "min", "max", "bound"
    ));
    console.result(&format!(
        "{:<34} {:>12.4e} {:>12.4e} {:>10}   {}",
        "(7)  lambda_min(J^ M^-1 J^T) >= a",
        r.lambda_min_range.0,
        r.lambda_min_range.1,
        g.a,
        first(ff.eq7)
    ));
    console.result(&format!(
        "{:<34} {:>12.4e} {:>12.4e} {:>10}   {}",
        "(8)  b1 term <= b1",
        r.b1_range.0,
        r.b1_range.1,
        g.b1,
        first(ff.eq8_b1)
    ));
    console.result(&format!(
        "{:<34} {:>12.4e} {:>12.4e} {:>10}   {}",
        "(8)  b2 term <= b2",
        r.b2_range.0,
        r.b2_range.1,
        g.b2,
        first(ff.eq8_b2)
    ));
    console.result(&format!(
        "{:<34} {:>12} {:>12.4e} {:>10}   {}",
        "(14) ||R|| / W <= 1",
        "",
        r.r_over_w_max,
        1,
        first(ff.eq14)
    ));
    console.result(&format!(
        "{:<34} {:>12} {:>12.4e} {:>10}   {}",
        "(2)  ||d|| / alpha <= 1",
        "",
        r.d_over_alpha_max,
        1,
        first(ff.eq2)
    ));
    console.result(&format!(
        "hypotheses hold along the run: {} ({} samples); min (lambda_min - b1 term - b2 term) = {:.4e}",
        if r.hypotheses_hold { "yes" } else { "NO" },
        r.samples,
        r.tight_margin_min
    ));
    if let Some(a) = a {
        console.result(&format!(
            "estimate of a (nominal J, M on f(q) = p_d(t), {} samples): min {:.4e} at t = {:.3} s, max {:.4e}",
            a.samples, a.a, a.t, a.a_max
        ));
    }
}
