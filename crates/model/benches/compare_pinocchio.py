#!/usr/bin/env python3
"""Pinocchio 4.1 (C++, `bench_urdf` of shared/bench/pinocchio) and `spacemanip
bench-dynamics` side by side on the reference robots: nanoseconds per call and our time as
a fraction of Pinocchio's. The two programs run alternately, REPEAT times each per robot,
and the best time per call is kept (each run already takes the best of 7 repetitions of
20,000 calls): on a shared machine this keeps other load out of both figures alike.

    python3 crates/model/benches/compare_pinocchio.py PINOCCHIO_BENCH SPACEMANIP [--markdown]

`just bench-pinocchio` builds both and runs this.
"""

import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROBOTS = os.path.join(HERE, "..", "tests", "data", "robots")
CASES = [
    ("freeflyer_arm3.urdf", "free-flyer", "ee"),
    ("freeflyer_arm3.urdf", "fixed", "ee"),
    ("paper_planar.urdf", "planar", "ee"),
    ("arm7_spacecraft.urdf", "free-flyer", "tool0"),
    ("two_arm_hub.urdf", "free-flyer", "left_ee"),
    ("tree_mixed.urdf", "free-flyer", "left_ee"),
]
# (our key, Pinocchio's key, column title)
CALLS = [
    ("crba_ns", "crba_ns", "CRBA"),
    ("nle_ns", "nle_ns", "nle"),
    ("aba_ns", "aba_ns", "ABA"),
    ("crba_nle_solve_ns", "crba_nle_llt_ns", "CRBA+nle+solve"),
    ("frame_jacobian_ns", "frame_jacobian_ns", "FK+frame J"),
    ("aba_derivatives_ns", "aba_derivatives_ns", "ABA derivatives"),
    ("rnea_derivatives_ns", "rnea_derivatives_ns", "RNEA derivatives"),
]
REPEAT = 5


def run(cmd, best):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    doc = json.loads(out.strip().splitlines()[-1])
    for k, v in doc.items():
        if k.endswith("_ns"):
            best[k] = min(best.get(k, float("inf")), v)
    best["nv"] = doc["nv"]


def best_of_both(pin_cmd, ours_cmd):
    pin, ours = {}, {}
    for _ in range(REPEAT):
        run(pin_cmd, pin)
        run(ours_cmd, ours)
    return pin, ours


def main():
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    pin_bin, ours_bin = sys.argv[1], sys.argv[2]
    markdown = "--markdown" in sys.argv
    worst = 0.0
    rows = []
    for urdf, root, frame in CASES:
        path = os.path.join(ROBOTS, urdf)
        pin, ours = best_of_both(
            [pin_bin, path, root, frame],
            [ours_bin, "bench-dynamics", "--urdf", path, "--root", root, "--frame", frame],
        )
        cells = []
        for ok, pk, _ in CALLS:
            ratio = ours[ok] / pin[pk]
            worst = max(worst, ratio)
            cells.append((pin[pk], ours[ok], ratio))
        rows.append((urdf[:-5], root, ours["nv"], cells))
    if markdown:
        head = "| robot | root | nv | " + " | ".join(f"{t} Pinocchio / ours (ratio)" for _, _, t in CALLS) + " |"
        print(head)
        print("|" + "---|" * (3 + len(CALLS)))
        for name, root, nv, cells in rows:
            print(f"| {name} | {root} | {nv} | " + " | ".join(
                f"{p:.0f} / {o:.0f} ns ({r:.2f}×)" for p, o, r in cells) + " |")
    else:
        print(f"{'robot':16s} {'root':10s} {'nv':>3s}  " + "  ".join(f"{t:>26s}" for _, _, t in CALLS))
        for name, root, nv, cells in rows:
            print(f"{name:16s} {root:10s} {nv:3d}  " + "  ".join(
                f"{p:8.0f} {o:8.0f} ns {r:5.2f}x" for p, o, r in cells))
        print("(Pinocchio, ours, ours/Pinocchio per call)")
    print(f"worst ratio ours/Pinocchio: {worst:.2f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
