"""docs/cluster.md's recipes: Monte Carlo shards over GNU parallel, joined by `merge`,
equal a single-process sweep; the same from Python."""

import json
import subprocess

import spacemanip
from conftest import need_tool

RUNS, K = 6, 3
SET = "integrator.t_end=0.2"


def comparable(d):
    summary = json.loads((d / "summary.json").read_text())
    summary = {k: v for k, v in summary.items() if "wall" not in k}
    return (d / "runs.csv").read_text(), summary


def single(cli, repo, out):
    subprocess.run([str(cli), "mc", str(repo / "configs/paper.toml"), "--runs", str(RUNS),
                    "--threads", "1", "--quiet", "--set", SET, "--out", str(out)], check=True)
    return out


def strip_wall(text):
    """runs.csv without its wall-time column, if it has one."""
    rows = [line.split(",") for line in text.splitlines()]
    drop = [j for j, name in enumerate(rows[0]) if "wall" in name]
    return [[c for j, c in enumerate(r) if j not in drop] for r in rows]


def test_gnu_parallel_shards_merge_to_the_single_sweep(cli, repo, tmp_path):
    parallel = need_tool("parallel")
    cmd = (f"{cli} mc {repo / 'configs/paper.toml'} --runs {RUNS} --threads 1 --quiet "
           f"--set {SET} --shard {{}}/{K} --out {tmp_path}/shard-{{}}")
    subprocess.run([parallel, "-j", str(K), "--halt", "now,fail=1", cmd, ":::",
                    *map(str, range(K))], check=True)
    subprocess.run([str(cli), "merge", *[str(tmp_path / f"shard-{i}") for i in range(K)],
                    "--out", str(tmp_path / "all")], check=True)
    runs_m, sum_m = comparable(tmp_path / "all")
    runs_s, sum_s = comparable(single(cli, repo, tmp_path / "single"))
    assert strip_wall(runs_m) == strip_wall(runs_s)
    assert sum_m == sum_s


def test_python_shards_merge_to_the_single_sweep(cli, repo, tmp_path):
    for i in range(K):
        spacemanip.monte_carlo(repo / "configs/paper.toml", runs=RUNS, threads=1,
                               shard=f"{i}/{K}", set={"integrator.t_end": 0.2},
                               out=tmp_path / f"shard-{i}")
    mc = spacemanip.merge([tmp_path / f"shard-{i}" for i in range(K)], tmp_path / "all")
    assert len(mc.runs["run"]) == RUNS
    runs_m, sum_m = comparable(tmp_path / "all")
    runs_s, sum_s = comparable(single(cli, repo, tmp_path / "single"))
    assert strip_wall(runs_m) == strip_wall(runs_s)
    assert sum_m == sum_s
