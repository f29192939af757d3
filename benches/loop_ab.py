#!/usr/bin/env python3
"""A/B table of whole runs of two `spacemanip` binaries (before and after a change).

    benches/loop_ab.py BEFORE_BIN AFTER_BIN [N] [--callgrind] [--before-dir DIR]

For each of configs/paper.toml, paper-urdf.toml and freeflyer-arm3.toml (25 s each) it runs
`BIN sim CONFIG --out DIR --force` N times per binary, interleaved (A, B, A, B, ...), and
prints the minimum wall time (`wall_s` of summary.json: the run itself, without start-up),
the accepted steps and the right-hand sides. With --callgrind it also runs each binary once
under `valgrind --tool=callgrind` and prints the instructions per run and per right-hand
side. It also reports whether the two `timeseries.csv` are byte-identical. Each binary runs
in the current directory, or BEFORE_BIN in DIR with --before-dir (a checkout of the base
revision, whose configs/ it can read: `git archive BASE configs | tar -x -C DIR`).
"""
import filecmp
import json
import re
import subprocess
import sys
import tempfile

CONFIGS = ["paper", "paper-urdf", "freeflyer-arm3"]


def run(binary, config, out, valgrind=None, cwd=None):
    cmd = [binary, "sim", f"configs/{config}.toml", "--out", out, "--force"]
    if valgrind:
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={valgrind}"] + cmd
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=cwd)
    with open(f"{out}/summary.json") as f:
        return json.load(f)


def instructions(path):
    with open(path) as f:
        for line in f:
            m = re.match(r"summary: (\d+)", line) or re.match(r"totals: (\d+)", line)
            if m:
                return int(m.group(1))
    raise RuntimeError(f"no totals in {path}")


def main():
    argv = sys.argv[1:]
    dirs = {"before": None, "after": None}
    if "--before-dir" in argv:
        k = argv.index("--before-dir")
        dirs["before"] = argv[k + 1]
        del argv[k:k + 2]
    args = [a for a in argv if not a.startswith("--")]
    callgrind = "--callgrind" in argv
    before, after = args[0], args[1]
    n = int(args[2]) if len(args) > 2 else 8
    tmp = tempfile.mkdtemp()
    rows = []
    for config in CONFIGS:
        walls = {"before": [], "after": []}
        summary = {}
        for _ in range(n):
            for side, binary in (("before", before), ("after", after)):
                s = run(binary, config, f"{tmp}/{config}-{side}", cwd=dirs[side])
                walls[side].append(s["wall_s"])
                summary[side] = s
        same = filecmp.cmp(f"{tmp}/{config}-before/timeseries.csv",
                           f"{tmp}/{config}-after/timeseries.csv", shallow=False)
        row = {"config": config, "same_csv": same}
        for side, binary in (("before", before), ("after", after)):
            s = summary[side]
            row[side] = {"wall_min": min(walls[side]), "steps": s["steps"],
                         "rhs": s["rhs_evaluations"], "e_final": s.get("e_norm_final")}
            if callgrind:
                out = f"{tmp}/{config}-{side}.callgrind"
                run(binary, config, f"{tmp}/{config}-{side}-cg", valgrind=out, cwd=dirs[side])
                ins = instructions(out)
                row[side]["instructions"] = ins
                row[side]["per_rhs"] = ins / s["rhs_evaluations"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    print()
    print("| config | side | wall min [s] | steps | rhs | instructions | per rhs |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        for side in ("before", "after"):
            r = row[side]
            ins = f"{r['instructions'] / 1e9:.3f} G" if "instructions" in r else "–"
            per = f"{r['per_rhs'] / 1e3:.1f} k" if "per_rhs" in r else "–"
            print(f"| {row['config']} | {side} | {r['wall_min']:.3f} | {r['steps']} | "
                  f"{r['rhs']} | {ins} | {per} |")
        print(f"| {row['config']} | timeseries.csv identical | {row['same_csv']} | | | | |")


if __name__ == "__main__":
    main()
