#!/usr/bin/env python3
"""The Python package's overheads over the Rust it calls (docs/python.md, section Speed).

    python3 crates/python/benches/bench.py [--cli target/release/spacemanip]

1. `Robot.aba` per call from Python (NumPy arrays in, a NumPy array out; 64 random states
   cycled, best of 7 repetitions of CALLS calls, as `spacemanip bench-dynamics`) against
   `spacemanip bench-dynamics`'s Rust ns per call on the same robot: the overhead is the
   difference (target ≤ 1 µs).
2. `spacemanip.simulate` of the paper's scenario against the CLI's own integration time
   (`wall_s` of summary.json: the run alone, as Python's `summary["wall_s"]` is, and the
   whole process), interleaved, minimum of ROUNDS each (target: within 5 %).
"""

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import spacemanip

REPO = Path(__file__).resolve().parents[3]
ALTERNATIONS = 5
ROBOTS = [("arm7_spacecraft.urdf", "free-flyer", "tool0"),
          ("freeflyer_arm3.urdf", "free-flyer", "elbow"),
          ("paper_planar.urdf", "planar", "link3")]


def default_cli():
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "spacemanip"


def random_states(robot, k, rng):
    out = []
    for _ in range(k):
        q = robot.neutral()
        first = {"free-flyer": 7, "planar": 3, "fixed": 0}[robot.root]
        if robot.root == "free-flyer":
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        q[first:] = rng.uniform(-np.pi, np.pi, robot.nq - first)
        out.append((q, rng.uniform(-1, 1, robot.nv), rng.uniform(-2, 2, robot.nv)))
    return out


def python_ns(robot, states, calls, reps=7):
    aba = robot.aba
    k = len(states)
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        for i in range(calls):
            q, v, tau = states[i % k]
            aba(q, v, tau)
        best = min(best, (time.perf_counter_ns() - t0) / calls)
    return best


def loop_ns(states, calls, reps=7):
    """The bare Python loop with the same unpacking (part of what a user pays)."""
    k = len(states)
    best = float("inf")
    f = lambda q, v, t: None  # noqa: E731
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        for i in range(calls):
            q, v, tau = states[i % k]
            f(q, v, tau)
        best = min(best, (time.perf_counter_ns() - t0) / calls)
    return best


def bench_aba(cli, calls):
    rng = np.random.default_rng(1)
    print(f"Robot.aba: Python call vs Rust call (ns per call; each the best of 7 x {calls} "
          f"calls, minimum over {ALTERNATIONS} interleaved rounds)")
    print(f"{'robot':<22} {'root':<10} {'nv':>3} {'Rust':>8} {'Python':>8} {'overhead':>9}"
          f" {'(loop alone)':>12}")
    rows = []
    for urdf, root, frame in ROBOTS:
        path = REPO / "configs" / "robots" / urdf
        robot = spacemanip.Robot.from_urdf(path, root=root)
        states = random_states(robot, 64, rng)
        # Interleaved: the machine's load drifts; each side's minimum over the rounds.
        rust, py, bare = [], [], []
        for _ in range(ALTERNATIONS):
            out = subprocess.run(
                [str(cli), "bench-dynamics", "--urdf", str(path), "--root", root, "--frame",
                 frame, "--calls", str(calls)], capture_output=True, text=True, check=True)
            rust.append(json.loads(out.stdout)["aba_ns"])
            py.append(python_ns(robot, states, calls))
            bare.append(loop_ns(states, calls))
        over = min(py) - min(rust)
        rows.append((urdf, root, over))
        print(f"{urdf:<22} {root:<10} {robot.nv:>3} {min(rust):>8.1f} {min(py):>8.1f} "
              f"{over:>9.1f} {min(bare):>12.1f}")
    return rows


def bench_simulate(cli, rounds, t_end):
    scenario = REPO / "configs" / "paper.toml"
    sets = {} if t_end is None else {"integrator.t_end": t_end}
    set_args = [] if t_end is None else ["--set", f"integrator.t_end={t_end}"]
    py_run, py_call, cli_run, cli_proc = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            t0 = time.perf_counter()
            run = spacemanip.simulate(scenario, set=sets)
            py_call.append(time.perf_counter() - t0)
            py_run.append(run.summary["wall_s"])
            out = Path(tmp) / f"cli-{r}"
            t0 = time.perf_counter()
            subprocess.run([str(cli), "sim", str(scenario), "--quiet", "--out", str(out),
                            "--set", "output.figures=false", *set_args], check=True)
            cli_proc.append(time.perf_counter() - t0)
            cli_run.append(json.loads((out / "summary.json").read_text())["wall_s"])
    what = f"t_end = {t_end} s" if t_end is not None else "the scenario's t_end"
    print(f"\nsimulate(configs/paper.toml, {what}): min of {rounds}, interleaved")
    print(f"  integration (wall_s):  Python {min(py_run):.4f} s, CLI {min(cli_run):.4f} s,"
          f" ratio {min(py_run) / min(cli_run):.4f}")
    print(f"  whole call:            Python simulate() {min(py_call):.4f} s, CLI process "
          f"(figures off) {min(cli_proc):.4f} s")
    return min(py_run) / min(cli_run)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default=str(default_cli()))
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--t-end", type=float, default=None, help="[s] (default: the scenario's)")
    args = ap.parse_args()
    bench_aba(args.cli, args.calls)
    bench_simulate(args.cli, args.rounds, args.t_end)


if __name__ == "__main__":
    main()
