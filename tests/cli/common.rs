//! Helpers: run the binary, short scenarios.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The built binary.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spacemanip"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `configs/<name>`.
pub fn config(name: &str) -> PathBuf {
    root().join("configs").join(name)
}

/// Runs `spacemanip sim` on `scenario` with `args`, quietly, into `out`.
pub fn sim(scenario: &Path, out: &Path, args: &[&str]) -> Output {
    bin()
        .arg("sim")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(args)
        .output()
        .expect("run spacemanip")
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The file without the wall-time column (CSV) or fields (JSON, at any depth).
pub fn without_wall(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if path.extension().is_some_and(|e| e == "json") {
        fn strip(v: &mut serde_json::Value) {
            match v {
                serde_json::Value::Object(m) => {
                    m.remove("wall_s");
                    m.values_mut().for_each(strip);
                }
                serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
                _ => {}
            }
        }
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        strip(&mut v);
        return serde_json::to_string_pretty(&v).unwrap();
    }
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    match header.iter().position(|h| *h == "wall_s") {
        None => text,
        Some(k) => text
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(k);
                f.join(",")
            })
            .collect::<Vec<_>>()
            .join("\n"),
    }
}

/// The paper's robot under the transposed-Jacobian PD law for 0.3 s, recorded every
/// millisecond: a loop that 50 Hz on/off valves (`ON_OFF_50_HZ`) keep bounded, where the
/// TSM law runs away (issue 27's tests).
pub const PD_SHORT: &[&str] = &[
    "--set",
    "controller={kind=\"transpose-pd\", kp=25, kd=10}",
    "--set",
    "integrator.t_end=0.3",
    "--set",
    "output.record_interval=0.001",
];

/// `--set` of a 50 Hz flight computer applying 4 ms after each sample to 0.5 N PWM valves
/// (2 ms minimum on-time, the remainder carried); later `--set flight.KEY=…` add to it.
pub const ON_OFF_50_HZ: &str = "flight={rate=50, delay=0.004, thrusters={mode=\"on-off\", \
     max_force=0.5, min_on_time=0.002, carry_remainder=true}}";
