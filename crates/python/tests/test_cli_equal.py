"""`spacemanip.simulate` computes what `spacemanip sim` computes: the same time series
(digit for digit, as timeseries.csv prints them) and the same summary.json (but the wall
time), for the paper's scenario and for a URDF robot's."""

import csv
import json
import subprocess

import numpy as np
import pytest

import spacemanip

SHORT = {"integrator.t_end": 1}


def cli_sim(cli, scenario, out, sets):
    args = [str(cli), "sim", str(scenario), "--out", str(out), "--quiet"]
    for k, v in sets.items():
        args += ["--set", f"{k}={spacemanip.toml_value(v)}"]
    subprocess.run(args, check=True)
    with open(out / "timeseries.csv", newline="") as f:
        rows = list(csv.reader(f))
    summary = json.loads((out / "summary.json").read_text())
    return rows[0], np.array(rows[1:], dtype=float), summary


def without_wall(summary):
    s = dict(summary)
    s.pop("wall_s")
    return s


@pytest.mark.parametrize("scenario,sets", [
    ("configs/paper.toml", SHORT),
    ("configs/paper-urdf.toml", {"integrator.t_end": 0.5}),
    ("configs/robots/../paper.toml", {"integrator.t_end": 0.05, "integrator.method": "rk4",
                                      "integrator.dt": 5e-6, "controller.eps": 0.02}),
    ("configs/paper.toml", {"integrator.t_end": 0.05, "integrator.method": "dopri5"}),
])
def test_simulate_equals_cli(repo, cli, tmp_path, scenario, sets):
    path = repo / scenario
    header, table, summary = cli_sim(cli, path, tmp_path / "cli", sets)
    run = spacemanip.simulate(path, set=sets)
    assert run.status == "ok"
    assert run.names["header"] == header
    ours = np.column_stack([run.t, run.q, run.qd, run.e, run.e_norm, run.s_norm, run.w,
                            run.v, run.v_cmd, run.F])
    assert ours.shape == table.shape
    # The CSV prints shortest round-trip decimals: equal floats, bit for bit.
    assert np.array_equal(ours, table), np.abs(ours - table).max()
    assert without_wall(run.summary) == without_wall(summary)
    for name in ("t", "q", "qd", "e", "e_norm", "v", "v_cmd", "F"):
        a = getattr(run, name)
        assert a.dtype == np.float64 and a.flags.c_contiguous, name
        assert a.shape[0] == len(run.t)


def test_write_is_the_cli_output(repo, cli, tmp_path):
    path = repo / "configs/paper.toml"
    cli_sim(cli, path, tmp_path / "cli", SHORT)
    run = spacemanip.simulate(path, set=SHORT)
    out = run.write(tmp_path / "py")
    assert (out / "timeseries.csv").read_bytes() == (tmp_path / "cli" / "timeseries.csv").read_bytes()
    ours = json.loads((out / "summary.json").read_text())
    theirs = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert without_wall(ours) == without_wall(theirs)
    cli_files = sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert sorted(p.name for p in out.iterdir()) == cli_files
    with pytest.raises(spacemanip.ScenarioError, match="not empty"):
        run.write(tmp_path / "py")
    run.write(tmp_path / "py", force=True)


def test_text_scenario_and_set_values(repo):
    text = (repo / "configs/paper.toml").read_text()
    a = spacemanip.simulate(text, set={"integrator.t_end": 0.2})
    b = spacemanip.simulate(repo / "configs/paper.toml", set={"integrator.t_end": 0.2})
    assert np.array_equal(a.e, b.e)
    assert a.summary["scenario"] == b.summary["scenario"]
    # Lists, strings and booleans become TOML as the CLI's --set reads them.
    c = spacemanip.simulate(repo / "configs/paper.toml", set={
        "integrator.t_end": 0.2, "initial.q": [0.0, 0.0, 0.0, -0.4, 2.1, -0.1],
        "integrator.method": "rk4", "integrator.dt": 5e-6, "output.figures": False})
    assert c.summary["integrator"] != b.summary["integrator"]
    assert c.summary["scenario"]["output"]["figures"] is False


def test_monte_carlo_equals_cli(repo, cli, tmp_path):
    path = repo / "configs/paper.toml"
    sets = {"integrator.t_end": 0.3}
    args = [str(cli), "mc", str(path), "--runs", "3", "--threads", "2", "--quiet",
            "--out", str(tmp_path / "cli"), "--set", "integrator.t_end=0.3"]
    subprocess.run(args, check=True)
    mc = spacemanip.monte_carlo(path, runs=3, threads=1, set=sets, out=tmp_path / "py")
    theirs = json.loads((tmp_path / "cli" / "summary.json").read_text())
    strip = lambda s: {k: v for k, v in s.items() if "wall" not in k and k != "threads"}
    assert strip(mc.summary) == strip(theirs)
    assert len(mc.runs["run"]) == 3
    with open(tmp_path / "cli" / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for col in ("e_norm_initial", "e_norm_at_0.3", "thrust_max", "e_norm_max_after_3s"):
        theirs = [float(r[col]) if r[col] != "" else np.nan for r in rows]
        np.testing.assert_array_equal(mc.runs[col], theirs, err_msg=col)
    assert mc.runs["status"] == [r["status"] for r in rows]


def test_check_and_compare(repo, tmp_path):
    doc = spacemanip.check(repo / "configs/paper.toml", set={"integrator.t_end": 0.2},
                           out=tmp_path / "check")
    assert (tmp_path / "check" / "check.csv").exists()
    assert isinstance(doc, dict) and doc
    cmp = spacemanip.compare([repo / "configs/paper.toml",
                              repo / "configs/baseline-transpose-pd.toml"],
                             set={"integrator.t_end": 0.2}, out=tmp_path / "cmp")
    assert (tmp_path / "cmp" / "compare.csv").exists()
    assert cmp


def test_to_pandas(repo):
    pd = pytest.importorskip("pandas")
    run = spacemanip.simulate(repo / "configs/paper.toml", set={"integrator.t_end": 0.1})
    df = run.to_pandas()
    assert list(df.columns) == run.names["header"]
    assert np.array_equal(df["t"].to_numpy(), run.t)
    assert isinstance(df, pd.DataFrame)
