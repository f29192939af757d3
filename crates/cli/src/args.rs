//! The command line: every subcommand, its arguments and their help (clap).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use spacemanip_report::scene::View;
use spacemanip_study::converge;

/// What `spacemanip --help` says the program is (the root package's description).
const ABOUT: &str = "Simulate and control free-flying space manipulators: TSM control with an \
estimated extended transposed Jacobian";

pub(crate) const EXIT_CODES: &str = "Exit codes: 0 success, 2 bad input (scenario, arguments, output directory), \
3 numerical failure (non-finite state, unstable step, rank-deficient B̂, singular Ĵ, …), 1 anything else \
(I/O while writing, interrupted).";

/// Simulate and control a free-flying space manipulator (TSM + estimated extended transposed
/// Jacobian).
#[derive(Parser, Debug)]
#[command(name = "spacemanip", version, about = ABOUT, after_help = EXIT_CODES)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Command {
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
pub(crate) struct RunArgs {
    /// Output directory (default: `runs/<name>-<command>/`; for `sim`, `output.dir`, else
    /// `runs/<name>/`; for `compare`, `runs/compare/`).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Override a key with a TOML value, e.g. `--set controller.eps=0.02` (for `compare`, in
    /// every scenario).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) set: Vec<String>,
    /// Overwrite a non-empty output directory.
    #[arg(long)]
    pub(crate) force: bool,
}

/// `--view NAME`.
fn parse_view(name: &str) -> Result<View, String> {
    View::parse(name).ok_or_else(|| format!("`{name}`: expected xy, xz, yz or iso"))
}
