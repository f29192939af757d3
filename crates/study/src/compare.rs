//! `spacemanip compare A.toml B.toml …`: runs several scenarios (typically the paper's law and
//! the baselines on the same plant, force and model error) in parallel and overlays their
//! `‖e‖(t)` and largest thruster force in one figure each, with one table.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde_json::json;

use spacemanip_sim::Cancel;

use crate::console::{Console, Silent};
use crate::run::{Outcome, e_norm_at, execute};
use spacemanip_report::figures::{Figure, Series, render};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;

/// One compared scenario.
struct Entry {
    label: String,
    /// The scenario file's directory (for the summary's `scenario_dir`).
    dir: PathBuf,
    scenario: Scenario,
    outcome: Outcome,
    method: &'static str,
}

/// Runs and compares `paths`, writing `compare.csv`, `compare.json` and the two figures to
/// `out`; the table goes to `console`, a line per scenario.
///
/// # Errors
/// Bad input (any scenario), or I/O while writing (as a message).
pub fn run(
    paths: &[PathBuf],
    set: &[String],
    out: &Path,
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<(), CompareError> {
    let mut loaded = Vec::new();
    for p in paths {
        let sc = Scenario::load(p, set).map_err(CompareError::Input)?;
        let base = p.parent().map(Path::to_path_buf).unwrap_or_default();
        let built = sc.build(&base, 0).map_err(CompareError::Input)?;
        loaded.push((sc, built, base));
    }
    // A name that two scenarios share is followed by each one's path.
    let names: Vec<&str> = loaded.iter().map(|(s, _, _)| s.name.as_str()).collect();
    let labels: Vec<String> = names
        .iter()
        .zip(paths)
        .map(
            |(name, path)| match names.iter().filter(|n| *n == name).count() {
                1 => name.to_string(),
                _ => format!("{name} ({})", path.display()),
            },
        )
        .collect();
    let entries: Vec<Entry> = loaded
        .into_par_iter()
        .zip(labels)
        .map(|((scenario, built, dir), label)| {
            let outcome = execute(
                &scenario,
                &built,
                Some(scenario.output.record_interval),
                &Silent,
                cancel,
            );
            Entry {
                label,
                dir,
                method: built.method.name(),
                scenario,
                outcome,
            }
        })
        .collect();
    write(out, &entries).map_err(CompareError::Other)?;
    print_table(&entries, console);
    Ok(())
}

/// Errors of `compare`.
pub enum CompareError {
    /// Bad input (exit 2).
    Input(InputError),
    /// I/O (exit 1).
    Other(String),
}

/// The checkpoints of every compared run, in time order: a column each.
fn checkpoint_union(entries: &[Entry]) -> Vec<f64> {
    let mut times: Vec<f64> = entries
        .iter()
        .flat_map(|e| e.scenario.checkpoints())
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
}

fn print_table(entries: &[Entry], console: &dyn Console) {
    let times = checkpoint_union(entries);
    let mut line = format!("{:<28} {:>9}", "scenario", "status");
    for t in &times {
        line += &format!(" {:>11}", format!("|e|({t} s)"));
    }
    line += &format!(
        " {:>11} {:>10} {:>10} {:>8}",
        "max|e|>=3s", "v_min [N]", "v_max [N]", "wall [s]"
    );
    console.result(&line);
    for e in entries {
        let s = &e.outcome.summary;
        let mut line = format!("{:<28} {:>9}", e.label, e.outcome.status());
        for &t in &times {
            let cell = e_norm_at(s, t).map_or("-".to_string(), |v| format!("{v:.3e}"));
            line += &format!(" {cell:>11}");
        }
        line += &format!(
            " {:>11} {:>10.4} {:>10.4} {:>8.2}",
            // Undefined for a run that did not reach its end or 3 s.
            match (&e.outcome.error, s.e_norm_max_after_settle) {
                (None, Some(m)) => format!("{m:.3e}"),
                _ => "-".to_string(),
            },
            s.thrust_min,
            s.thrust_max,
            e.outcome.wall_s
        );
        console.result(&line);
    }
}

fn write(out: &Path, entries: &[Entry]) -> Result<(), String> {
    let times = checkpoint_union(entries);
    let mut w = csv::Writer::from_writer(Vec::new());
    let header: Vec<String> = ["scenario", "controller", "status"]
        .into_iter()
        .map(String::from)
        .chain(times.iter().map(|t| format!("e_norm_at_{t}")))
        .chain(
            [
                "e_norm_max_after_3s",
                "thrust_min",
                "thrust_max",
                "joint_torque_absmax",
                "steps",
                "wall_s",
            ]
            .map(String::from),
        )
        .collect();
    w.write_record(&header).map_err(|e| e.to_string())?;
    for e in entries {
        let s = &e.outcome.summary;
        let record: Vec<String> = [
            e.label.clone(),
            e.scenario.controller_name().to_string(),
            e.outcome.status().to_string(),
        ]
        .into_iter()
        .chain(
            times
                .iter()
                .map(|&t| e_norm_at(s, t).map_or(String::new(), |v| format!("{v:e}"))),
        )
        .chain([
            s.e_norm_max_after_settle
                .map_or(String::new(), |m| format!("{m:e}")),
            format!("{:e}", s.thrust_min),
            format!("{:e}", s.thrust_max),
            format!("{:e}", s.joint_torque_absmax),
            e.outcome
                .stats
                .as_ref()
                .map_or(0, |st| st.steps)
                .to_string(),
            format!("{:.6}", e.outcome.wall_s),
        ])
        .collect();
        w.write_record(&record).map_err(|e| e.to_string())?;
    }
    let mut docs = Vec::new();
    for e in entries {
        let mut summary = e.outcome.summary_json(&e.scenario, e.method);
        if let Ok(dir) = std::path::absolute(&e.dir) {
            summary["scenario_dir"] = json!(dir);
        }
        summary["label"] = json!(e.label);
        docs.push(summary);
    }
    write_atomic(
        &out.join("compare.csv"),
        &w.into_inner().map_err(|e| e.to_string())?,
    )?;
    let interrupted = entries.iter().any(|e| e.outcome.status() == "interrupted");
    let status = if interrupted { "interrupted" } else { "ok" };
    let text = serde_json::to_string_pretty(&json!({ "status": status, "scenarios": docs }))
        .expect("JSON")
        + "\n";
    write_atomic(&out.join("compare.json"), text.as_bytes())?;

    render(
        out,
        &Figure {
            stem: "compare_log10_e_norm",
            title: "log10 ||e||: controllers on the same plant, force and model error",
            x_label: "t [s]",
            y_label: "log10 ||e|| [-]",
            series: overlay(entries, |_, r| r.e_norm.max(1e-300).log10()),
            hline: Some(-6.0),
        },
    )?;
    render(
        out,
        &Figure {
            stem: "compare_thrust_max",
            title: "Largest applied thruster force max_i v_i(t)",
            x_label: "t [s]",
            y_label: "v [N]",
            series: overlay(entries, |e, r| {
                r.v[..e.outcome.names.thrusters]
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
            }),
            hline: Some(1.0),
        },
    )?;
    Ok(())
}

/// One series per compared scenario: `(t, f(row))` over its recorded rows.
fn overlay<'a>(
    entries: &'a [Entry],
    f: impl Fn(&Entry, &spacemanip_report::track::Sample) -> f64,
) -> Vec<Series<'a>> {
    entries
        .iter()
        .enumerate()
        .map(|(k, e)| Series {
            label: &e.label,
            points: e.outcome.rows.iter().map(|r| (r.t, f(e, r))).collect(),
            colour: k,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::console::testing::Kept;

    /// The table goes to the console, a header and a line per scenario, and nothing else.
    #[test]
    fn the_table_goes_to_the_console() {
        let dir = tempfile::tempdir().unwrap();
        let paper = PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/paper.toml"
        ));
        let set = [
            "integrator.t_end=0.05".to_string(),
            "output.figures=false".to_string(),
        ];
        let console = Kept::default();
        let result = run(
            &[paper.clone(), paper],
            &set,
            dir.path(),
            &console,
            &Cancel::new(),
        );
        assert!(result.is_ok());
        let results = console.results.into_inner().unwrap();
        assert_eq!(results.len(), 3, "{results:?}");
        assert!(results[0].starts_with("scenario") && results[0].contains("wall [s]"));
        for line in &results[1..] {
            assert!(
                line.starts_with("paper (") && line.contains(" ok "),
                "{line}"
            );
        }
        assert!(console.notes.into_inner().unwrap().is_empty());
        assert!(console.progress.into_inner().unwrap().is_empty());
    }
}
