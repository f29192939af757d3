//! The `spacemanip` command line over the study, scenario and report crates: clap's parsing
//! of every subcommand (`args`), the signal handlers (`signals`, the only place that installs
//! any), each command's run and printing (`commands`), the terminal that shows the studies'
//! lines and progress bars (`terminal`), and the exit codes of its failures (`failure`). The root package's binary is [`main`]; the libraries below never parse a
//! command line or touch signals, so the Python extension links none of this.

mod args;
mod commands;
mod failure;
mod signals;
mod terminal;

use std::process::ExitCode;

use clap::Parser;
use spacemanip_report::mesh::PackagePaths;
use spacemanip_report::{animate, output, report};
use spacemanip_study::{compare, converge, mc, tune, urdf as urdf_cmd};

use args::{Cli, Command};
use commands::{cmd_check, cmd_converge, cmd_mc, cmd_model, cmd_sim, cmd_tune, interrupted_check};
use failure::{Failure, run_dir_failure, urdf_failure};
use signals::{cancel, install_signal_handlers};
use terminal::Terminal;

/// Parses the command line, runs the command and prints its failure, if any: the exit code
/// says which kind (`spacemanip --help` lists them).
#[must_use]
pub fn main() -> ExitCode {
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
                    compare::run(&scenarios, &io.set, &dir, &Terminal::new(false), cancel())
                        .map_err(Failure::from)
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
            .map(|warnings| {
                for w in warnings {
                    eprintln!("warning: report: {w}");
                }
            })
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
        } => urdf_cmd::bench_dynamics(&urdf, &root, &frame, calls, &Terminal::new(true))
            .map_err(urdf_failure),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{}", f.message);
            ExitCode::from(f.code as u8)
        }
    }
}
