"""`spacemanip.Robot` against Pinocchio's own Python bindings (`pip install pin`) on the
repository's robots (configs/robots/*.urdf), every root, seeded random states: M, nle, ABA,
RNEA, every frame's position, rotation and Jacobian (LOCAL_WORLD_ALIGNED), centre of mass,
momentum and integrate, with Pinocchio's conventions (docs/model.md); gravity zero."""

import math
from pathlib import Path

import numpy as np
import pytest

import spacemanip


@pytest.fixture(scope="module")
def pinocchio():
    from conftest import in_ci

    try:
        import pinocchio
    except ImportError:
        if in_ci():
            pytest.fail("pinocchio (pip install pin) is missing; CI must install it")
        pytest.skip("pinocchio is not installed (pip install pin)")
    return pinocchio


ROBOTS = sorted((Path(__file__).resolve().parents[3] / "configs" / "robots").glob("*.urdf"))
ROOTS = ["free-flyer", "planar", "fixed"]


def build(pin, path, root):
    if root == "free-flyer":
        return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    if root == "planar":
        c = pin.JointModelComposite()
        c.addJoint(pin.JointModelPX())
        c.addJoint(pin.JointModelPY())
        c.addJoint(pin.JointModelRZ())
        return pin.buildModelFromUrdf(str(path), c)
    return pin.buildModelFromUrdf(str(path))


def frame_id(pin, model, name):
    for kind in (pin.BODY, pin.JOINT, pin.FIXED_JOINT):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    return None


def random_state(rng, robot):
    q = robot.neutral()
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        first = 7
    elif robot.root == "planar":
        q[:2] = rng.uniform(-1, 1, 2)
        q[2] = rng.uniform(-math.pi, math.pi)
        first = 3
    else:
        first = 0
    q[first:] = rng.uniform(-math.pi, math.pi, robot.nq - first)
    return q, rng.uniform(-1, 1, robot.nv), rng.uniform(-2, 2, robot.nv)


def close(ours, theirs, what, tol=1e-11):
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    scale = max(1.0, float(np.abs(theirs).max(initial=0.0)))
    err = float(np.abs(ours - theirs).max(initial=0.0))
    assert ours.shape == theirs.shape, (what, ours.shape, theirs.shape)
    assert err <= tol * scale, f"{what}: max |ours − Pinocchio| = {err:.3e}"


@pytest.mark.parametrize("root", ROOTS)
@pytest.mark.parametrize("urdf", ROBOTS, ids=lambda p: p.stem)
def test_robot_matches_pinocchio(pinocchio, urdf, root):
    pin = pinocchio
    robot = spacemanip.Robot.from_urdf(urdf, root=root)
    model = build(pin, urdf, root)
    model.gravity.setZero()
    data = model.createData()
    assert (robot.nq, robot.nv) == (model.nq, model.nv), "continuous joints are not used here"
    first = 2 if root != "fixed" else 1
    assert robot.joint_names == [model.names[i] for i in range(first, model.njoints)]
    rng = np.random.default_rng(sum(map(ord, urdf.name + root)))
    frames = [(n, frame_id(pin, model, n)) for n in robot.frame_names]
    frames = [(n, f) for n, f in frames if f is not None]
    assert len(frames) >= len(robot.joint_names)
    for _ in range(4):
        q, v, tau = random_state(rng, robot)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        close(robot.mass_matrix(q), M, "M")
        close(robot.nle(q, v), pin.nonLinearEffects(model, data, q, v), "nle")
        close(robot.aba(q, v, tau), pin.aba(model, data, q, v, tau), "aba", 1e-9)
        close(robot.rnea(q, v, tau), pin.rnea(model, data, q, v, tau), "rnea")
        close(robot.com(q), pin.centerOfMass(model, data, q), "com")
        pin.forwardKinematics(model, data, q, v)
        h = pin.Force.Zero()
        for i in range(1, model.njoints):
            h += data.oMi[i].act(model.inertias[i] * data.v[i])
        close(robot.momentum(q, v), np.concatenate([h.linear, h.angular]), "momentum")
        close(robot.integrate(q, v, 0.3), pin.integrate(model, q, v * 0.3), "integrate")
        pin.framesForwardKinematics(model, data, q)
        for name, fid in frames:
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            close(robot.frame_position(q, name), data.oMf[fid].translation, f"{name} position")
            close(robot.frame_rotation(q, name), data.oMf[fid].rotation, f"{name} rotation")
            close(robot.frame_jacobian(q, name), J, f"{name} J")


def test_arrays_in_any_layout(repo):
    robot = spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf")
    rng = np.random.default_rng(3)
    q, v, tau = random_state(rng, robot)
    a = robot.aba(q, v, tau)
    # A strided view and a list give the same result as contiguous arrays.
    wide = np.zeros((robot.nv, 2))
    wide[:, 0] = tau
    assert np.array_equal(robot.aba(q, v, wide[:, 0]), a)
    assert np.array_equal(robot.aba(list(q), list(v), list(tau)), a)
    M = robot.mass_matrix(q)
    assert M.flags.c_contiguous and M.shape == (robot.nv, robot.nv)
    assert np.allclose(M @ a + robot.nle(q, v), tau, atol=1e-10)


def test_paper_robot_against_its_urdf(repo):
    """The closed-form planar model against the URDF one of the same robot (planar root):
    the same M and C q̇ (docs/model.md: paper_planar.urdf)."""
    paper = spacemanip.PaperRobot()
    urdf = spacemanip.Robot.from_urdf(repo / "configs/robots/paper_planar.urdf", root="planar")
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-1, 1, 6)
        qd = rng.uniform(-1, 1, 6)
        close(paper.M(q), urdf.mass_matrix(q), "M", 1e-10)
        close(paper.c_qd(q, qd), urdf.nle(q, qd), "C q̇", 1e-10)
        J = paper.J(q)
        p = paper.p(q)
        assert J.shape == (6, 6) and p.shape == (6,)
        # J is ∂f/∂q: a central difference of p.
        h = 1e-6
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            close(J[:, k], (paper.p(q + dq) - paper.p(q - dq)) / (2 * h), "J", 1e-7)
        B = paper.B(q)
        assert B.shape == (6, 11)
        assert np.array_equal(B[3:, 8:], np.eye(3))
