"""`[flight]` from Python (issue 27): a run with a flight computer gives the CLI's flight
columns (measured state, demand, modulated thrust) bit for bit, and its propellant in
`summary` is ∫ F / (Isp g0) dt of the recorded thrust."""

import csv
import subprocess

import numpy as np
import pytest

import spacemanip

G0 = 9.80665  # standard gravity [m/s²]
ISP = 65.0  # [s]
MAX_FORCE = 0.5  # [N]
RECORD = 1e-4  # [s] (the least interval between rows)

FLIGHT = {
    "controller": {"kind": "transpose-pd", "kp": 25, "kd": 10},
    "integrator.t_end": 0.3,
    "output.record_interval": RECORD,
    "output.figures": False,
    "flight": {"rate": 50, "delay": 0.004, "isp": ISP,
               "sensors": {"base_position_sigma": 1e-4, "joint_rate_sigma": 1e-3},
               "thrusters": {"mode": "on-off", "max_force": MAX_FORCE,
                             "min_on_time": 0.002, "carry_remainder": True}},
}


@pytest.fixture(scope="module")
def flown(repo):
    return spacemanip.simulate(repo / "configs/paper.toml", set=FLIGHT)


def test_flight_columns_equal_the_cli(repo, cli, tmp_path, flown):
    args = [str(cli), "sim", str(repo / "configs/paper.toml"), "--out", str(tmp_path),
            "--quiet"]
    for k, v in FLIGHT.items():
        args += ["--set", f"{k}={spacemanip.toml_value(v)}"]
    subprocess.run(args, check=True)
    with open(tmp_path / "timeseries.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, table = rows[0], np.array(rows[1:], dtype=float)
    n = flown.names
    assert n["header"] == header
    column = {name: j for j, name in enumerate(header)}
    for key in ("xi_measured", "qd_measured", "demand", "modulated"):
        ours = getattr(flown, key)
        assert ours.dtype == np.float64 and ours.flags.c_contiguous, key
        assert ours.shape == (len(flown.t), len(n[key])), key
        theirs = table[:, [column[c] for c in n[key]]]
        # NaN (no sample yet) equals NaN; every other entry bit for bit.
        assert np.array_equal(ours, theirs, equal_nan=True), key
    assert flown.to_pandas().shape == table.shape


def test_propellant_is_the_integral_of_the_recorded_thrust(flown):
    f = flown.summary["flight"]
    modulated = flown.modulated
    assert set(np.unique(modulated)) <= {0.0, MAX_FORCE}
    # Left rectangles over the record (rows at least RECORD apart, at accepted steps): a
    # valve edge between two rows moves a thruster's integral by at most MAX_FORCE times
    # that interval.
    dt = np.diff(flown.t)
    changed = np.diff(modulated, axis=0) != 0
    integral = (modulated[:-1] * dt[:, None]).sum() / (ISP * G0)
    slack = (changed * dt[:, None]).sum() * MAX_FORCE / (ISP * G0)
    total = f["propellant_kg"]["total"]
    assert total > 0 and changed.sum() > 10
    assert abs(total - integral) <= slack, (total, integral, slack)
    # Here every valve edge is a row: the edges are integrator events, and with on-times
    # in whole 2 ms minimum on-times they lie ≥ 2 ms apart, more than the record's 1e-4 s.
    # The rectangles are then the exact integral.
    assert integral == pytest.approx(total, rel=1e-12), (integral, total)
    per = f["propellant_kg"]["per_thruster"]
    assert len(per) == modulated.shape[1]
    assert sum(per.values()) == pytest.approx(total, rel=1e-12)


def test_without_flight_the_flight_arrays_are_none(repo):
    run = spacemanip.simulate(repo / "configs/paper.toml", set={"integrator.t_end": 0.05})
    assert run.xi_measured is None and run.modulated is None
    assert "flight" not in run.summary
