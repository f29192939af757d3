"""The examples run (short settings), so they cannot rot; and the TSM law from Python
equals the one inside the closed loop."""

import csv
import subprocess
import sys

import numpy as np
import pytest

import spacemanip
from spacemanip.control import Law, Tsm


def test_paper_example_writes_the_figure(repo, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "enorm.png"
    p = subprocess.run([sys.executable, str(repo / "examples/python/paper.py"),
                        "--t-end", "0.5", "--png", str(png)],
                       capture_output=True, text=True, check=True)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "||e||(" in p.stdout and "wrote" in p.stdout


def test_own_plant_converges(repo):
    p = subprocess.run([sys.executable, str(repo / "examples/python/own_plant.py"),
                        "--t-end", "2", "--dt", "2e-4"],
                       capture_output=True, text=True, check=True)
    lines = dict(line.split(" = ") for line in p.stdout.splitlines())
    e0 = float(lines["||e||( 0.0 s)"].split()[0])
    e2 = float(lines["||e||( 2.0 s)"].split()[0])
    # Finite-time convergence (12): from 6 cm to the round-off of the integration.
    assert e0 > 0.05 and e2 < 1e-9, p.stdout


def test_tsm_evaluate_is_the_laws_equations():
    law = Tsm(c_prime=3.0, eps=0.02)
    g = law.gains
    assert g["c"] == pytest.approx(3.0 / (1 - (g["b1"] + g["b2"]) / g["a"]))
    assert g["alpha2"] == pytest.approx(2 * 0.6 / 1.6)
    rng = np.random.default_rng(1)
    n = 3
    z, e, ed, ed0, pdd = (rng.normal(size=n) for _ in range(5))
    jh = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    vq = 0.7
    out = law.evaluate(z, e, ed, ed0, pdd, jh, v_norm_sq=vq, disturbance_gain=0.5)
    sig = lambda x, a: np.sign(x) * np.abs(x) ** a
    z_dot = g["omega0"] * sig(e, g["alpha1"]) + g["omega1"] * sig(ed, g["alpha2"])  # (12)
    s = ed - ed0 + z  # (12)
    W = g["w1"] * vq + g["w2"] * 0.5 * g["f_bound"] + np.linalg.norm(z_dot - pdd)  # (14)
    u = -(g["c"] / g["a"]) * (W + g["c0"]) * s / max(np.linalg.norm(s), g["eps"])  # (20)
    np.testing.assert_allclose(out["z_dot"], z_dot, rtol=1e-12)
    np.testing.assert_allclose(out["s"], s, rtol=1e-12)
    assert out["w_bound"] == pytest.approx(W, rel=1e-12)
    np.testing.assert_allclose(out["u"], u, rtol=1e-12)
    np.testing.assert_allclose(out["y"], jh.T @ u, rtol=1e-12)
    bh = rng.normal(size=(n, 5))
    v = law.evaluate(z, e, ed, ed0, pdd, jh, b_hat=bh)["inputs"]
    y = law.evaluate(z, e, ed, ed0, pdd, jh)["y"]
    np.testing.assert_allclose(bh @ v, y, rtol=1e-9)  # B̂ B̂⁺ y = y (9)
    with pytest.raises(ValueError, match="c_prime"):
        Tsm(c_prime=0.5)
    with pytest.raises(ValueError, match="unknown gain `omega`"):
        Tsm(omega=1.0)
    with pytest.raises(ValueError, match="`e_dot` has 2 entries"):
        law.evaluate(z, e, ed[:2], ed0, pdd, jh)


def test_every_law_evaluates_its_equations():
    """`control.Law` is any registered law by its kind: the TSM law equals `Tsm` bit for
    bit, the baselines are their equations by hand; bad kinds, keys and values are named."""
    rng = np.random.default_rng(2)
    n = 4
    z, e, ed, ed0, pdd, nle, bias = (rng.normal(size=n) for _ in range(7))
    jh = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    a = rng.normal(size=(n, n))
    mass = a @ a.T + n * np.eye(n)
    tsm = Law("tsm", c_prime=3.0, eps=0.02)
    assert tsm.kind == "tsm" and tsm.settings["c_prime"] == 3.0
    assert tsm.settings["law"] == "boundary-layer"
    ours = tsm.evaluate(z, e, ed, ed0, pdd, jh, v_norm_sq=0.3, disturbance_gain=0.5)
    want = Tsm(c_prime=3.0, eps=0.02).evaluate(z, e, ed, ed0, pdd, jh, v_norm_sq=0.3,
                                               disturbance_gain=0.5)
    for k in want:
        np.testing.assert_array_equal(ours[k], want[k], err_msg=k)
    kp, kd = 3.0, 4.0
    pd = Law("transpose-pd", kp=kp, kd=kd)
    assert pd.settings == {"kind": "transpose-pd", "kp": kp, "kd": kd}
    out = pd.evaluate(z, e, ed, ed0, pdd, jh)
    u = -kp * e - kd * ed
    np.testing.assert_allclose(out["u"], u, rtol=1e-12)
    np.testing.assert_allclose(out["y"], jh.T @ u, rtol=1e-12)
    np.testing.assert_array_equal(out["z_dot"], np.zeros(n))
    ct = Law("computed-torque", kp=kp, kd=kd)
    out = ct.evaluate(z, e, ed, ed0, pdd, jh, mass=mass, nle=nle, bias=bias)
    accel = np.linalg.solve(jh, pdd - kd * ed - kp * e - bias)
    np.testing.assert_allclose(out["y"], mass @ accel + nle, rtol=1e-10)
    with pytest.raises(ValueError, match="unknown kind `pid`"):
        Law("pid")
    with pytest.raises(ValueError, match="kp2"):
        Law("transpose-pd", kp2=1.0)
    with pytest.raises(ValueError, match="kd"):
        Law("transpose-pd", kd=-1.0)
    assert repr(pd) == "spacemanip.control.Law('transpose-pd', **{'kd': 4.0, 'kp': 3.0})"


def test_flight_study_runs_every_cell(repo, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "study"
    subprocess.run([sys.executable, str(repo / "examples/python/flight_study.py"),
                    "--runs", "2", "--t-end", "0.2", "--configs", "paper", "--out", str(out)],
                   capture_output=True, text=True, check=True)
    with open(out / "flight_study.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # Continuous, five rates, two delays, two noise levels, on/off thrusters.
    assert len(rows) == 11
    assert [r["cell"] for r in rows][:6] == ["continuous", "1000 Hz", "200 Hz", "100 Hz",
                                             "50 Hz", "10 Hz"]
    for r in rows:
        assert r["runs"] == "2"
        assert 0.0 <= float(r["diverged"]) <= 1.0
        assert float(r["diverged_lo"]) <= float(r["diverged"]) <= float(r["diverged_hi"])
    cont = rows[0]
    # Continuous: the loop holds its 0.3 mm start over 0.2 s; its propellant is its impulse.
    assert float(cont["diverged"]) == 0.0 and float(cont["propellant_kg_p50"]) > 0.0
    # The paper's gains run away at 10 Hz (the runaway cut-off stops them early).
    assert float(rows[5]["diverged"]) == 1.0
    assert (out / "flight_study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| paper | 100 Hz, on/off PWM |" in (out / "flight_study.md").read_text()
