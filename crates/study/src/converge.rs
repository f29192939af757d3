//! `spacemanip converge SCENARIO.toml`: accuracy is measured, not assumed. Runs each
//! integrator setting and a reference on the same scenario (same force, same model error)
//! and reports `‖e‖` at the scenario's checkpoints, the largest thrust, the cost, and the
//! relative difference to the reference.
//!
//! A reference is only as good as its own accuracy, so it is **checked before it is used**:
//!
//! 1. Its step is stable by the stability guard's own estimate. Unless `--reference-dt` is
//!    given, the RK4 step is chosen as [`AUTO_FRACTION`] of the guard's stable step at
//!    `t = 0` ([`stable_step_at_start`]); if the guard finds a faster mode later in the run,
//!    the reference is run again at that fraction of the new step (at most [`MAX_ATTEMPTS`]
//!    runs in all). A given step outside the stability region is refused with the stable
//!    step.
//! 2. It is cross-checked: a second run at twice the step (RK4's error is then 16 times the
//!    reference's) must agree with it to [`AGREEMENT`] at every checkpoint. A chosen step
//!    that does not is halved and run again (the same budget of runs and steps): the
//!    cross-check's error then falls 16-fold where RK4 is in its asymptotic range.
//! 3. When RK4 at the chosen step would take more than `--reference-max-steps` steps,
//!    the reference is the Rosenbrock method at `rtol = 1e-10`, `atol = 1e-14` instead
//!    (L-stable: no step limit), cross-checked against `rtol = 1e-9`, `atol = 1e-13`.
//!
//! When no reference passes, the command exits 3 with the reason and runs no setting
//! against it ([`ConvergeError::NoReference`]).

use std::path::Path;

use rayon::prelude::*;
use serde_json::{Value, json};

use crate::console::{Console, Silent};
use crate::run::{Outcome, e_norm_at, execute, num};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;
use spacemanip_sim::{
    Cancel, Error as SimError, Integrator, Method, MethodKind, OnUnstable, Rk4, Rosenbrock,
    two_digits,
};

/// Relative agreement of the reference with its cross-check at every checkpoint: ten times
/// finer than the 0.1 % by which a setting is judged against the reference.
pub const AGREEMENT: f64 = 1e-4;
/// Below this `‖e‖` `[m, rad]` a checkpoint's difference is judged absolutely (to
/// `AGREEMENT × ABSOLUTE_FLOOR`): the tracking claim's bound `1e-6` is a million times
/// larger, and round-off of a 25 s run is of this order.
pub const ABSOLUTE_FLOOR: f64 = 1e-12;
/// Runs of the RK4 reference at most: the first at [`AUTO_FRACTION`] of the stable step at
/// `t = 0`, then one for each faster mode the guard finds or each cross-check it fails.
pub const MAX_ATTEMPTS: usize = 4;
/// The chosen reference step as a fraction of the guard's stable step: at most half, so that
/// the cross-check at twice the step is stable too, with a margin for a stable step that
/// shrinks a little along the run (each shrink below twice the step costs a rerun).
pub const AUTO_FRACTION: f64 = 0.4;
/// The default budget of the RK4 reference `[steps]`.
pub const DEFAULT_MAX_STEPS: u64 = 50_000_000;
/// The Rosenbrock reference's tolerances `(rtol, atol)`, and its cross-check's.
pub const ROSENBROCK_REFERENCE: [(f64, f64); 2] = [(1e-10, 1e-14), (1e-9, 1e-13)];

/// One integrator setting: a registered method with its settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Label for the table ([`spacemanip_sim::Integrator::label`]).
    pub label: String,
    /// The method.
    pub method: Method,
}

impl Setting {
    /// The setting of `method`.
    pub fn new(method: Method) -> Self {
        Self {
            label: method.label(),
            method,
        }
    }

    /// The Rosenbrock method at `rtol`, `atol`, its other settings the scenario's.
    pub fn rosenbrock(scenario: &Scenario, rtol: f64, atol: f64) -> Self {
        let own = Rosenbrock::from_config(&scenario.integrator);
        Self::new(Method::Rosenbrock(Rosenbrock { rtol, atol, ..own }))
    }

    /// RK4 at the step `dt` `[s]`, its other settings the scenario's.
    pub fn rk4(scenario: &Scenario, dt: f64) -> Self {
        let own = Rk4::from_config(&scenario.integrator);
        Self::new(Method::Rk4(Rk4 { dt, ..own }))
    }
}

/// How the reference is chosen (`--reference-dt`, `--reference-max-steps`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceRequest {
    /// The RK4 step `[s]`, if given; chosen from the guard's stable step otherwise.
    pub dt: Option<f64>,
    /// The most steps an RK4 reference may take before the Rosenbrock reference is used.
    pub max_steps: u64,
}

/// The default sweep: each registered integrator's own ([`spacemanip_sim::Integrator::sweep`]:
/// the Rosenbrock method at six tolerance pairs; where the reference is RK4 — its stable step
/// `dt_stable` `[s]` known and affordable — RK4 at 1.1, 0.7 and 0.45 of the stable step and
/// DOPRI5 at two tolerance pairs), the other settings the scenario's.
pub fn default_settings(scenario: &Scenario, dt_stable: f64) -> Vec<Setting> {
    Method::sweep(&scenario.integrator, dt_stable)
        .into_iter()
        .map(Setting::new)
        .collect()
}

/// The scenario run with the setting `s`; a fixed step under the guard's policy
/// `on_unstable`.
fn variant(base: &Scenario, s: &Setting, on_unstable: OnUnstable) -> Scenario {
    let mut sc = base.clone();
    s.method.write_config(&mut sc.integrator);
    if s.method.fixed_step().is_some() {
        sc.integrator.on_unstable = on_unstable;
    }
    sc
}

/// Errors of `converge`.
pub enum ConvergeError {
    /// Bad input (exit 2), among them a `--reference-dt` outside RK4's stability region.
    Input(InputError),
    /// No reference could be had (exit 3): why.
    NoReference(String),
    /// I/O (exit 1).
    Other(String),
}

/// The stability guard's largest stable RK4 step at the scenario's initial state `[s]`: one
/// guard check of a run that ends after its first steps.
///
/// # Errors
/// Bad input (the scenario cannot be built).
pub fn stable_step_at_start(
    scenario: &Scenario,
    base: &Path,
    cancel: &Cancel,
) -> Result<f64, InputError> {
    let mut probe = scenario.clone();
    probe.integrator.method = MethodKind::Rk4;
    probe.integrator.on_unstable = OnUnstable::Warn;
    probe.integrator.dt = 1e-9;
    probe.integrator.t_end = 1e-8;
    probe.output.figures = false;
    let built = probe.build(base, 0)?;
    let o = execute(&probe, &built, None, &Silent, cancel);
    Ok(o.stats.map_or(f64::INFINITY, |s| s.dt_stable))
}

/// A checked reference: its setting and run, and its cross-check's.
struct Reference {
    setting: Setting,
    outcome: Outcome,
    check: Setting,
    check_outcome: Outcome,
    /// The guard's smallest stable step over the reference run `[s]` (∞ for Rosenbrock).
    dt_stable: f64,
    /// The largest relative difference between the two at a checkpoint.
    disagreement: f64,
    /// What was tried before, for converge.json.
    attempts: Vec<Value>,
}

/// The largest difference between `a` and `b` at the checkpoints `times`, relative to `b`
/// (absolute below [`ABSOLUTE_FLOOR`]); `∞` if either lacks a checkpoint.
fn disagreement(a: &Outcome, b: &Outcome, times: &[f64]) -> f64 {
    times
        .iter()
        .map(
            |&t| match (e_norm_at(&a.summary, t), e_norm_at(&b.summary, t)) {
                (Some(x), Some(y)) if x.is_finite() && y.is_finite() => {
                    (x - y).abs() / y.abs().max(ABSOLUTE_FLOOR)
                }
                _ => f64::INFINITY,
            },
        )
        .fold(0.0, f64::max)
}

fn run_pair(
    scenario: &Scenario,
    base: &Path,
    pair: [&Setting; 2],
    cancel: &Cancel,
) -> Result<(Outcome, Outcome), InputError> {
    let scenarios = pair.map(|s| variant(scenario, s, OnUnstable::Error));
    let built = [scenarios[0].build(base, 0)?, scenarios[1].build(base, 0)?];
    let (a, b) = rayon::join(
        || execute(&scenarios[0], &built[0], None, &Silent, cancel),
        || execute(&scenarios[1], &built[1], None, &Silent, cancel),
    );
    Ok((a, b))
}

fn attempt_doc(s: &Setting, o: &Outcome, why: &str) -> Value {
    json!({
        "setting": s.label,
        "status": o.status(),
        "error": o.error.as_ref().map(ToString::to_string),
        "rejected_because": why,
    })
}

/// Finds a reference that passes the checks of the module's docs; `Ok(None)` if interrupted.
fn find_reference(
    scenario: &Scenario,
    base: &Path,
    request: ReferenceRequest,
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<Option<Reference>, ConvergeError> {
    let times = scenario.checkpoints();
    let t_end = scenario.integrator.t_end;
    let mut attempts = Vec::new();
    let mut dt = match request.dt {
        Some(dt) => dt,
        None => {
            let stable =
                stable_step_at_start(scenario, base, cancel).map_err(ConvergeError::Input)?;
            if !(stable.is_finite() && stable > 0.0) {
                return Err(ConvergeError::NoReference(format!(
                    "the stability guard found no stable RK4 step at t = 0 (estimate {stable:e} s)"
                )));
            }
            two_digits(AUTO_FRACTION * stable)
        }
    };
    let mut rk4 = request.dt.is_some() || t_end / dt <= request.max_steps as f64;
    if !rk4 {
        console.note(&format!(
            "converge: RK4 at {AUTO_FRACTION} of the stable step ({dt:e} s) would take {:.3e} steps, more \
             than --reference-max-steps {}; the reference is the Rosenbrock method at rtol = \
             {:e}, atol = {:e}",
            t_end / dt,
            request.max_steps,
            ROSENBROCK_REFERENCE[0].0,
            ROSENBROCK_REFERENCE[0].1
        ));
    }
    let mut runs = 0;
    loop {
        let (setting, check) = if rk4 {
            (Setting::rk4(scenario, dt), Setting::rk4(scenario, 2.0 * dt))
        } else {
            let [(r0, a0), (r1, a1)] = ROSENBROCK_REFERENCE;
            (
                Setting::rosenbrock(scenario, r0, a0),
                Setting::rosenbrock(scenario, r1, a1),
            )
        };
        let (outcome, mut check_outcome) =
            run_pair(scenario, base, [&setting, &check], cancel).map_err(ConvergeError::Input)?;
        runs += 1;
        // A given step may be stable while twice it is not: its cross-check is then at half
        // the step instead.
        let mut check = check;
        if request.dt.is_some()
            && outcome.error.is_none()
            && matches!(check_outcome.error, Some(SimError::Unstable { .. }))
        {
            check = Setting::rk4(scenario, 0.5 * dt);
            let sc = variant(scenario, &check, OnUnstable::Error);
            let b = sc.build(base, 0).map_err(ConvergeError::Input)?;
            check_outcome = execute(&sc, &b, None, &Silent, cancel);
        }
        if outcome.status() == "interrupted" || check_outcome.status() == "interrupted" {
            return Ok(None);
        }
        // The smallest stable step either run's guard saw.
        let dt_stable = [&outcome, &check_outcome]
            .iter()
            .filter_map(|o| o.stats.as_ref().map(|s| s.dt_stable))
            .fold(f64::INFINITY, f64::min);
        let unstable = [&outcome, &check_outcome]
            .iter()
            .find_map(|o| match &o.error {
                Some(SimError::Unstable { dt_max, t, .. }) => Some((*dt_max, *t)),
                _ => None,
            });
        let retry = |why: String, attempts: &mut Vec<Value>| {
            attempts.push(attempt_doc(&setting, &outcome, &why));
            why
        };
        if let Some(e) = outcome.error.as_ref().filter(|_| unstable.is_none()) {
            let why = retry(format!("the reference run failed: {e}"), &mut attempts);
            return Err(ConvergeError::NoReference(why));
        }
        if rk4 && (unstable.is_some() || 2.0 * dt > dt_stable) {
            let (dt_max, t) = unstable.unwrap_or((dt_stable, f64::NAN));
            if request.dt.is_some() && dt > dt_max {
                return Err(ConvergeError::Input(InputError::Argument {
                    name: "--reference-dt".into(),
                    value: format!("{dt:e}"),
                    expected: format!(
                        "a step inside RK4's stability region: at t = {t} s the guard's \
                         stable step is {dt_max:.3e} s (use at most half of it, or leave \
                         --reference-dt out to have it chosen)"
                    ),
                }));
            }
            if request.dt.is_none() {
                let why = retry(
                    format!(
                        "the guard's stable step fell to {dt_max:.3e} s (at t = {t} s), less \
                         than twice the reference's {dt:e} s"
                    ),
                    &mut attempts,
                );
                dt = two_digits(AUTO_FRACTION * dt_max);
                if runs >= MAX_ATTEMPTS {
                    return Err(ConvergeError::NoReference(format!(
                        "no stable RK4 reference in {MAX_ATTEMPTS} runs: {why}"
                    )));
                }
                if t_end / dt > request.max_steps as f64 {
                    rk4 = false;
                }
                continue;
            }
        }
        if let Some(e) = &check_outcome.error {
            let why = retry(
                format!("its cross-check ({}) failed: {e}", check.label),
                &mut attempts,
            );
            return Err(ConvergeError::NoReference(why));
        }
        let disagreement = disagreement(&check_outcome, &outcome, &times);
        if !(disagreement <= AGREEMENT) && rk4 && request.dt.is_none() && runs < MAX_ATTEMPTS {
            retry(
                format!(
                    "it disagrees with its cross-check ({}) by {disagreement:.3e} (relative) \
                     at a checkpoint, more than {AGREEMENT:e}: run again at half the step",
                    check.label
                ),
                &mut attempts,
            );
            dt = two_digits(0.5 * dt);
            if t_end / dt > request.max_steps as f64 {
                rk4 = false;
            }
            continue;
        }
        if !(disagreement <= AGREEMENT) {
            let why = retry(
                format!(
                    "it disagrees with its cross-check ({}) by {:.3e} (relative) at a \
                     checkpoint, more than {AGREEMENT:e}: the reference is not converged",
                    check.label, disagreement
                ),
                &mut attempts,
            );
            return Err(ConvergeError::NoReference(why));
        }
        return Ok(Some(Reference {
            setting,
            outcome,
            check,
            check_outcome,
            dt_stable,
            disagreement,
            attempts,
        }));
    }
}

/// A setting's status in the table: the run's ([`Outcome::status`]), or `unstable` for an RK4
/// run whose step its guard found outside the stability region.
fn setting_status(s: &Setting, o: &Outcome) -> &'static str {
    let outside = (s.method.fixed_step())
        .is_some_and(|dt| o.stats.as_ref().is_some_and(|st| dt > st.dt_stable));
    match o.status() {
        "ok" | "diverged" if outside => "unstable",
        status => status,
    }
}

/// Runs the reference, its cross-check and the sweep; gives `console` the table (a line per
/// setting) and every run's failure and warnings; writes `converge.csv` and `converge.json` to `out`. Without a valid reference,
/// writes `converge.json` with the reason and returns [`ConvergeError::NoReference`].
///
/// # Errors
/// Bad input, no reference, or I/O.
pub fn run(
    scenario: &Scenario,
    base: &Path,
    request: ReferenceRequest,
    settings: Option<&[Setting]>,
    out: &Path,
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<(), ConvergeError> {
    if let Some(dt) = request.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(ConvergeError::Input(InputError::Argument {
            name: "--reference-dt".into(),
            value: dt.to_string(),
            expected: "a step > 0 [s]".into(),
        }));
    }
    if request.max_steps == 0 {
        return Err(ConvergeError::Input(InputError::Argument {
            name: "--reference-max-steps".into(),
            value: "0".into(),
            expected: "at least one step".into(),
        }));
    }
    // What the scenario's settings imply holds for every run: said once, not per setting.
    let scenario_warnings = scenario.warnings();
    for message in &scenario_warnings {
        console.note(&format!("converge: warning: {message}"));
    }
    let write_json = |doc: &Value| -> Result<(), ConvergeError> {
        let text = serde_json::to_string_pretty(doc).expect("JSON") + "\n";
        write_atomic(&out.join("converge.json"), text.as_bytes()).map_err(ConvergeError::Other)
    };
    let reference = match find_reference(scenario, base, request, console, cancel) {
        Ok(Some(r)) => r,
        Ok(None) => return write_json(&json!({"status": "interrupted", "settings": []})),
        Err(ConvergeError::NoReference(why)) => {
            write_json(&json!({"status": "no_reference", "reason": why, "settings": []}))?;
            return Err(ConvergeError::NoReference(why));
        }
        Err(e) => return Err(e),
    };
    let defaults;
    let settings = match settings {
        Some(s) => s,
        None => {
            defaults = default_settings(scenario, reference.dt_stable);
            &defaults
        }
    };
    let mut built = Vec::new();
    for s in settings {
        let sc = variant(scenario, s, OnUnstable::Warn);
        let b = sc.build(base, 0).map_err(ConvergeError::Input)?;
        built.push((sc, b));
    }
    let sweep: Vec<Outcome> = built
        .par_iter()
        .map(|(sc, b)| execute(sc, b, None, &Silent, cancel))
        .collect();
    let rows: Vec<(&Setting, &Outcome, &str)> = [
        (&reference.setting, &reference.outcome, "reference"),
        (&reference.check, &reference.check_outcome, "cross-check"),
    ]
    .into_iter()
    .chain(settings.iter().zip(&sweep).map(|(s, o)| (s, o, "setting")))
    .collect();

    let times: Vec<f64> = scenario.checkpoints();
    let r = &reference.outcome;
    // The relative difference to the reference, where both reached the checkpoint.
    let rel = |o: &Outcome, t: f64| match (e_norm_at(&o.summary, t), e_norm_at(&r.summary, t)) {
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some((x - y).abs() / y.abs()),
        _ => None,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = vec!["setting".into(), "role".into(), "status".into()];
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
    w.write_record(&header)
        .map_err(|e| ConvergeError::Other(e.to_string()))?;
    let mut line = format!("{:<40} {:>11}", "setting", "status");
    for t in &times {
        line += &format!(" {:>11} {:>8}", format!("|e|({t})"), "rel");
    }
    line += &format!(
        " {:>9} {:>9} {:>10} {:>8}",
        "v_max [N]", "steps", "rhs evals", "wall [s]"
    );
    console.result(&line);
    let cell = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:e}"));
    let mut docs = Vec::new();
    for (s, o, role) in &rows {
        let st = o.stats.clone().unwrap_or_default();
        let status = setting_status(s, o);
        let label = match *role {
            "setting" => s.label.clone(),
            role => format!("{role}: {}", s.label),
        };
        let mut line = format!("{label:<40} {status:>11}");
        let mut rec = vec![s.label.clone(), role.to_string(), status.to_string()];
        for &t in &times {
            let e = e_norm_at(&o.summary, t);
            let e_cell = e.map_or("-".to_string(), |v| format!("{v:.4e}"));
            let rel_cell = rel(o, t).map_or("-".to_string(), |v| format!("{:.2}%", 100.0 * v));
            line += &format!(" {e_cell:>11} {rel_cell:>8}");
            rec.push(cell(e));
        }
        rec.extend(times.iter().map(|&t| cell(rel(o, t))));
        line += &format!(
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
        console.result(&line);
        if let Some(e) = &o.error {
            console.note(&format!("converge: {label}: {}", o.failure_message(e)));
        }
        let own =
            |w: &&spacemanip_sim::Warning| !(w.t == 0.0 && scenario_warnings.contains(&w.message));
        for warning in st.warnings.iter().filter(own) {
            console.note(&format!(
                "converge: {label}: warning at t = {} s: {}",
                warning.t, warning.message
            ));
        }
        rec.extend([
            format!("{:e}", o.summary.thrust_max),
            st.steps.to_string(),
            st.rhs_evaluations.to_string(),
            o.summary.chatter.flagged.to_string(),
            format!("{:.6}", o.wall_s),
        ]);
        w.write_record(&rec)
            .map_err(|e| ConvergeError::Other(e.to_string()))?;
        docs.push(json!({
            "setting": s.label,
            "role": role,
            "status": status,
            "error": o.error.as_ref().map(ToString::to_string),
            "e_norm_at": times.iter().map(|&t| (t.to_string(), e_norm_at(&o.summary, t).map_or(Value::Null, num))).collect::<serde_json::Map<_, _>>(),
            "rel_diff_at": times.iter().map(|&t| (t.to_string(), rel(o, t).map_or(Value::Null, num))).collect::<serde_json::Map<_, _>>(),
            "thrust_max": num(o.summary.thrust_max),
            "steps": st.steps,
            "rhs_evaluations": st.rhs_evaluations,
            "chattering": o.summary.chatter.flagged,
            s.method.stable_step_key(): num(st.dt_stable),
            "warnings": st.warnings.iter().map(|w| json!({"t": w.t, "message": w.message})).collect::<Vec<_>>(),
            "wall_s": o.wall_s,
        }));
    }
    write_atomic(
        &out.join("converge.csv"),
        &w.into_inner()
            .map_err(|e| ConvergeError::Other(e.to_string()))?,
    )
    .map_err(ConvergeError::Other)?;
    let interrupted = rows.iter().any(|(_, o, _)| o.status() == "interrupted");
    write_json(&json!({
        "status": if interrupted { "interrupted" } else { "ok" },
        "reference": {
            "setting": reference.setting.label,
            "cross_check": reference.check.label,
            "disagreement": num(reference.disagreement),
            "agreement_required": AGREEMENT,
            "dt_stable_rk4": num(reference.dt_stable),
            "rejected": reference.attempts,
        },
        "settings": docs,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults: six Rosenbrock settings, RK4 around the stable step and two DOPRI5
    /// ones where it is known, the other settings the scenario's.
    #[test]
    fn the_sweep_brackets_the_stable_step() {
        let mut scenario = Scenario::default();
        scenario.integrator.h_max = 5e-4;
        scenario.integrator.control_dt = Some(1e-4);
        let s = default_settings(&scenario, 1.0937e-5);
        let rk4: Vec<f64> = s.iter().filter_map(|s| s.method.fixed_step()).collect();
        assert_eq!(rk4, vec![1.2e-5, 7.6e-6, 4.9e-6]);
        let dopri5: Vec<(f64, f64)> = s
            .iter()
            .filter_map(|s| match s.method {
                Method::Dopri5(d) => Some((d.rtol, d.atol)),
                _ => None,
            })
            .collect();
        assert_eq!(dopri5, vec![(1e-6, 1e-10), (1e-8, 1e-12)]);
        assert_eq!(s.len(), 11);
        assert!(s.iter().all(|s| s.method.control_dt() == Some(1e-4)));
        assert!(
            s.iter()
                .all(|s| s.method.fixed_step().is_some() || s.method.longest_step() == 5e-4)
        );
        // No stable step known (a Rosenbrock reference): no explicit settings.
        let s = default_settings(&scenario, f64::INFINITY);
        assert!(s.iter().all(|s| s.method.kind() == MethodKind::Rosenbrock));
        assert_eq!(s.len(), 6);
    }
}
