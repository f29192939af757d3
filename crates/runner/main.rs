//! `spacemanip`: the command-line runner. Loads TOML scenarios, runs the closed loop of the
//! paper "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space",
//! and writes time series, summaries and figures. The only crate of the workspace that does
//! I/O.

mod animate;
mod error;
mod figures;
mod model_cmd;
mod output;
mod overrides;
mod report;
mod robot;
mod run;
mod scenario;
mod seeds;
mod track;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use error::{EXIT_BAD_INPUT, EXIT_NUMERICAL, EXIT_OTHER, InputError};
use scenario::Scenario;

const EXIT_CODES: &str = "Exit codes: 0 success, 2 bad input (scenario, arguments, output directory), \
3 numerical failure (non-finite state, unstable step, rank-deficient B̂, singular Ĵ, …), 1 anything else \
(I/O while writing, interrupted).";

/// Simulate and control a free-flying space manipulator (TSM + estimated extended transposed
/// Jacobian).
#[derive(Parser, Debug)]
#[command(name = "spacemanip", version, about, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario and write timeseries.csv, summary.json and the paper's figures.
    #[command(after_help = EXIT_CODES)]
    Sim {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Output directory (default: `output.dir`, else `runs/<name>/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a key with a TOML value, e.g. `--set controller.eps=0.02`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Overwrite a non-empty output directory.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Also write `report.html`: scenario, summary, figures and an animation, in one
        /// self-contained page.
        #[arg(long)]
        report: bool,
    },
    /// Write `RUN_DIR/report.html` for a finished run (from its timeseries.csv and
    /// summary.json).
    #[command(after_help = EXIT_CODES)]
    Report {
        /// A directory written by `spacemanip sim`.
        run_dir: PathBuf,
    },
    /// Animate a finished run as a GIF (for slides).
    #[command(after_help = EXIT_CODES)]
    Animate {
        /// A directory written by `spacemanip sim`.
        run_dir: PathBuf,
        /// The GIF to write.
        #[arg(long)]
        gif: PathBuf,
        /// Frames per second of the GIF.
        #[arg(long, default_value_t = 10.0)]
        fps: f64,
        /// Simulated seconds per second of the GIF.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Width of the GIF `[px]` (height follows the robot's extent).
        #[arg(long, default_value_t = 480)]
        width: u32,
    },
    /// Print the model (M, C q̇, p, J, J̇q̇, B, momentum, kinetic energy) at one state, as JSON.
    #[command(after_help = EXIT_CODES)]
    Model {
        /// Generalised coordinates `q1,…,q6` [m, m, rad, rad, rad, rad].
        #[arg(long, allow_hyphen_values = true)]
        q: String,
        /// Generalised velocities `qd1,…,qd6`.
        #[arg(long, allow_hyphen_values = true)]
        qd: String,
        /// Take the plant parameters from this scenario (default: the paper's).
        scenario: Option<PathBuf>,
    },
}

/// A failed command: what to print and the exit code.
struct Failure {
    code: i32,
    message: String,
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Self {
            code: EXIT_BAD_INPUT,
            message: format!("error: {e}"),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim {
            scenario,
            out,
            set,
            force,
            quiet,
            report,
        } => cmd_sim(&scenario, out.as_deref(), &set, force, quiet, report),
        Command::Report { run_dir } => report::from_run_dir(&run_dir).map_err(run_dir_failure),
        Command::Animate {
            run_dir,
            gif,
            fps,
            speed,
            width,
        } => animate::from_run_dir(&run_dir, &gif, &animate::Options { fps, speed, width })
            .map_err(run_dir_failure),
        Command::Model { q, qd, scenario } => {
            model_cmd::run(&q, &qd, scenario.as_deref()).map_err(Failure::from)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{}", f.message);
            ExitCode::from(f.code as u8)
        }
    }
}

fn run_dir_failure(e: error::RunDirError) -> Failure {
    Failure {
        code: e.code(),
        message: format!("error: {}", e.message()),
    }
}

/// The directory containing the scenario file (for relative paths inside it).
fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

fn cmd_sim(
    path: &Path,
    out: Option<&Path>,
    set: &[String],
    force: bool,
    quiet: bool,
    report: bool,
) -> Result<(), Failure> {
    let scenario = Scenario::load(path, set)?;
    let sc = &scenario;
    let dir = out
        .map(Path::to_path_buf)
        .or_else(|| sc.output.dir.clone())
        .unwrap_or_else(|| output::default_dir(&sc.name));
    let built = sc.build(&base_dir(path), 0)?;
    output::prepare_dir(&dir, force)?;
    run::install_interrupt_handler();
    let outcome = run::execute(sc, &built, Some(sc.output.record_interval), !quiet);
    let io = |message: String| Failure {
        code: EXIT_OTHER,
        message: format!("error: writing outputs: {message}"),
    };
    // The time series up to a fault is kept: write everything that was recorded.
    output::write_atomic(
        &dir.join("timeseries.csv"),
        &output::timeseries_csv(&outcome.rows),
    )
    .map_err(io)?;
    let samples: Vec<track::Sample> = outcome.rows.iter().map(track::Sample::from).collect();
    let mut plots = Vec::new();
    if sc.output.figures && !samples.is_empty() {
        plots = figures::paper_figures(&dir, &samples).map_err(io)?;
    }
    let summary = outcome.summary_json(sc, built.method.name());
    let text = serde_json::to_string_pretty(&summary).expect("JSON") + "\n";
    output::write_atomic(&dir.join("summary.json"), text.as_bytes()).map_err(io)?;
    if report && !samples.is_empty() {
        if plots.is_empty() {
            plots = figures::paper_svgs(&samples).map_err(io)?;
        }
        // As `spacemanip report` sees it: numbers as read back from summary.json.
        let summary: serde_json::Value = serde_json::from_str(&text).expect("JSON just written");
        report::write(&dir, sc, &summary, &samples, &plots).map_err(io)?;
    }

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
        eprintln!(
            "  max ||e|| for t >= 3 s = {:.4e}; thrusters in [{:.4}, {:.4}] N; |joint torque| <= {:.4} N m",
            s.e_norm_max_after_settle, s.thrust_min, s.thrust_max, s.joint_torque_absmax
        );
        eprintln!(
            "  paper's claims: ||e|| <= 1e-6 for t >= 3 s: {}; 0 <= v_i <= 1 N: {}",
            if outcome.error_claim() {
                "holds"
            } else {
                "does NOT hold"
            },
            if outcome.thrust_claim() {
                "holds"
            } else {
                "does NOT hold"
            }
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
                "error: numerical failure: {e}; outputs up to the fault in {}",
                dir.display()
            ),
        }),
    }
}
