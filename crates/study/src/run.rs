//! One run of a built scenario, with the observers every command uses: the summary monitor,
//! an optional recorder and the run's progress; a [`Cancel`] flag (set by the binary's signal
//! handlers, or a Python binding) stops it at its next step.

use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use nalgebra::{DefaultAllocator, Dim, DimMin, DimMul, U3};
use serde_json::{Value, json};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_sim::{
    Cancel, ClosedLoop, Error as SimError, Eval, LoopState, LoopStorage, Monitor, MonitorConfig,
    Observer, Recorder, Stats, Summary, Trajectory, Warning,
};

use crate::claims::{Claims, RunEnd};
use crate::console::{Console, Progress};
use spacemanip_report::track::{Names, Sample};
use spacemanip_scenario::scenario::{Built, LoopVisitor, Scenario};

/// A lower bound on the accepted steps of a run to `t_end` `[s]` (RK4's own count; an
/// adaptive method's steps are at most `h_max`: [`spacemanip_sim::Integrator::longest_step`]),
/// at most 2²⁰: what the monitor's per-step log reserves.
pub fn steps_at_least(method: &spacemanip_sim::Method, t_end: f64) -> usize {
    let h = method.longest_step();
    let steps = (t_end / h).ceil() + 1.0;
    if steps.is_finite() && steps >= 0.0 {
        (steps as usize).min(1 << 20)
    } else {
        0
    }
}

/// The summary monitor of a scenario's runs: its checkpoints, the law's boundary layer, the
/// robot's thrusters and joint limits.
pub fn monitor_for(scenario: &Scenario) -> Monitor {
    let plant = scenario.describe_plant();
    Monitor::new(MonitorConfig {
        checkpoints: scenario.checkpoints(),
        eps: scenario.boundary_layer(),
        thrusters: plant.thrusters(),
        joint_limits: plant.joint_limits,
        runaway: scenario.integrator.runaway,
        ..MonitorConfig::default()
    })
}

/// The column and figure names of a scenario's runs.
pub fn names_for(scenario: &Scenario) -> Names {
    Names::of(&scenario.describe_plant())
}

/// What a run produced, successful or not.
pub struct Outcome {
    /// The integrator's counters (also on failure, as far as they got).
    pub stats: Option<Stats>,
    /// The failure, if any.
    pub error: Option<SimError>,
    /// Summary statistics over the accepted steps.
    pub summary: Summary,
    /// Recorded rows (empty without a recorder).
    pub rows: Vec<Sample>,
    /// What the rows' entries are called.
    pub names: Names,
    /// Wall-clock time `[s]`.
    pub wall_s: f64,
    /// What the flight computer adds, if the scenario has one.
    pub flight: Option<crate::flight::FlightOutcome>,
}

impl Outcome {
    /// The flight computer's columns of `timeseries.csv` at the recorded rows
    /// ([`crate::flight::FlightOutcome::columns`]: header, one row per recorded row), if the
    /// run had one.
    pub fn flight_columns(&self) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
        let f = self.flight.as_ref()?;
        let times: Vec<f64> = self.rows.iter().map(|r| r.t).collect();
        let inputs: Vec<String> = self
            .names
            .v
            .iter()
            .map(|n| {
                n.trim_start_matches('v')
                    .trim_start_matches('_')
                    .to_string()
            })
            .collect();
        Some(f.columns(&inputs, &times))
    }
}

/// Runs `built`, recording every `record_interval` seconds if given, until its end or until
/// `cancel` is set; its progress goes to `console` ([`Progress::Time`] every 256 accepted
/// steps, [`Progress::Finished`] at the end).
pub fn execute(
    scenario: &Scenario,
    built: &Built,
    record_interval: Option<f64>,
    console: &dyn Console,
    cancel: &Cancel,
) -> Outcome {
    built.closed_loop.visit(Execute {
        scenario,
        built,
        record_interval,
        console,
        cancel,
    })
}

/// [`execute`]'s work on the loop.
struct Execute<'a> {
    scenario: &'a Scenario,
    built: &'a Built,
    record_interval: Option<f64>,
    console: &'a dyn Console,
    cancel: &'a Cancel,
}

impl LoopVisitor for Execute<'_> {
    type Output = Outcome;

    fn visit<P, T>(self, cl: &ClosedLoop<P, AnyController, T>, x0: &LoopState<P::Nv>) -> Outcome
    where
        P: Plant,
        P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        let Self {
            scenario,
            built,
            record_interval,
            console,
            cancel,
        } = self;
        let mut monitor = monitor_for(scenario);
        monitor.reserve(steps_at_least(&built.method, built.options.t_end));
        let t_end = built.options.t_end;
        let mut recorder = record_interval.map(|i| Recorder::<P>::with_capacity(i, t_end));
        let mut tick = 0_u32;
        let start = Instant::now();
        let mut stats = Stats::default();
        // The integrators check the state's health (finite, Ĵ non-singular) at every accepted
        // state, t = 0 included: a scenario whose Ĵ(q0) is singular fails at t = 0.
        let mut observers = |ev: &Eval<P>| -> ControlFlow<()> {
            monitor.observe(ev)?;
            if let Some(r) = recorder.as_mut() {
                r.observe(ev)?;
            }
            tick = tick.wrapping_add(1);
            if tick.is_multiple_of(256) {
                console.progress(Progress::Time { t: ev.t, t_end });
            }
            ControlFlow::Continue(())
        };
        let options = spacemanip_sim::Options {
            cancel: Some(cancel.clone()),
            ..built.options.clone()
        };
        let (result, computer) = crate::flight::run_loop(
            built,
            cl,
            x0,
            &options,
            &mut observers,
            &mut stats,
            record_interval.is_some(),
        );
        // What the settings imply, first: at t = 0, before anything the run found.
        for (k, message) in scenario.warnings().into_iter().enumerate() {
            stats.warnings.insert(k, Warning { t: 0.0, message });
        }
        console.progress(Progress::Finished);
        let wall_s = start.elapsed().as_secs_f64();
        let force_dim = cl.plant().force_dim();
        let summary = monitor.summary();
        let flight = built.flight.as_ref().zip(computer).map(|(f, c)| {
            crate::flight::finish(
                f,
                c,
                summary.t_final,
                cl.plant().nu().value(),
                cl.plant().nv().value(),
            )
        });
        Outcome {
            // The counters are kept on failure too: steps and evaluations up to the fault.
            stats: Some(stats),
            error: monitor.result(result).err(),
            summary,
            rows: recorder
                .map(|r| {
                    r.rows()
                        .iter()
                        .map(|ev| Sample::of(ev, force_dim))
                        .collect()
                })
                .unwrap_or_default(),
            names: names_for(scenario),
            wall_s,
            flight,
        }
    }
}

/// A stable, machine-readable name of a run's failure, for sweeps that tabulate reasons:
/// `"non_finite"`, `"mass_matrix_not_positive_definite"`, `"b_hat_rank_deficient"`,
/// `"control_non_finite"`, `"j_hat_singular"`, `"unstable_step"`, `"step_size_underflow"`,
/// `"interrupted"`, `"runaway"`, `"invalid_setting"` (or `"other"`).
pub fn error_kind(e: &SimError) -> &'static str {
    use spacemanip_control::Error as LawError;
    match e {
        SimError::InvalidSetting(_) => "invalid_setting",
        SimError::NonFinite { .. } => "non_finite",
        SimError::MassMatrixNotPositiveDefinite { .. } => "mass_matrix_not_positive_definite",
        SimError::Control {
            source: LawError::RankDeficient { .. },
            ..
        } => "b_hat_rank_deficient",
        SimError::Control {
            source: LawError::NonFinite { .. },
            ..
        } => "control_non_finite",
        SimError::JacobianSingular { .. } => "j_hat_singular",
        SimError::Unstable { .. } => "unstable_step",
        SimError::StepSizeUnderflow { .. } => "step_size_underflow",
        SimError::Interrupted { .. } => "interrupted",
        SimError::Runaway(_) => "runaway",
        _ => "other",
    }
}

/// The `summary.json` document of `spacemanip sim`: [`Outcome::summary_json`] with
/// `scenario_dir`, the absolute directory that the scenario's relative files (a URDF,
/// tables) are relative to (for `spacemanip report`).
pub fn sim_summary(
    scenario: &Scenario,
    scenario_dir: &Path,
    method_name: &str,
    outcome: &Outcome,
) -> Value {
    let mut summary = outcome.summary_json(scenario, method_name);
    if let Ok(dir) = std::path::absolute(scenario_dir) {
        summary["scenario_dir"] = json!(dir);
    }
    summary
}

/// Writes what `spacemanip sim` writes to the prepared directory `dir`: `timeseries.csv`
/// (everything recorded, also up to a fault), the figures if the scenario asks for them,
/// `summary.json` ([`sim_summary`]) and, with `report`, `report.html` (its warnings are
/// `console`'s notes). Returns the summary.
///
/// # Errors
/// I/O while writing, as a message naming the file.
pub fn write_sim_outputs(
    dir: &Path,
    scenario: &Scenario,
    scenario_dir: &Path,
    method_name: &str,
    outcome: &Outcome,
    report: bool,
    console: &dyn Console,
) -> Result<Value, String> {
    write_sim_outputs_with(
        dir,
        scenario,
        scenario_dir,
        method_name,
        outcome,
        report,
        &spacemanip_report::mesh::PackagePaths::with_environment(&[]),
        console,
    )
}

/// As [`write_sim_outputs`], the report's meshes found through `packages`.
///
/// # Errors
/// As [`write_sim_outputs`].
pub fn write_sim_outputs_with(
    dir: &Path,
    scenario: &Scenario,
    scenario_dir: &Path,
    method_name: &str,
    outcome: &Outcome,
    report: bool,
    packages: &spacemanip_report::mesh::PackagePaths,
    console: &dyn Console,
) -> Result<Value, String> {
    use spacemanip_report::{figures, output, report as report_page};
    let csv = match outcome.flight_columns() {
        Some((header, extra)) => {
            output::timeseries_csv_with(&outcome.rows, &outcome.names, &header, &extra)
        }
        None => output::timeseries_csv(&outcome.rows, &outcome.names),
    };
    output::write_atomic(&dir.join("timeseries.csv"), &csv)?;
    let samples = &outcome.rows;
    let mut plots = Vec::new();
    if scenario.output.figures && !samples.is_empty() {
        plots = figures::run_figures(dir, samples, &outcome.names)?;
    }
    let summary = sim_summary(scenario, scenario_dir, method_name, outcome);
    let text = serde_json::to_string_pretty(&summary).expect("JSON") + "\n";
    output::write_atomic(&dir.join("summary.json"), text.as_bytes())?;
    if report && !samples.is_empty() {
        if plots.is_empty() {
            plots = figures::run_svgs(samples, &outcome.names)?;
        }
        // As `spacemanip report` sees it: numbers as read back from summary.json.
        let summary: Value = serde_json::from_str(&text).expect("JSON just written");
        for w in report_page::write(dir, scenario, &summary, samples, &plots, packages)? {
            console.note(&format!("warning: report: {w}"));
        }
    }
    Ok(summary)
}

/// `‖e‖` at checkpoint `t` `[s]` of a run, if the run reached it.
pub fn e_norm_at(summary: &Summary, t: f64) -> Option<f64> {
    summary
        .e_norm_at
        .iter()
        .find(|(tc, _)| *tc == t)
        .map(|(_, e)| *e)
}

/// `NaN`/`∞` are not JSON: they become `null`.
pub fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

impl Outcome {
    /// `"ok"`, `"diverged"`, `"failed"` or `"interrupted"` ([`RunEnd`]).
    pub fn status(&self) -> &'static str {
        self.end().status()
    }

    /// How the run ended: its status, and what the claims make of it.
    pub fn end(&self) -> RunEnd {
        RunEnd::of(self.error.as_ref(), &self.summary)
    }

    /// The paper's claims on this run ([`crate::claims`]).
    pub fn claims(&self) -> Claims {
        Claims::evaluate(&self.summary, self.end())
    }

    /// The loop at its numerical fault, if it had one ([`spacemanip_sim::Diagnosis`]).
    pub fn diagnosis(&self) -> Option<&spacemanip_sim::Diagnosis> {
        self.stats.as_ref()?.diagnosis.as_ref()
    }

    /// The fault's likely cause in one sentence, naming the run's task entries and inputs.
    pub fn cause(&self) -> Option<String> {
        self.diagnosis().map(|d| {
            d.describe(&spacemanip_sim::DiagnosisNames {
                task: &self.names.task,
                velocity: &self.names.velocity,
                inputs: &self.names.inputs,
            })
        })
    }

    /// The message of a numerical failure: the error and its likely cause. A runaway is
    /// the loop's divergence, not a failure of the numerics, and says so.
    pub fn failure_message(&self, e: &SimError) -> String {
        let head = if matches!(e, SimError::Runaway(_)) {
            format!("diverged: {e}")
        } else {
            format!("numerical failure: {e}")
        };
        match self.cause() {
            Some(cause) => format!("{head}\n  likely cause: {cause}"),
            None => head,
        }
    }

    /// `summary.json`'s `diagnosis`: the figures behind [`Outcome::cause`].
    fn diagnosis_json(&self) -> Option<Value> {
        let d = self.diagnosis()?;
        let name = |names: &[String], k: usize| names.get(k).cloned();
        Some(json!({
            "cause": d.cause.name(),
            "message": self.cause(),
            "t": d.t,
            "q": d.q,
            "e_norm": num(d.e_norm),
            "task_sigma_min": num(d.task_sigma_min),
            "task_sigma_max": num(d.task_sigma_max),
            "task_weakest": name(&self.names.task, d.task_weakest),
            "velocity_weakest": name(&self.names.velocity, d.velocity_weakest),
            "estimate_sigma_min": num(d.estimate_sigma_min),
            "estimate_sigma_max": num(d.estimate_sigma_max),
            "mass_condition": num(d.mass_condition),
            "law_evaluated": d.law_evaluated,
            "unstable_step": d.unstable_step.map(|(dt, stable)| json!({"dt": dt, "dt_stable": num(stable)})),
            "saturated": d.saturated.iter().map(|&k| name(&self.names.inputs, k)).collect::<Vec<_>>(),
        }))
    }

    /// The `summary.json` document.
    pub fn summary_json(&self, scenario: &Scenario, method_name: &str) -> Value {
        let s = &self.summary;
        let e_at: serde_json::Map<String, Value> = s
            .e_norm_at
            .iter()
            .map(|(t, e)| (format!("{t}"), num(*e)))
            .collect();
        let stats = self.stats.clone().unwrap_or_default();
        let mut doc = json!({
            "status": self.status(),
            "error": self.error.as_ref().map(|e| e.to_string()),
            "error_kind": self.error.as_ref().map(error_kind),
            "error_time": self.error.as_ref().and_then(|e| e.time()),
            "controller": scenario.controller_name(),
            "integrator": method_name,
            "e_norm_at": e_at,
            "e_norm_max_after_3s": s.e_norm_max_after_settle.map(num),
            "e_norm_initial": num(s.e_norm_initial),
            "e_norm_final": num(s.e_norm_final),
            "thrust_min": num(s.thrust_min),
            "thrust_max": num(s.thrust_max),
            "thrust_max_after_0_1s": num(s.thrust_max_after),
            "joint_torque_absmax": num(s.joint_torque_absmax),
            "wrench_mismatch_max": num(s.wrench_mismatch_max),
            "reaching_time": s.reaching_time,
            "v_increase_max_outside_layer": num(s.v_increase_max),
            "chattering": {
                "flagged": s.chatter.flagged,
                "sign_flip_fraction": num(s.chatter.sign_flip_fraction),
                "s_over_eps_median_second_half": num(s.chatter.s_over_eps_median),
            },
            "claims": self.claims().json(),
            "t_final": num(s.t_final),
            "steps": stats.steps,
            "rejected_steps": stats.rejected,
            "rhs_evaluations": stats.rhs_evaluations,
            "jacobians": stats.jacobians,
            "factorisations": stats.factorisations,
            "stability": {
                "guard_checks": stats.guard_checks,
                "lambda_max": num(stats.lambda_max),
                scenario.integrator.method().stable_step_key(): num(stats.dt_stable),
            },
            "warnings": stats.warnings.iter().map(|w| json!({"t": w.t, "message": w.message})).collect::<Vec<_>>(),
            "impulse": {
                "per_thruster": self.names.inputs.iter().take(s.impulse.len()).zip(&s.impulse)
                    .map(|(n, i)| (n.clone(), num(*i))).collect::<serde_json::Map<_, _>>(),
                "total": num(s.impulse.iter().sum()),
            },
            "joint_limits": if !scenario.describe_plant().joint_limits.is_empty() {
                json!({
                    "steps_outside": s.joint_limits.steps,
                    "first_time": s.joint_limits.first_time,
                    "worst_excess": num(s.joint_limits.worst_excess),
                    "worst_joint": s.joint_limits.worst_joint,
                })
            } else {
                Value::Null
            },
            "program": crate::journal::program(),
            "wall_s": self.wall_s,
            "seed": scenario.seed,
            "scenario": serde_json::to_value(scenario).expect("scenario serialises"),
        });
        if let Some(d) = self.diagnosis_json() {
            doc["diagnosis"] = d;
        }
        if let (Some(f), Some(config)) = (&self.flight, &scenario.flight) {
            doc["flight"] = f.json(&self.names.inputs, config);
        }
        doc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::console::testing::Kept;

    /// A run tells its console how far it got, in time order, every 256 accepted steps, and
    /// that it is over; it writes no line of its own.
    #[test]
    fn a_run_reports_its_progress_to_the_console() {
        let mut scenario = Scenario::default();
        scenario.integrator.t_end = 0.3;
        let built = scenario.build(Path::new("."), 0).unwrap();
        let console = Kept::default();
        let outcome = execute(&scenario, &built, None, &console, &Cancel::new());
        assert!(outcome.error.is_none());
        let steps = outcome.stats.unwrap().steps;
        let progress = console.progress.into_inner().unwrap();
        let (last, times) = progress.split_last().unwrap();
        assert_eq!(*last, Progress::Finished);
        // t = 0 is observed too: one report per 256 observations of `steps + 1`.
        assert_eq!(times.len() as u64, (steps + 1) / 256);
        assert!(times.len() >= 2);
        let mut previous = 0.0;
        for p in times {
            let Progress::Time { t, t_end } = *p else {
                panic!("not a time: {p:?}");
            };
            assert_eq!(t_end, 0.3);
            assert!(t > previous && t <= t_end, "{t} after {previous}");
            previous = t;
        }
        assert!(console.results.into_inner().unwrap().is_empty());
        assert!(console.notes.into_inner().unwrap().is_empty());
    }
}
