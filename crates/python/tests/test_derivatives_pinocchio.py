"""`Robot.aba_derivatives` and `Robot.rnea_derivatives` against Pinocchio 4.1's
`computeABADerivatives` and `computeRNEADerivatives` (`pip install pin`) to 1e-9 as
max|ours − theirs| / max(1, max|theirs|), on every robot of ../shared/reference/robots and
of crates/model/tests/data/robots, every root, seeded random states; gravity zero (the
Robot class has none; the Rust tests check gravity against finite differences).

The planar root is built in Pinocchio as three joints PX → PY → RZ appended before the
URDF tree (`appendModel`), the same mechanism as the composite joint the other tests use:
Pinocchio 4.1's derivatives of that composite joint differ from finite differences of its
own `rnea` by O(1)
(docs/model.md), the three-joint chain's equal them. Continuous joints are an angle here
and (cos, sin) in Pinocchio; the velocities are the same."""

import math
from pathlib import Path

import numpy as np
import pytest

import spacemanip

REPO = Path(__file__).resolve().parents[3]
SHARED = REPO.parent / "shared" / "reference" / "robots"
ROBOTS = sorted(SHARED.glob("*.urdf")) + sorted(
    (REPO / "crates" / "model" / "tests" / "data" / "robots").glob("*.urdf")
)
ROOTS = ["free-flyer", "planar", "fixed"]
TOL = 1e-9


@pytest.fixture(scope="module")
def pin():
    from conftest import in_ci

    try:
        import pinocchio
    except ImportError:
        if in_ci():
            pytest.fail("pinocchio (pip install pin) is missing; CI must install it")
        pytest.skip("pinocchio is not installed (pip install pin)")
    return pinocchio


def build(pin, path, root):
    if root == "free-flyer":
        return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    tree = pin.buildModelFromUrdf(str(path))
    if root == "fixed":
        return tree
    base = pin.Model()
    parent = 0
    for name, joint in [("px", pin.JointModelPX()), ("py", pin.JointModelPY()),
                        ("rz", pin.JointModelRZ())]:
        parent = base.addJoint(parent, joint, pin.SE3.Identity(), name)
    base.addFrame(pin.Frame("planar_base", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return pin.appendModel(base, tree, base.getFrameId("planar_base"), pin.SE3.Identity())


def to_pinocchio_q(pin, model, robot, q):
    """Our q (continuous joints as angles) in Pinocchio's layout ((cos, sin) for them)."""
    ours = {name: iq for name, iq, _ in robot.joints}
    out = np.zeros(model.nq)
    first = {"free-flyer": 7, "planar": 3, "fixed": 0}[robot.root]
    out[:first] = q[:first]
    for j in range(1, model.njoints):
        name = model.names[j]
        if name not in ours:
            continue
        iq, nq = model.joints[j].idx_q, model.joints[j].nq
        if nq == 2:
            out[iq:iq + 2] = [math.cos(q[ours[name]]), math.sin(q[ours[name]])]
        else:
            out[iq] = q[ours[name]]
    return out


def random_state(rng, robot):
    q = robot.neutral()
    first = {"free-flyer": 7, "planar": 3, "fixed": 0}[robot.root]
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    elif robot.root == "planar":
        q[:2] = rng.uniform(-1, 1, 2)
        q[2] = rng.uniform(-math.pi, math.pi)
    q[first:] = rng.uniform(-math.pi, math.pi, robot.nq - first)
    return q, rng.uniform(-1, 1, robot.nv), rng.uniform(-2, 2, robot.nv)


def close(ours, theirs, what):
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.shape == theirs.shape, (what, ours.shape, theirs.shape)
    scale = max(1.0, float(np.abs(theirs).max(initial=0.0)))
    err = float(np.abs(ours - theirs).max(initial=0.0)) / scale
    assert err <= TOL, f"{what}: max |ours − Pinocchio| / max(1, max |Pinocchio|) = {err:.3e}"
    return err


def test_every_reference_robot_is_here():
    assert len(list(SHARED.glob("*.urdf"))) >= 2, f"no reference robots in {SHARED}"


@pytest.mark.parametrize("root", ROOTS)
@pytest.mark.parametrize("urdf", ROBOTS, ids=lambda p: f"{p.parent.parent.name}-{p.stem}")
def test_derivatives_match_pinocchio(pin, urdf, root):
    robot = spacemanip.Robot.from_urdf(urdf, root=root)
    model = build(pin, urdf, root)
    data = model.createData()
    assert robot.nv == model.nv
    skip = {"free-flyer": 2, "planar": 4, "fixed": 1}[root]
    assert robot.joint_names == [model.names[i] for i in range(skip, model.njoints)]
    rng = np.random.default_rng(sum(map(ord, urdf.name + root)) + 26)
    model.gravity.setZero()
    worst = {}
    for k in range(6):
        q, v, tau = random_state(rng, robot)
        pq = to_pinocchio_q(pin, model, robot, q)
        assert np.allclose(pin.aba(model, data, pq, v, tau), robot.aba(q, v, tau), atol=1e-9)
        ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, pq, v, tau)
        ours = robot.aba_derivatives(q, v, tau)
        for name, a, b in [("ddq_dq", ours[0], ddq_dq), ("ddq_dv", ours[1], ddq_dv),
                           ("Minv", ours[2], minv)]:
            worst[name] = max(worst.get(name, 0.0), close(a, b, f"{name}, state {k}"))
        a = rng.uniform(-2, 2, robot.nv)
        dtau_dq, dtau_dv, M = pin.computeRNEADerivatives(model, data, pq, v, a)
        ours = robot.rnea_derivatives(q, v, a)
        for name, a, b in [("dtau_dq", ours[0], dtau_dq), ("dtau_dv", ours[1], dtau_dv),
                           ("M", ours[2], np.triu(M) + np.triu(M, 1).T)]:
            worst[name] = max(worst.get(name, 0.0), close(a, b, f"{name}, state {k}"))
    # `pytest -s` shows the figures docs/model.md quotes.
    print(f"\n{urdf.parent.parent.name}/{urdf.stem} {root}: "
          + ", ".join(f"{n} {e:.1e}" for n, e in worst.items()))


def test_derivative_inputs_are_checked(repo):
    robot = spacemanip.Robot.from_urdf(repo / "configs/robots/freeflyer_arm3.urdf")
    q, v, tau = robot.neutral(), np.zeros(robot.nv), np.zeros(robot.nv)
    with pytest.raises(ValueError, match="`tau` has 3 entries"):
        robot.aba_derivatives(q, v, tau[:3])
    with pytest.raises(ValueError, match="`q` has"):
        robot.rnea_derivatives(q[:-1], v, tau)
    with pytest.raises(ValueError, match="`a` has"):
        robot.rnea_derivatives(q, v, list(tau) + [0.0])
    dq, dv, minv = robot.aba_derivatives(list(q), list(v), list(tau))
    assert dq.shape == dv.shape == minv.shape == (robot.nv, robot.nv)
    assert minv.flags.c_contiguous
