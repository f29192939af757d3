//! The corpus of bad scenarios in `tests/bad_scenarios/`: every file must be refused with
//! exit code 2, a message holding each of its `# expect:` fragments (`{file}` stands for the
//! file's name, so `{file}:12:` asserts the line), and no output directory.
//!
//! Header lines of a corpus file: `# expect: FRAGMENT` (one or more), `# args: ARG …`
//! (extra command-line arguments, split on whitespace), `# out: scenario` (no `--out`: the
//! scenario's own `output.dir` is used).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{bin, root, stderr};

/// A corpus file and what it must produce.
struct Case {
    path: PathBuf,
    expects: Vec<String>,
    args: Vec<String>,
    own_out: bool,
}

fn parse_case(path: &Path) -> Case {
    let text = std::fs::read_to_string(path).unwrap();
    let name = path.file_name().unwrap().to_str().unwrap();
    let mut case = Case {
        path: path.to_path_buf(),
        expects: Vec::new(),
        args: Vec::new(),
        own_out: false,
    };
    for line in text.lines().take_while(|l| l.starts_with('#')) {
        if let Some(e) = line.strip_prefix("# expect: ") {
            case.expects.push(e.replace("{file}", name));
        } else if let Some(a) = line.strip_prefix("# args: ") {
            case.args = a.split_whitespace().map(String::from).collect();
        } else if line.trim() == "# out: scenario" {
            case.own_out = true;
        }
    }
    case
}

fn corpus() -> Vec<Case> {
    let dir = root().join("tests/bad_scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files.iter().map(|p| parse_case(p)).collect()
}

/// A refusal takes milliseconds; a bad scenario that is accepted would run a simulation.
const TIMEOUT: Duration = Duration::from_secs(20);

/// Runs `cmd`, or kills it after [`TIMEOUT`].
fn run_with_timeout(cmd: &mut Command) -> Option<Output> {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > TIMEOUT {
            child.kill().unwrap();
            child.wait().unwrap();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Some(child.wait_with_output().unwrap())
}

#[test]
fn corpus_is_large_and_every_case_checks_key_line_or_argument() {
    let cases = corpus();
    assert!(cases.len() >= 99, "only {} bad scenarios", cases.len());
    for c in &cases {
        let name = c.path.file_name().unwrap().to_str().unwrap();
        assert!(c.expects.len() >= 2, "{name}: fewer than two fragments");
        // A file's fault is located by its line; a `--set` fault by its argument.
        let located = c.expects.iter().any(|e| e.starts_with(&format!("{name}:")))
            || c.expects.iter().any(|e| e.starts_with("--set "));
        assert!(located, "{name}: no line or --set fragment");
    }
}

#[test]
fn every_bad_scenario_is_refused_with_exit_2_and_a_located_message() {
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (k, c) in corpus().iter().enumerate() {
        let out = tmp.path().join(format!("out{k}"));
        let mut cmd = bin();
        cmd.arg("sim").arg(&c.path).arg("--quiet").args(&c.args);
        if !c.own_out {
            cmd.arg("--out").arg(&out);
        }
        // Relative default output directories (`runs/<name>`) land in the temporary dir.
        let name = c.path.file_name().unwrap().to_string_lossy().into_owned();
        let Some(o) = run_with_timeout(cmd.current_dir(tmp.path())) else {
            failures.push(format!("{name}: accepted: still running after {TIMEOUT:?}"));
            continue;
        };
        let err = stderr(&o);
        if o.status.code() != Some(2) {
            failures.push(format!("{name}: exit {:?}, stderr: {err}", o.status.code()));
        }
        for e in &c.expects {
            if !err.contains(e.as_str()) {
                failures.push(format!("{name}: stderr lacks {e:?}: {err}"));
            }
        }
        if !err.starts_with("error: ") || err.lines().count() != 1 {
            failures.push(format!("{name}: not one `error:` line: {err}"));
        }
        if out.exists() || tmp.path().join("runs").exists() {
            failures.push(format!("{name}: an output directory was created"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
