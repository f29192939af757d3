//! `spacemanip`: the command-line runner. Loads TOML scenarios, runs the closed loop of the
//! paper "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space",
//! and writes time series, summaries and figures. The only crate of the workspace that does
//! I/O.

use spacemanip::commands::{
    check, compare, converge, journal, mc, model as model_cmd, run, tune, urdf as urdf_cmd,
};
use spacemanip::config::{self as error, scenario};
use spacemanip::present::mesh::PackagePaths;
use spacemanip::present::scene::View;
use spacemanip::present::{animate, output, report};

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

use clap::{Parser, Subcommand};
use spacemanip_sim::Cancel;

use error::{EXIT_BAD_INPUT, EXIT_NUMERICAL, EXIT_OTHER, InputError};
use scenario::Scenario;

/// The flag every long command's runs stop on; set by SIGINT, SIGTERM and SIGHUP.
fn cancel() -> &'static Cancel {
    static CANCEL: OnceLock<Cancel> = OnceLock::new();
    CANCEL.get_or_init(Cancel::new)
}

/// Installs the handler of SIGINT (Ctrl-C), SIGTERM (what `kill` and Slurm send at a job's
/// time limit) and SIGHUP (a closed terminal) once: each stops the runs at their next step,
/// and the command writes its consistent partial outputs and exits 1.
fn install_signal_handlers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| cancel().cancel());
    });
}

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
        #[command(flatten)]
        io: RunArgs,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Reproduce Monte Carlo run N (its force, model error and initial draws).
        #[arg(long, default_value_t = 0)]
        run: u64,
        /// Also write `report.html`: scenario, summary, figures and an animation, in one
        /// self-contained page.
        #[arg(long)]
        report: bool,
        /// Where the report looks for `package://` meshes, before `ROS_PACKAGE_PATH` and the
        /// URDF's folder and its parents (repeatable).
        #[arg(long = "package-path", value_name = "DIR")]
        package_path: Vec<PathBuf>,
    },
    /// Monte Carlo: N seeded realisations in parallel; runs.csv, enorm_grid.csv, summary.json, figures.
    #[command(after_help = EXIT_CODES)]
    Mc {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Number of realisations.
        #[arg(long)]
        runs: u64,
        /// Worker threads (default: one per core). The outputs do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Run only the indices r with r mod K = i (`i/K`); join shards with `merge`.
        #[arg(long, default_value = "0/1")]
        shard: String,
        /// Which draws each run redoes: a subset of force,uncertainty,initial (or all, none).
        #[arg(long, default_value = "all")]
        redraw: String,
        /// Continue the sweep whose journal the output directory holds, running only the
        /// runs it lacks (the same command line, `--resume` added); an empty or absent
        /// directory starts afresh.
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        #[command(flatten)]
        io: RunArgs,
        /// No progress bar, no summary on standard error.
        #[arg(long)]
        quiet: bool,
    },
    /// Join Monte Carlo shards (`mc --shard i/K`) into one result, byte-identical to a single run.
    #[command(after_help = EXIT_CODES)]
    Merge {
        /// The shard directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Overwrite a non-empty output directory.
        #[arg(long)]
        force: bool,
    },
    /// Run several scenarios (e.g. the paper's law and the baselines) and overlay ‖e‖(t) and thrusts.
    #[command(after_help = EXIT_CODES)]
    Compare {
        /// The scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        #[command(flatten)]
        io: RunArgs,
    },
    /// Measure accuracy: each integrator setting against a checked reference (RK4 at half
    /// the stability guard's stable step, cross-checked at twice that step).
    #[command(after_help = EXIT_CODES)]
    Converge {
        /// The scenario file.
        scenario: PathBuf,
        /// Step of the RK4 reference [s] (default: half the guard's stable step); refused if
        /// outside RK4's stability region.
        #[arg(long)]
        reference_dt: Option<f64>,
        /// The most steps of an RK4 reference; beyond, the reference is the Rosenbrock
        /// method at rtol = 1e-10, atol = 1e-14.
        #[arg(long, default_value_t = converge::DEFAULT_MAX_STEPS)]
        reference_max_steps: u64,
        #[command(flatten)]
        io: RunArgs,
    },
    /// Search the TSM gains (c', c0, ω0, ω1, ε) for ‖e‖ ≤ 1e-6 after 3 s with 0 ≤ v ≤ 1 N.
    #[command(after_help = EXIT_CODES)]
    Tune {
        /// The scenario file.
        scenario: PathBuf,
        /// Random candidates (log-uniform, seeded by the scenario seed) besides the scenario's own.
        #[arg(long, default_value_t = 32)]
        samples: usize,
        /// Monte Carlo runs per candidate (the margin is the worst over them).
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// Search the 3^5 grid of the ranges instead of random samples.
        #[arg(long)]
        grid: bool,
        /// Propellant budget [kg]: a run's margin also takes 1 − propellant / budget
        /// (needs [flight], whose isp counts the propellant).
        #[arg(long, value_name = "KG")]
        propellant_budget: Option<f64>,
        /// Continue the search whose journal the output directory holds (the same command
        /// line, `--resume` added); an empty or absent directory starts afresh.
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        #[command(flatten)]
        io: RunArgs,
    },
    /// Evaluate Theorem 1's hypotheses (7), (8), (14), (2) along a run; check.csv, check.json, figure.
    #[command(after_help = EXIT_CODES)]
    Check {
        /// The scenario file.
        scenario: PathBuf,
        /// Also estimate a as the paper suggests (solve f(q) = p_d(t), nominal J and M).
        #[arg(long)]
        estimate_a: bool,
        /// Check Monte Carlo run N (its force and model error).
        #[arg(long, default_value_t = 0)]
        run: u64,
        #[command(flatten)]
        io: RunArgs,
    },
    /// Write `RUN_DIR/report.html` for a finished run (from its timeseries.csv and
    /// summary.json).
    #[command(after_help = EXIT_CODES)]
    Report {
        /// A directory written by `spacemanip sim`.
        run_dir: PathBuf,
        /// Where `package://` meshes are looked for, before `ROS_PACKAGE_PATH` and the
        /// URDF's folder and its parents (repeatable).
        #[arg(long = "package-path", value_name = "DIR")]
        package_path: Vec<PathBuf>,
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
        /// A URDF robot's view: xy (from +z), xz (from −y), yz (from +x) or iso (from
        /// (1, 1, 1)); by default xy for a planar root, else iso.
        #[arg(long, value_parser = parse_view)]
        view: Option<View>,
    },
    /// Print the model (M, C q̇, p, J, J̇q̇, B, momentum, kinetic energy) at one state, as JSON;
    /// with `--urdf`, any robot's (nq, nv, M, nle, ddq, com, h; frame_position, frame_J;
    /// the derivatives of ABA and RNEA).
    #[command(after_help = EXIT_CODES)]
    Model {
        /// Generalised coordinates: `q1,…,q6` [m, m, rad, rad, rad, rad] for the paper's
        /// robot; with `--urdf`, nq numbers in Pinocchio's layout (see `--list`).
        #[arg(long, allow_hyphen_values = true)]
        q: Option<String>,
        /// Generalised velocity (Pinocchio's `v`; `--qd` is an alias): `qd1,…,qd6`, or nv
        /// numbers with `--urdf`.
        #[arg(long = "v", visible_alias = "qd", allow_hyphen_values = true)]
        v: Option<String>,
        /// Take the plant parameters from this scenario (default: the paper's).
        scenario: Option<PathBuf>,
        /// A robot's URDF file instead of the paper's robot.
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// With `--urdf`: how the root link moves, free-flyer, planar or fixed.
        #[arg(long, default_value = "free-flyer")]
        root: String,
        /// With `--urdf`: generalised forces for `ddq` (default zero).
        #[arg(long, allow_hyphen_values = true)]
        tau: Option<String>,
        /// With `--urdf`: also print this frame's position and Jacobian (a link or joint name).
        #[arg(long)]
        frame: Option<String>,
        /// With `--urdf`: list the joints with their q and v indices, and the frames.
        #[arg(long)]
        list: bool,
        /// With `--urdf`: also print the analytic derivatives (nv × nv, lists of rows):
        /// `ddq_dq`, `ddq_dv`, `Minv` of ABA at `--tau`, and `dtau_dq`, `dtau_dv` of RNEA
        /// at `a = ddq` (Pinocchio's conventions: ∂/∂q in the tangent space at q).
        #[arg(long)]
        derivatives: bool,
    },
    /// Time CRBA, nle, ABA, CRBA + nle + solve, a frame Jacobian and the ABA and RNEA
    /// derivatives on a URDF robot (ns per call, best of 7 × CALLS calls over 64 random
    /// states, as Pinocchio's bench_urdf).
    #[command(after_help = EXIT_CODES)]
    BenchDynamics {
        /// The robot's URDF file.
        #[arg(long)]
        urdf: PathBuf,
        /// free-flyer, planar or fixed.
        #[arg(long, default_value = "free-flyer")]
        root: String,
        /// The frame of the Jacobian (a link or joint name).
        #[arg(long)]
        frame: String,
        /// Calls per repetition.
        #[arg(long, default_value_t = 20_000)]
        calls: usize,
    },
}

/// The options every scenario-running command shares.
#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Output directory (default: `runs/<name>-<command>/`; for `sim`, `output.dir`, else
    /// `runs/<name>/`; for `compare`, `runs/compare/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a key with a TOML value, e.g. `--set controller.eps=0.02` (for `compare`, in
    /// every scenario).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Overwrite a non-empty output directory.
    #[arg(long)]
    force: bool,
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
            io,
            quiet,
            run,
            report,
            package_path,
        } => cmd_sim(
            &scenario,
            &io,
            quiet,
            run,
            report,
            &PackagePaths::with_environment(&package_path),
        ),
        Command::Mc {
            scenario,
            runs,
            threads,
            shard,
            redraw,
            resume,
            io,
            quiet,
        } => cmd_mc(
            &scenario, runs, threads, &shard, &redraw, resume, &io, quiet,
        ),
        Command::Merge { dirs, out, force } => output::prepare_dir(&out, force)
            .map_err(Failure::from)
            .and_then(|()| mc::merge(&dirs, &out).map_err(Failure::from)),
        Command::Compare { scenarios, io } => {
            let dir = io.out.unwrap_or_else(|| output::default_dir("compare"));
            install_signal_handlers();
            output::prepare_dir(&dir, io.force)
                .map_err(Failure::from)
                .and_then(|()| {
                    compare::run(&scenarios, &io.set, &dir, cancel()).map_err(Failure::from)
                })
                .and_then(|()| {
                    interrupted_check(
                        &dir,
                        "compare.csv and compare.json mark the interrupted runs",
                    )
                })
        }
        Command::Converge {
            scenario,
            reference_dt,
            reference_max_steps,
            io,
        } => cmd_converge(
            &scenario,
            converge::ReferenceRequest {
                dt: reference_dt,
                max_steps: reference_max_steps,
            },
            &io,
        ),
        Command::Tune {
            scenario,
            samples,
            seeds,
            grid,
            propellant_budget,
            resume,
            io,
        } => cmd_tune(
            &scenario,
            &tune::Search {
                samples,
                seeds,
                grid,
                propellant_budget,
            },
            resume,
            &io,
        ),
        Command::Check {
            scenario,
            estimate_a,
            run,
            io,
        } => cmd_check(&scenario, estimate_a, run, &io),
        Command::Report {
            run_dir,
            package_path,
        } => report::from_run_dir(&run_dir, &PackagePaths::with_environment(&package_path))
            .map_err(run_dir_failure),
        Command::Animate {
            run_dir,
            gif,
            fps,
            speed,
            width,
            view,
        } => animate::from_run_dir(
            &run_dir,
            &gif,
            &animate::Options {
                fps,
                speed,
                width,
                view,
            },
        )
        .map_err(run_dir_failure),
        Command::Model {
            q,
            v,
            scenario,
            urdf,
            root,
            tau,
            frame,
            list,
            derivatives,
        } => cmd_model(q, v, scenario, urdf, root, tau, frame, list, derivatives),
        Command::BenchDynamics {
            urdf,
            root,
            frame,
            calls,
        } => urdf_cmd::bench_dynamics(&urdf, &root, &frame, calls).map_err(urdf_failure),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{}", f.message);
            ExitCode::from(f.code as u8)
        }
    }
}

fn urdf_failure(e: urdf_cmd::UrdfCmdError) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        message: format!("error: {e}"),
    }
}

/// `spacemanip model`: the paper's robot (`--q`, `--qd`, optional scenario), or a URDF robot.
fn cmd_model(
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
        return model_cmd::run(&q, &v, scenario.as_deref()).map_err(Failure::from);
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
    urdf_cmd::model(&args).map_err(urdf_failure)
}

fn run_dir_failure(e: error::RunDirError) -> Failure {
    Failure {
        code: e.code(),
        message: format!("error: {}", e.message()),
    }
}

/// The directory containing the scenario file (for relative paths inside it).
fn base_dir(path: &Path) -> PathBuf {
    spacemanip::config::scenario::base_dir(path)
}

/// `--view NAME`.
fn parse_view(name: &str) -> Result<View, String> {
    View::parse(name).ok_or_else(|| format!("`{name}`: expected xy, xz, yz or iso"))
}

fn cmd_sim(
    path: &Path,
    io: &RunArgs,
    quiet: bool,
    run_index: u64,
    report: bool,
    packages: &PackagePaths,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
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
        !quiet,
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

impl From<mc::McError> for Failure {
    fn from(e: mc::McError) -> Self {
        match e {
            mc::McError::Input(e) => e.into(),
            mc::McError::Interrupted => Self {
                code: EXIT_OTHER,
                message: "error: interrupted; runs.csv marks the interrupted runs; the same \
                          command line with --resume runs them"
                    .into(),
            },
            mc::McError::Other(m) => Self {
                code: EXIT_OTHER,
                message: format!("error: {m}"),
            },
        }
    }
}

fn cmd_mc(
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
    mc::run_mc(
        &scenario,
        &base_dir(path),
        runs,
        threads,
        shard,
        redraw,
        resume,
        &dir,
        quiet,
        cancel(),
    )
    .map_err(Failure::from)
}

impl From<compare::CompareError> for Failure {
    fn from(e: compare::CompareError) -> Self {
        match e {
            compare::CompareError::Input(e) => e.into(),
            compare::CompareError::Other(m) => Self {
                code: EXIT_OTHER,
                message: format!("error: {m}"),
            },
        }
    }
}

fn cmd_converge(
    path: &Path,
    request: converge::ReferenceRequest,
    io: &RunArgs,
) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    let dir = command_dir(out, &scenario, "converge");
    output::prepare_dir(&dir, force)?;
    install_signal_handlers();
    converge::run(&scenario, &base_dir(path), request, None, &dir, cancel()).map_err(
        |e| match e {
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
        },
    )?;
    interrupted_check(
        &dir,
        "converge.csv and converge.json mark the interrupted settings",
    )
}

/// Exit 1 if a signal stopped the command: its outputs, written consistently, say
/// `"status": "interrupted"`; `what` says what they hold.
fn interrupted_check(dir: &Path, what: &str) -> Result<(), Failure> {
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
fn prepare_sweep_dir(dir: &Path, force: bool, resume: bool) -> Result<(), InputError> {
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

fn cmd_tune(path: &Path, search: &tune::Search, resume: bool, io: &RunArgs) -> Result<(), Failure> {
    let (out, set, force) = (io.out.as_deref(), io.set.as_slice(), io.force);
    let scenario = Scenario::load(path, set)?;
    let dir = command_dir(out, &scenario, "tune");
    tune::check(&scenario, search)?;
    prepare_sweep_dir(&dir, force, resume)?;
    install_signal_handlers();
    tune::run(&scenario, &base_dir(path), search, resume, &dir, cancel())
        .map_err(input_or_other)?;
    interrupted_check(
        &dir,
        "tune.csv ranks the candidates whose runs all finished",
    )
}

fn cmd_check(path: &Path, estimate_a: bool, run_index: u64, io: &RunArgs) -> Result<(), Failure> {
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
fn command_dir(out: Option<&Path>, scenario: &Scenario, command: &str) -> PathBuf {
    out.map(Path::to_path_buf)
        .unwrap_or_else(|| output::default_dir(&format!("{}-{command}", scenario.name)))
}

/// A command's error: bad input (exit 2) or a message (exit 1).
fn input_or_other(e: Result<InputError, String>) -> Failure {
    match e {
        Ok(input) => input.into(),
        Err(message) => Failure {
            code: EXIT_OTHER,
            message: format!("error: {message}"),
        },
    }
}
