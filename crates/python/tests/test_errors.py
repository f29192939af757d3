"""Bad input raises ScenarioError (a ValueError) with the CLI's own message; a numerical
failure raises NumericalError with its time, state and the run up to it."""

import subprocess

import numpy as np
import pytest

import spacemanip


def cli_error(cli, *args):
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: ")
    return p.stderr[len("error: "):].strip()


def test_bad_key_in_file_names_file_key_and_line(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[controller]\nkind = "tsm"\neps = -0.5\n')
    with pytest.raises(spacemanip.ScenarioError) as info:
        spacemanip.simulate(bad)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "bad.toml:4" in message and "controller.eps" in message, message
    assert message == cli_error(cli, "sim", bad, "--out", tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_bad_set_value_as_the_cli(repo, cli, tmp_path):
    path = repo / "configs/paper.toml"
    with pytest.raises(spacemanip.ScenarioError) as info:
        spacemanip.simulate(path, set={"controller.eps": float("nan")})
    assert "`controller.eps` = NaN" in str(info.value)
    assert str(info.value) == cli_error(cli, "sim", path, "--set", "controller.eps=nan",
                                        "--out", tmp_path / "o")


def test_unknown_key_and_syntax(repo):
    with pytest.raises(spacemanip.ScenarioError, match="controler"):
        spacemanip.simulate(repo / "configs/paper.toml", set={"controler.eps": 0.1})
    with pytest.raises(spacemanip.ScenarioError, match="<string>:2"):
        spacemanip.simulate('name = "x"\n[controller\n')
    with pytest.raises(spacemanip.ScenarioError, match="set"):
        spacemanip.simulate(repo / "configs/paper.toml", set={"controller.eps": object()})
    with pytest.raises(spacemanip.ScenarioError, match="nonexistent.toml"):
        spacemanip.simulate("nonexistent.toml")


def test_monte_carlo_and_robot_bad_input(repo, tmp_path):
    with pytest.raises(spacemanip.ScenarioError, match="runs"):
        spacemanip.monte_carlo(repo / "configs/paper.toml", runs=0, out=tmp_path / "mc")
    with pytest.raises(spacemanip.ScenarioError, match="root"):
        spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf", root="wobbly")
    # Issue 25: an almost-right name is refused too, not silently taken for a free-flyer.
    with pytest.raises(spacemanip.ScenarioError, match="floating"):
        spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf", root="floating")
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="r">\n<link name="a"/>\n<joint name="j" type="revolute">\n'
                   '<parent link="a"/><child link="nope"/></joint>\n</robot>\n')
    with pytest.raises(spacemanip.ScenarioError, match="bad.urdf"):
        spacemanip.Robot.from_urdf(bad)
    # Issue 25: the CLI's rules — a negative count, NaN, a quaternion that is not a unit one.
    with pytest.raises(spacemanip.ScenarioError, match="`runs` = -1"):
        spacemanip.monte_carlo(repo / "configs/paper.toml", runs=-1, out=tmp_path / "mc1")
    strict = spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf")
    q, v = strict.neutral(), np.zeros(strict.nv)
    with pytest.raises(ValueError, match=r"`v`\[2\] = NaN"):
        strict.aba(q, np.array([0, 0, np.nan, 0, 0, 0, 0, 0, 0.0]), v)
    with pytest.raises(ValueError, match="`q`.*quaternion"):
        strict.mass_matrix(np.concatenate([[0, 0, 0, 0, 0, 0, 2.0], np.zeros(3)]))
    with pytest.raises(ValueError, match="`tau`"):
        strict.aba(q, v, np.full(strict.nv, np.inf))
    robot = spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf")
    with pytest.raises(ValueError, match="`q` has 3 entries, expected"):
        robot.mass_matrix(np.zeros(3))
    with pytest.raises(ValueError, match="no_such_frame"):
        robot.frame_position(robot.neutral(), "no_such_frame")
    # A 2-D array where a vector is expected, and a vector where a matrix is: a ValueError
    # naming the argument and its shape, not numpy's TypeError.
    with pytest.raises(ValueError, match=r"`q` has shape \(1, 10\): expected a 1-D array"):
        robot.mass_matrix(robot.neutral().reshape(1, -1))
    with pytest.raises(ValueError, match=r"`tau` has shape \(9, 1\): expected a 1-D array"):
        robot.aba(robot.neutral(), np.zeros(robot.nv), np.zeros((robot.nv, 1)))
    with pytest.raises(ValueError, match=r"`qd` has shape \(2, 3\)"):
        spacemanip.PaperRobot().c_qd(np.zeros(6), [[0, 0, 0], [0, 0, 0]])
    tsm, n = spacemanip.control.Tsm(), 2
    vec, mat = np.zeros(n), np.eye(n)
    with pytest.raises(ValueError, match=r"`j_hat` has shape \(2\): expected a 2-D array"):
        tsm.evaluate(vec, vec + 0.1, vec, vec, vec, vec)
    with pytest.raises(ValueError, match=r"`e` has shape \(2, 2\)"):
        tsm.evaluate(vec, mat, vec, vec, vec, mat)
    # A list is still an array-like argument; a scalar (a string too) is refused by name.
    assert robot.mass_matrix(list(robot.neutral())).shape == (robot.nv, robot.nv)
    with pytest.raises(ValueError, match=r"`q` has shape \(\): expected a 1-D array"):
        robot.mass_matrix("q")


def test_numerical_failure_carries_time_state_and_run(repo):
    # An RK4 step far outside the stability region of the stiff closed loop, the guard
    # off: the state blows up within a few steps, and the runaway cut-off stops it.
    sets = {"integrator.t_end": 2, "integrator.method": "rk4", "integrator.dt": 1e-3,
            "integrator.on_unstable": "ignore"}
    with pytest.raises(spacemanip.NumericalError) as info:
        spacemanip.simulate(repo / "configs/paper.toml", set=sets)
    e = info.value
    assert e.time is not None and 0 < e.time < 0.1
    assert isinstance(e.state, np.ndarray) and e.state.size == 18  # (q, q̇, z)
    assert e.kind == "runaway"
    assert f"at t = {e.time} s" in str(e)
    # Issue 25: the likely cause, read from the guard's own estimate, not from the state.
    assert "likely cause: the step dt = 1e-3 s lies outside the stability region" in str(e)
    assert e.run.summary["diagnosis"]["cause"] == "step_outside_stability_region"
    # A loop that runs away diverged.
    assert e.run.status == "diverged"
    assert e.run.t[-1] <= e.time
    assert e.run.summary["error_kind"] == e.kind
    assert e.run.summary["error_time"] == e.time
    # With the guard on, the step is refused at t = 0, before any state is recorded.
    with pytest.raises(spacemanip.NumericalError, match="stability region") as info:
        spacemanip.simulate(repo / "configs/paper.toml",
                            set={**sets, "integrator.on_unstable": "error"})
    assert info.value.kind == "unstable_step" and info.value.time == 0
