#!/usr/bin/env python3
"""Pinocchio 4.1 (C++, `bench_urdf` of shared/bench/pinocchio) and `spacemanip
bench-dynamics` side by side on the reference robots: nanoseconds per call and our time as
a fraction of Pinocchio's. The two programs run alternately, REPEAT times each per robot,
and the best time per call is kept (each run already takes the best of 7 repetitions of
20,000 calls): on a shared machine this keeps other load out of both figures alike.

    python3 crates/model/benches/compare_pinocchio.py PINOCCHIO_BENCH SPACEMANIP [--markdown]
        [--baseline OLD_SPACEMANIP]

With `--baseline`, an older build runs in the same rotation (Pinocchio, old, new) and each
cell reads `Pinocchio / old / new ns (old ratio → new ratio)`.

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
    ("tree_mixed.urdf", "fixed", "left_ee"),
    ("two_arm_hub.urdf", "planar", "left_ee"),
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


def best_of_all(cmds):
    best = [{} for _ in cmds]
    for _ in range(REPEAT):
        for cmd, b in zip(cmds, best):
            run(cmd, b)
    return best


def main():
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    pin_bin, ours_bin = sys.argv[1], sys.argv[2]
    markdown = "--markdown" in sys.argv
    baseline = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else None
    worst = 0.0
    rows = []
    for urdf, root, frame in CASES:
        path = os.path.join(ROBOTS, urdf)
        ours_args = ["bench-dynamics", "--urdf", path, "--root", root, "--frame", frame]
        cmds = [[pin_bin, path, root, frame], [ours_bin] + ours_args]
        if baseline:
            cmds.append([baseline] + ours_args)
        best = best_of_all(cmds)
        pin, ours = best[0], best[1]
        cells = []
        for ok, pk, _ in CALLS:
            ratio = ours[ok] / pin[pk]
            worst = max(worst, ratio)
            old = (best[2][ok], best[2][ok] / pin[pk]) if baseline else None
            cells.append((pin[pk], ours[ok], ratio, old))
        rows.append((urdf[:-5], root, ours["nv"], cells))
    if markdown:
        what = "Pinocchio / old / new (ratios)" if baseline else "Pinocchio / ours (ratio)"
        head = "| robot | root | nv | " + " | ".join(f"{t} {what}" for _, _, t in CALLS) + " |"
        print(head)
        print("|" + "---|" * (3 + len(CALLS)))
        def cell(p, o, r, old):
            if old is None:
                return f"{p:.0f} / {o:.0f} ns ({r:.2f}×)"
            return f"{p:.0f} / {old[0]:.0f} / {o:.0f} ns ({old[1]:.2f}× → {r:.2f}×)"

        for name, root, nv, cells in rows:
            print(f"| {name} | {root} | {nv} | " + " | ".join(cell(*c) for c in cells) + " |")
    else:
        print(f"{'robot':16s} {'root':10s} {'nv':>3s}  " + "  ".join(f"{t:>26s}" for _, _, t in CALLS))
        for name, root, nv, cells in rows:
            print(f"{name:16s} {root:10s} {nv:3d}  " + "  ".join(
                f"{p:8.0f} {o:8.0f} ns {r:5.2f}x" for p, o, r, _ in cells))
        print("(Pinocchio, ours, ours/Pinocchio per call)")
    print(f"worst ratio ours/Pinocchio: {worst:.2f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
