//! `spacemanip converge SCENARIO.toml`: accuracy is measured, not assumed. Runs each
//! integrator setting and a fine-step RK4 reference on the same scenario (same force, same
//! model error) and reports `‖e‖` at 1, 3, 10, 25 s, the largest thrust, the cost, and the
//! relative difference to the reference.

use std::path::Path;

use rayon::prelude::*;
use serde_json::json;

use crate::commands::run::{Outcome, execute, num};
use crate::config::error::InputError;
use crate::config::scenario::Scenario;
use crate::present::output::write_atomic;
use spacemanip_sim::{Cancel, MethodKind, OnUnstable};

/// One integrator setting.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Label for the table.
    pub label: String,
    /// The method.
    pub method: MethodKind,
    /// RK4 step `[s]`.
    pub dt: f64,
    /// Rosenbrock tolerances.
    pub rtol: f64,
    /// Rosenbrock tolerances.
    pub atol: f64,
}

/// The default sweep: the Rosenbrock method at six tolerance pairs (among them the
/// library default `1e-4`/`1e-8` and `configs/paper.toml`'s `1e-5`/`1e-9`), RK4 at the two stable
/// steps around the stability limit and one just outside it (run with `on_unstable = warn`,
/// to show what a silent wrong answer looks like).
pub fn default_settings() -> Vec<Setting> {
    let ros = |rtol: f64, atol: f64| Setting {
        label: format!("rosenbrock rtol={rtol:e} atol={atol:e}"),
        method: MethodKind::Rosenbrock,
        dt: 0.0,
        rtol,
        atol,
    };
    let rk4 = |dt: f64| Setting {
        label: format!("rk4 dt={dt:e}"),
        method: MethodKind::Rk4,
        dt,
        rtol: 0.0,
        atol: 0.0,
    };
    vec![
        ros(1e-4, 1e-8),
        ros(3e-5, 3e-9),
        ros(1e-5, 1e-9),
        ros(3e-6, 3e-10),
        ros(1e-6, 1e-10),
        ros(1e-7, 1e-11),
        rk4(1.2e-5),
        rk4(8e-6),
        rk4(5e-6),
    ]
}

fn variant(base: &Scenario, s: &Setting) -> Scenario {
    let mut sc = base.clone();
    sc.integrator.method = s.method;
    if s.method == MethodKind::Rk4 {
        sc.integrator.dt = s.dt;
        sc.integrator.on_unstable = OnUnstable::Warn;
    } else {
        sc.integrator.rtol = s.rtol;
        sc.integrator.atol = s.atol;
    }
    sc
}

fn e_at(o: &Outcome, t: f64) -> f64 {
    o.summary
        .e_norm_at
        .iter()
        .find(|(tt, _)| *tt == t)
        .map_or(f64::NAN, |(_, v)| *v)
}

/// Runs the sweep and the reference; prints the table; writes `converge.csv` and
/// `converge.json` to `out`.
///
/// # Errors
/// Bad input, or I/O (as a message in `Err(Err(..))`).
pub fn run(
    scenario: &Scenario,
    base: &Path,
    reference_dt: f64,
    settings: &[Setting],
    out: &Path,
    cancel: &Cancel,
) -> Result<(), Result<InputError, String>> {
    if !(reference_dt.is_finite() && reference_dt > 0.0) {
        return Err(Ok(InputError::Argument {
            name: "--reference-dt".into(),
            value: reference_dt.to_string(),
            expected: "a step > 0 [s]".into(),
        }));
    }
    let reference = Setting {
        label: format!("reference rk4 dt={reference_dt:e}"),
        method: MethodKind::Rk4,
        dt: reference_dt,
        rtol: 0.0,
        atol: 0.0,
    };
    let all: Vec<Setting> = std::iter::once(reference)
        .chain(settings.iter().cloned())
        .collect();
    let mut built = Vec::new();
    for s in &all {
        let sc = variant(scenario, s);
        let b = sc.build(base, 0).map_err(Ok)?;
        built.push((sc, b));
    }
    // Longest first (the reference), so the two cores stay busy.
    let outcomes: Vec<Outcome> = built
        .par_iter()
        .map(|(sc, b)| execute(sc, b, None, false, cancel))
        .collect();
    let times: Vec<f64> = scenario.checkpoints();
    let r = &outcomes[0];
    let rel = |o: &Outcome, t: f64| (e_at(o, t) - e_at(r, t)).abs() / e_at(r, t);

    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = vec!["setting".into(), "status".into()];
    header.extend(times.iter().map(|t| format!("e_norm_at_{t}")));
    header.extend(times.iter().map(|t| format!("rel_diff_at_{t}")));
    header.extend(
        [
            "thrust_max",
            "steps",
            "rhs_evaluations",
            "chattering",
            "wall_s",
        ]
        .map(String::from),
    );
    w.write_record(&header).map_err(|e| Err(e.to_string()))?;
    print!("{:<40} {:>7}", "setting", "status");
    for t in &times {
        print!(" {:>11} {:>8}", format!("|e|({t})"), "rel");
    }
    println!(
        " {:>9} {:>9} {:>10} {:>8}",
        "v_max [N]", "steps", "rhs evals", "wall [s]"
    );
    let mut docs = Vec::new();
    for (s, o) in all.iter().zip(&outcomes) {
        let st = o.stats.clone().unwrap_or_default();
        print!("{:<40} {:>7}", s.label, o.status());
        let mut rec = vec![s.label.clone(), o.status().to_string()];
        for &t in &times {
            print!(" {:>11.4e} {:>7.2}%", e_at(o, t), 100.0 * rel(o, t));
            rec.push(format!("{:e}", e_at(o, t)));
        }
        rec.extend(times.iter().map(|&t| format!("{:e}", rel(o, t))));
        println!(
            " {:>9.4} {:>9} {:>10} {:>8.2}{}",
            o.summary.thrust_max,
            st.steps,
            st.rhs_evaluations,
            o.wall_s,
            if o.summary.chatter.flagged {
                "  CHATTERING"
            } else {
                ""
            }
        );
        rec.extend([
            format!("{:e}", o.summary.thrust_max),
            st.steps.to_string(),
            st.rhs_evaluations.to_string(),
            o.summary.chatter.flagged.to_string(),
            format!("{:.6}", o.wall_s),
        ]);
        w.write_record(&rec).map_err(|e| Err(e.to_string()))?;
        docs.push(json!({
            "setting": s.label,
            "status": o.status(),
            "error": o.error.as_ref().map(ToString::to_string),
            "e_norm_at": times.iter().map(|&t| (t.to_string(), num(e_at(o, t)))).collect::<serde_json::Map<_, _>>(),
            "rel_diff_at": times.iter().map(|&t| (t.to_string(), num(rel(o, t)))).collect::<serde_json::Map<_, _>>(),
            "thrust_max": num(o.summary.thrust_max),
            "steps": st.steps,
            "rhs_evaluations": st.rhs_evaluations,
            "chattering": o.summary.chatter.flagged,
            "warnings": st.warnings.iter().map(|w| w.message.clone()).collect::<Vec<_>>(),
            "wall_s": o.wall_s,
        }));
    }
    write_atomic(
        &out.join("converge.csv"),
        &w.into_inner().map_err(|e| Err(e.to_string()))?,
    )
    .map_err(Err)?;
    let interrupted = outcomes.iter().any(|o| o.status() == "interrupted");
    let status = if interrupted { "interrupted" } else { "ok" };
    let text = serde_json::to_string_pretty(
        &json!({"status": status, "reference_dt": reference_dt, "settings": docs}),
    )
    .expect("JSON")
        + "\n";
    write_atomic(&out.join("converge.json"), text.as_bytes()).map_err(Err)?;
    Ok(())
}
