#!/usr/bin/env python3
"""Interleaved A/B timing of two builds of spacemanip (e.g. before and after a change).

Single timings drift 5-10 % on a shared machine, so each measurement alternates the two
builds N times (A, B, A, B, ...) and reports the minimum and median of each side.

    benches/ab_compare.py A_DIR B_DIR [N]

A_DIR and B_DIR are checkouts with release builds: `cargo build --release` and
`cargo bench -p spacemanip-sim --bench closed_loop --no-run` in each (the script runs
`target/release/spacemanip` and the newest `target/release/deps/closed_loop-*`). Run it on
an otherwise idle machine; it prints one line per measurement and writes nothing else.
"""
import glob
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time


def bench_exe(root):
    exes = [p for p in glob.glob(f"{root}/target/release/deps/closed_loop-*")
            if os.access(p, os.X_OK) and not p.endswith(".d")]
    return max(exes, key=os.path.getmtime)


def cli(root, args, out):
    subprocess.run([f"{root}/target/release/spacemanip"] + args + ["--out", out, "--force", "--quiet"],
                   cwd=root, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.load(open(f"{out}/summary.json"))["wall_s"]


def crit(root, name):
    r = subprocess.run([bench_exe(root), "--bench", name, "--warm-up-time", "1",
                        "--measurement-time", "3", "--noplot"], cwd=root,
                       capture_output=True, text=True, check=True)
    m = re.search(r"time:\s+\[\S+ \S+ (\S+) (\S+)", r.stdout)
    scale = {"ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}[m.group(2)]
    return float(m.group(1)) * scale


def main():
    a, b = sys.argv[1], sys.argv[2]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 8
    tmp = tempfile.mkdtemp(prefix="ab-")
    paper = ["sim", "configs/paper.toml", "--set", "output.figures=false"]
    rk4 = paper + ["--set", 'integrator.method="rk4"', "--set", "integrator.dt=1e-5",
                   "--set", 'integrator.on_unstable="warn"']
    mc = ["mc", "configs/paper.toml", "--runs", "1000", "--set", "integrator.t_end=5",
          "--set", "output.figures=false"]
    cases = [
        ("right-hand side [s] (criterion)", lambda r, s: crit(r, "^closed loop: rhs")),
        ("full observation [s] (criterion)", lambda r, s: crit(r, "^closed loop: evaluate")),
        ("configs/paper.toml 25 s adaptive, wall_s", lambda r, s: cli(r, paper, f"{tmp}/sim-{s}")),
        ("configs/paper.toml 25 s RK4 dt 1e-5, wall_s", lambda r, s: cli(r, rk4, f"{tmp}/rk4-{s}")),
        ("Monte Carlo 1000 x 5 s, 2 threads, wall_s", lambda r, s: cli(r, mc, f"{tmp}/mc-{s}")),
    ]
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S')} A={a} B={b} N={n} load={os.getloadavg()}")
    for name, f in cases:
        vals = {"A": [], "B": []}
        for _ in range(n):
            for side, root in (("A", a), ("B", b)):
                vals[side].append(f(root, side))
        ma, mb = min(vals["A"]), min(vals["B"])
        print(f"{name}: A min {ma:.6g} median {statistics.median(vals['A']):.6g} | "
              f"B min {mb:.6g} median {statistics.median(vals['B']):.6g} | B/A {mb / ma:.4f}",
              flush=True)
    print(f"# end {time.strftime('%H:%M:%S')} load={os.getloadavg()}")


if __name__ == "__main__":
    main()
