//! Long sweeps lose no work: `kill -9` at several points of a Monte Carlo and `--resume`
//! give the uninterrupted outputs byte for byte (wall times aside); SIGTERM and SIGHUP stop
//! every long command with consistent outputs marked interrupted; a torn journal line is
//! dropped, a journal of another sweep refused. Unix: signals are sent with `kill`.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::{bin, config, stderr, without_wall};

/// A short Monte Carlo: 60 runs of 1 s.
const RUNS: &str = "60";
const MC_ARGS: &[&str] = &[
    "--set",
    "integrator.t_end=1",
    "--set",
    "output.figures=false",
    "--quiet",
];

fn mc_command(out: &Path, extra: &[&str]) -> Command {
    let mut c = bin();
    c.arg("mc")
        .arg(config("paper.toml"))
        .args(["--runs", RUNS, "--threads", "2", "--out"])
        .arg(out)
        .args(MC_ARGS)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

fn mc(out: &Path, extra: &[&str]) -> Output {
    mc_command(out, extra).output().unwrap()
}

fn journal(dir: &Path) -> PathBuf {
    dir.join("journal.jsonl")
}

/// Complete lines of the journal (the header among them).
fn journal_lines(dir: &Path) -> usize {
    std::fs::read(journal(dir))
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args(["-s", name, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -s {name}");
}

/// Starts `command` and sends `name` once the journal in `dir` holds `records` run records;
/// returns the process's output and the records seen before the signal.
fn signal_after(mut command: Command, dir: &Path, records: usize, name: &str) -> (Output, usize) {
    let mut child = command.spawn().unwrap();
    let start = Instant::now();
    let seen = loop {
        let n = journal_lines(dir).saturating_sub(1);
        if n >= records {
            break n;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("ended ({status}) before {records} records; {n} written");
        }
        assert!(start.elapsed() < Duration::from_secs(300), "{n} records");
        std::thread::sleep(Duration::from_millis(5));
    };
    signal(&child, name);
    (child.wait_with_output().unwrap(), seen)
}

fn assert_same_mc(a: &Path, b: &Path) {
    for f in ["runs.csv", "enorm_grid.csv", "summary.json", "mc.json"] {
        assert!(
            without_wall(&a.join(f)) == without_wall(&b.join(f)),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn summary(dir: &Path, file: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap()
}

#[test]
fn kill_9_at_several_points_then_resume_equals_the_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference");
    let o = mc(&reference, &[]);
    assert!(o.status.success(), "{}", stderr(&o));

    let out = dir.path().join("killed");
    // Killed three times, each time later; every run the journal held before a kill
    // survives it (a record reaches the operating system when its run finishes).
    let mut command = mc_command(&out, &[]);
    for records in [3, 25, 45] {
        let (o, seen) = signal_after(command, &out, records, "KILL");
        assert_eq!(o.status.code(), None, "killed by the signal");
        let kept = journal_lines(&out) - 1;
        assert!(kept >= seen, "{kept} records after the kill, {seen} before");
        assert!(!out.join("runs.csv").exists(), "no outputs before the end");
        command = mc_command(&out, &["--resume"]);
    }
    let o = command.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_mc(&reference, &out);
    // One record per run, none twice.
    assert_eq!(journal_lines(&out), 61);

    // Resuming a finished sweep runs nothing and rewrites the same outputs.
    let o = mc(&out, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_mc(&reference, &out);
    assert_eq!(journal_lines(&out), 61);
}

#[test]
fn sigterm_stops_mc_with_rows_marked_interrupted_and_resume_finishes_it() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference");
    assert!(mc(&reference, &[]).status.success());
    let out = dir.path().join("terminated");
    let (o, _) = signal_after(mc_command(&out, &[]), &out, 10, "TERM");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    let s = summary(&out, "summary.json");
    assert_eq!(s["status"], "interrupted");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let statuses: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(statuses.len(), 60, "a row for every run");
    assert!(statuses.contains(&"interrupted"), "{statuses:?}");
    // Every run the journal held finished (ok, or failed: some model errors diverge).
    assert!(statuses.iter().filter(|s| **s != "interrupted").count() >= 10);
    // Interrupted runs are not journaled: --resume runs them again.
    let o = mc(&out, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_mc(&reference, &out);
    assert_eq!(summary(&out, "summary.json")["status"], "ok");
}

#[test]
fn resumed_shards_merge_into_the_one_process_result() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert!(mc(&whole, &[]).status.success());
    let s0 = dir.path().join("s0");
    let s1 = dir.path().join("s1");
    let (o, _) = signal_after(mc_command(&s0, &["--shard", "0/2"]), &s0, 8, "KILL");
    assert_eq!(o.status.code(), None);
    // A killed shard has no outputs: merge refuses it.
    assert!(mc(&s1, &["--shard", "1/2"]).status.success());
    let merged = dir.path().join("merged");
    let merge = |out: &Path| {
        bin()
            .arg("merge")
            .arg(&s0)
            .arg(&s1)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    assert!(!merge(&merged).status.success());
    let o = mc(&s0, &["--shard", "0/2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let merged = dir.path().join("merged2");
    let o = merge(&merged);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["runs.csv", "enorm_grid.csv"] {
        assert_eq!(
            without_wall(&whole.join(f)),
            without_wall(&merged.join(f)),
            "{f}"
        );
    }
}

#[test]
fn a_torn_last_line_is_dropped_and_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference");
    assert!(mc(&reference, &[]).status.success());
    let out = dir.path().join("torn");
    assert!(mc(&out, &[]).status.success());
    // Cut the journal in the middle of its last record, as a crash during the write would.
    let bytes = std::fs::read(journal(&out)).unwrap();
    std::fs::write(journal(&out), &bytes[..bytes.len() - 100]).unwrap();
    let o = mc(&out, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("dropped line 61, a record the interruption cut short"),
        "{}",
        stderr(&o)
    );
    // The run was redone and the journal is whole again.
    assert_same_mc(&reference, &out);
    assert_eq!(std::fs::read(journal(&out)).unwrap().len(), bytes.len());
    // A damaged line before the last is corruption, not a torn write: refused.
    let mut bad = bytes.clone();
    let second_line = bad.iter().position(|&c| c == b'\n').unwrap() + 20;
    bad[second_line] ^= 0x04;
    std::fs::write(journal(&out), &bad).unwrap();
    let o = mc(&out, &["--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("line 2 is damaged"), "{}", stderr(&o));
}

#[test]
fn a_journal_of_another_sweep_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mc");
    let short = |out: &Path, extra: &[&str]| {
        bin()
            .arg("mc")
            .arg(config("paper.toml"))
            .arg("--out")
            .arg(out)
            .args(["--set", "integrator.t_end=0.2", "--quiet"])
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(short(&out, &["--runs", "4"]).status.success());
    let before = std::fs::read(journal(&out)).unwrap();
    for (extra, expected) in [
        (
            vec!["--runs", "4", "--set", "controller.eps=0.02", "--resume"],
            "scenario differs (controller.eps: 0.02 here, 0.01 in the journal)",
        ),
        (
            vec!["--runs", "5", "--resume"],
            "--runs differs (5 here, 4 in the journal)",
        ),
        (
            vec!["--runs", "4", "--redraw", "force", "--resume"],
            "--redraw differs (\"force\" here, \"force,uncertainty,initial\" in the journal)",
        ),
        (
            vec!["--runs", "4", "--shard", "1/2", "--resume"],
            "--shard differs (\"1/2\" here, \"0/1\" in the journal)",
        ),
    ] {
        let o = short(&out, &extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("journal.jsonl"), "{}", stderr(&o));
    }
    assert_eq!(
        std::fs::read(journal(&out)).unwrap(),
        before,
        "journal untouched"
    );
    // Not a journal at all.
    std::fs::write(journal(&out), "run,status\n0,ok\n").unwrap();
    let o = short(&out, &["--runs", "4", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not a spacemanip journal"),
        "{}",
        stderr(&o)
    );
    // A non-empty directory without a journal is not resumed, nor overwritten.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let o = short(&other, &["--runs", "4", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--resume continues only"),
        "{}",
        stderr(&o)
    );
    // An absent directory starts afresh.
    let fresh = dir.path().join("fresh");
    assert!(short(&fresh, &["--runs", "2", "--resume"]).status.success());
    assert_eq!(journal_lines(&fresh), 3);
}

/// A long command of each kind stops on SIGTERM and on SIGHUP with its outputs marked
/// interrupted and exit code 1.
#[test]
fn sigterm_and_sighup_stop_every_long_command_consistently() {
    let long_rk4 = [
        "--set",
        "integrator.method=rk4",
        "--set",
        "integrator.dt=5e-6",
    ];
    let dir = tempfile::tempdir().unwrap();
    type Case<'a> = (&'a str, Vec<&'a str>, &'a str);
    let cases: Vec<Case> = vec![
        ("sim", long_rk4.to_vec(), "summary.json"),
        ("compare", long_rk4.to_vec(), "compare.json"),
        ("converge", vec!["--reference-dt", "1e-6"], "converge.json"),
        ("tune", vec!["--samples", "8", "--seeds", "2"], "tune.json"),
    ];
    for signal_name in ["TERM", "HUP"] {
        for (command, args, file) in &cases {
            let out = dir.path().join(format!("{command}-{signal_name}"));
            let mut c = bin();
            c.arg(command).arg(config("paper.toml"));
            if *command == "compare" {
                c.arg(config("nominal.toml"));
            }
            c.arg("--out")
                .arg(&out)
                .args(args)
                .stdout(Stdio::null())
                .stderr(Stdio::piped());
            let mut child = c.spawn().unwrap();
            let start = Instant::now();
            while !out.exists() {
                assert!(start.elapsed() < Duration::from_secs(60), "no output dir");
                std::thread::sleep(Duration::from_millis(20));
            }
            std::thread::sleep(Duration::from_millis(700));
            assert!(child.try_wait().unwrap().is_none(), "{command} ended first");
            signal(&child, signal_name);
            let o = child.wait_with_output().unwrap();
            assert_eq!(
                o.status.code(),
                Some(1),
                "{command} {signal_name}: {}",
                stderr(&o)
            );
            assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
            assert_eq!(
                summary(&out, file)["status"],
                "interrupted",
                "{command} {signal_name}"
            );
            for e in std::fs::read_dir(&out).unwrap() {
                let name = e.unwrap().file_name().to_string_lossy().into_owned();
                assert!(!name.contains(".tmp-"), "left over: {name}");
            }
        }
    }
}

#[test]
fn tune_resumes_to_the_uninterrupted_ranking() {
    let dir = tempfile::tempdir().unwrap();
    let tune = |out: &Path, extra: &[&str]| {
        let mut c = bin();
        c.arg("tune")
            .arg(config("paper.toml"))
            .args([
                "--samples",
                "6",
                "--seeds",
                "2",
                "--set",
                "integrator.t_end=3.2",
            ])
            .arg("--out")
            .arg(out)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        c
    };
    let reference = dir.path().join("reference");
    let o = tune(&reference, &[]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("killed");
    let (o, _) = signal_after(tune(&out, &[]), &out, 4, "KILL");
    assert_eq!(o.status.code(), None);
    let (o, _) = signal_after(tune(&out, &["--resume"]), &out, 9, "TERM");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(summary(&out, "tune.json")["status"], "interrupted");
    let o = tune(&out, &["--resume"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        without_wall(&reference.join("tune.csv")),
        without_wall(&out.join("tune.csv"))
    );
    assert_eq!(
        without_wall(&reference.join("tune.json")),
        without_wall(&out.join("tune.json"))
    );
    assert_eq!(journal_lines(&out), 1 + 7 * 2);
}
