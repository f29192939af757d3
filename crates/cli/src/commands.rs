//! Each subcommand: load the scenario, prepare the output directory, install the signal
//! handlers, run the study and print what it found.

use std::path::{Path, PathBuf};

use spacemanip_report::mesh::PackagePaths;
use spacemanip_report::output;
use spacemanip_scenario::error::{EXIT_NUMERICAL, EXIT_OTHER, InputError};
use spacemanip_scenario::scenario::{Scenario, base_dir};
use spacemanip_study::{
    check, converge, journal, mc, model as model_cmd, run, tune, urdf as urdf_cmd,
};

use crate::args::RunArgs;
use crate::failure::{Failure, input_or_other, urdf_failure};
use crate::signals::{cancel, install_signal_handlers};
use crate::terminal::Terminal;

/// `spacemanip model`: the paper's robot (`--q`, `--qd`, optional scenario), or a URDF robot.
pub(crate) fn cmd_model(
    q: Option<String>,
    v: Option<String>,
    scenario: Option<PathBuf>,
    urdf: Option<PathBuf>,
    root: String,
    tau: Option<String>,
    frame: Option<String>,
    list: bool,
    derivatives: bool,
) -> Result<(), Failure> {
    let Some(urdf) = urdf else {
        let only_urdf = [
            ("--tau", tau.is_some()),
            ("--frame", frame.is_some()),
            ("--list", list),
            ("--derivatives", derivatives),
        ];
        if let Some((name, _)) = only_urdf.iter().find(|(_, given)| *given) {
            return Err(InputError::Argument {
                name: name.to_string(),
                value: "(given)".to_string(),
                expected: "--urdf FILE with it (the paper's robot has no such option)".to_string(),
            }
            .into());
        }
        let missing = |name: &str| InputError::Argument {
            name: name.to_string(),
            value: "(missing)".to_string(),
            expected: "six comma-separated finite numbers".to_string(),
        };
        let q = q.ok_or_else(|| missing("--q"))?;
        let v = v.ok_or_else(|| missing("--qd"))?;
        return model_cmd::run(&q, &v, scenario.as_deref(), &Terminal::new(true))
            .map_err(Failure::from);
    };
    if let Some(s) = scenario {
        return Err(InputError::Argument {
            name: "SCENARIO".to_string(),
            value: s.display().to_string(),
            expected: "no scenario with --urdf (a scenario sets the paper robot's parameters)"
                .to_string(),
        }
        .into());
    }
    let args = urdf_cmd::ModelArgs {
        urdf,
        root,
        q,
        v,
        tau,
        frame,
        list,
        derivatives,
    };
    urdf_cmd::model(&args, &Terminal::new(true)).map_err(urdf_failure)
}

pub(crate) fn cmd_sim(
    path: &Path,
    io: &RunArgs,
    quiet: bool,
    run_index: u64,
    report: bool,
    packages: &PackagePaths,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let console = Terminal::new(quiet);
    // First: a Ctrl-C during loading then stops the run at its start, with outputs.
    install_signal_handlers();
    let scenario = Scenario::load(path, set)?;
    let sc = &scenario;
    let dir = out
        .map(Path::to_path_buf)
        .or_else(|| sc.output.dir.clone())
        .unwrap_or_else(|| output::default_dir(&sc.name));
    let built = sc.build(&base_dir(path), run_index)?;
    output::prepare_dir(&dir, force).map_err(|e| match (out, &sc.output.dir) {
        (None, Some(_)) => Scenario::key_error_in(path, set, "output.dir", e),
        _ => e,
    })?;
    let outcome = run::execute(
        sc,
        &built,
        Some(sc.output.record_interval),
        &console,
        cancel(),
    );
    // The time series up to a fault is kept: write everything that was recorded.
    run::write_sim_outputs_with(
        &dir,
        sc,
        &base_dir(path),
        built.method.name(),
        &outcome,
        report,
        packages,
        &console,
    )
    .map_err(|message| Failure {
        code: EXIT_OTHER,
        message: format!("error: writing outputs: {message}"),
    })?;

    let s = &outcome.summary;
    if !quiet {
        eprintln!(
            "{}: {} in {:.2} s wall -> {}",
            sc.name,
            outcome.status(),
            outcome.wall_s,
            dir.display()
        );
        for (t, e) in &s.e_norm_at {
            eprintln!("  ||e||({t:>4} s) = {e:.4e}");
        }
        if outcome.status() == "diverged" && outcome.error.is_none() {
            eprintln!(
                "  diverged: ||e|| grew from {:.4e} at t = 0 to {:.4e} at t = {} s",
                s.e_norm_initial, s.e_norm_final, s.t_final
            );
        }
        let claims = outcome.claims();
        eprintln!(
            "  max ||e|| for t >= 3 s = {}; thrusters in [{:.4}, {:.4}] N; |joint torque| <= {:.4} N m",
            s.e_norm_max_after_settle
                .map_or("- (no step at t >= 3 s)".to_string(), |e| format!(
                    "{e:.4e}"
                )),
            s.thrust_min,
            s.thrust_max,
            s.joint_torque_absmax
        );
        eprintln!(
            "  paper's claims: ||e|| <= 1e-6 for t >= 3 s: {}; 0 <= v_i <= 1 N: {}",
            claims.tracking.describe(),
            claims.thrust.describe()
        );
        if s.chatter.flagged {
            eprintln!(
                "  warning: chattering detected (sign flips {:.1} %, median ||s||/eps {:.3}): the step is likely too large",
                100.0 * s.chatter.sign_flip_fraction,
                s.chatter.s_over_eps_median
            );
        }
        for w in outcome.stats.iter().flat_map(|st| &st.warnings) {
            eprintln!("  warning at t = {} s: {}", w.t, w.message);
        }
    }
    match &outcome.error {
        None => Ok(()),
        Some(e @ spacemanip_sim::Error::Interrupted { .. }) => Err(Failure {
            code: EXIT_OTHER,
            message: format!("error: {e}; partial outputs in {}", dir.display()),
        }),
        Some(e) => Err(Failure {
            code: EXIT_NUMERICAL,
            message: format!(
                "error: {}\n  outputs up to the fault in {}",
                outcome.failure_message(e),
                dir.display()
            ),
        }),
    }
}

pub(crate) fn cmd_mc(
    path: &Path,
    runs: u64,
    threads: Option<usize>,
    shard: &str,
    redraw: &str,
    resume: bool,
    io: &RunArgs,
    quiet: bool,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    let shard = mc::Shard::parse(shard)?;
    let redraw = mc::Redraw::parse(redraw)?;
    if threads == Some(0) {
        return Err(InputError::Argument {
            name: "--threads".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        }
        .into());
    }
    let dir = command_dir(out, &scenario, "mc");
    prepare_sweep_dir(&dir, force, resume)?;
    install_signal_handlers();
    let console = Terminal::new(quiet);
    if !quiet {
        for w in scenario.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let summary = mc::run_mc(
        &scenario,
        &base_dir(path),
        runs,
        threads,
        shard,
        redraw,
        resume,
        &dir,
        &console,
        cancel(),
    )?;
    if !quiet {
        print_sweep(&summary, &dir);
    }
    if cancel().is_cancelled() {
        return Err(Failure {
            code: EXIT_OTHER,
            message: "error: interrupted; runs.csv marks the interrupted runs; the same \
                      command line with --resume runs them"
                .into(),
        });
    }
    Ok(())
}

/// The Monte Carlo's two lines on standard error: runs by status, wall time, the outputs'
/// directory, and each claim's rate (from the sweep's `summary.json`).
fn print_sweep(summary: &serde_json::Value, dir: &Path) {
    // "not evaluated" rather than 0 % when no run could settle a claim.
    let pct = |claim: &str| {
        let r = &summary["success"][claim];
        match r["rate"].as_f64() {
            Some(p) => format!("{:.1} %", 100.0 * p),
            None => format!("not evaluated ({} runs)", r["not_evaluated"]),
        }
    };
    eprintln!(
        "{} runs ({} diverged, {} failed) in {:.1} s -> {}\n  ||e|| <= 1e-6 for t >= 3 s: {}; 0 <= v <= 1 N: {}; both: {}",
        summary["runs"],
        summary["statuses"]["diverged"],
        summary["statuses"]["failed"],
        summary["wall_s"].as_f64().unwrap_or(f64::NAN),
        dir.display(),
        pct("e_norm_le_1e-6_after_3s"),
        pct("thrust_in_0_1_N"),
        pct("both"),
    );
}

pub(crate) fn cmd_converge(
    path: &Path,
    request: converge::ReferenceRequest,
    io: &RunArgs,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    let dir = command_dir(out, &scenario, "converge");
    output::prepare_dir(&dir, force)?;
    install_signal_handlers();
    let console = Terminal::new(false);
    converge::run(
        &scenario,
        &base_dir(path),
        request,
        None,
        &dir,
        &console,
        cancel(),
    )
    .map_err(|e| match e {
        converge::ConvergeError::Input(e) => Failure::from(e),
        converge::ConvergeError::NoReference(why) => Failure {
            code: EXIT_NUMERICAL,
            message: format!(
                "error: no valid reference: {why} (converge.json in {} says so)",
                dir.display()
            ),
        },
        converge::ConvergeError::Other(m) => Failure {
            code: EXIT_OTHER,
            message: format!("error: {m}"),
        },
    })?;
    interrupted_check(
        &dir,
        "converge.csv and converge.json mark the interrupted settings",
    )
}

/// Exit 1 if a signal stopped the command: its outputs, written consistently, say
/// `"status": "interrupted"`; `what` says what they hold.
pub(crate) fn interrupted_check(dir: &Path, what: &str) -> Result<(), Failure> {
    if cancel().is_cancelled() {
        return Err(Failure {
            code: EXIT_OTHER,
            message: format!("error: interrupted; {what}, in {}", dir.display()),
        });
    }
    Ok(())
}

/// The output directory of a journaled sweep: with `resume`, one holding a journal is
/// continued and an empty or absent one started; otherwise as [`output::prepare_dir`].
pub(crate) fn prepare_sweep_dir(dir: &Path, force: bool, resume: bool) -> Result<(), InputError> {
    if resume && dir.join(journal::FILE_NAME).is_file() {
        return Ok(());
    }
    output::prepare_dir(dir, force).map_err(|e| match e {
        InputError::Output { path, message } if resume => InputError::Output {
            path,
            message: format!(
                "{message}; --resume continues only a directory holding a sweep's {}",
                journal::FILE_NAME
            ),
        },
        e => e,
    })
}

pub(crate) fn cmd_tune(
    path: &Path,
    search: &tune::Search,
    resume: bool,
    io: &RunArgs,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    let dir = command_dir(out, &scenario, "tune");
    tune::check(&scenario, search)?;
    prepare_sweep_dir(&dir, force, resume)?;
    install_signal_handlers();
    let console = Terminal::new(false);
    tune::run(
        &scenario,
        &base_dir(path),
        search,
        resume,
        &dir,
        &console,
        cancel(),
    )
    .map_err(input_or_other)?;
    interrupted_check(
        &dir,
        "tune.csv ranks the candidates whose runs all finished",
    )
}

pub(crate) fn cmd_check(
    path: &Path,
    estimate_a: bool,
    run_index: u64,
    io: &RunArgs,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    check::applicable(&scenario)?;
    let dir = command_dir(out, &scenario, "check");
    output::prepare_dir(&dir, force)?;
    install_signal_handlers();
    check::run(
        &scenario,
        &base_dir(path),
        run_index,
        estimate_a,
        &dir,
        &Terminal::new(false),
        cancel(),
    )
    .map_err(|e| match e {
        check::CheckError::Input(e) => e.into(),
        check::CheckError::Numerical(m) => Failure {
            code: EXIT_NUMERICAL,
            message: format!(
                "error: numerical failure: {m}; outputs up to it in {}",
                dir.display()
            ),
        },
        check::CheckError::Other(m) => Failure {
            code: EXIT_OTHER,
            message: format!("error: {m}"),
        },
    })
}

/// `--out`, else `runs/<name>-<command>/`.
pub(crate) fn command_dir(out: Option<&Path>, scenario: &Scenario, command: &str) -> PathBuf {
    out.map(Path::to_path_buf)
        .unwrap_or_else(|| output::default_dir(&format!("{}-{command}", scenario.name)))
}
