#!/usr/bin/env python3
"""Writes Pinocchio reference results for our own test robots (tests/data/robots/*.urdf).

    pip install pin==4.1.0
    python3 crates/model/tests/data/gen_pinocchio.py

For every robot and every root (free-flyer, planar, fixed) it draws seeded random states
in OUR conventions (a continuous joint is one angle; Pinocchio's is (cos, sin), converted
here), evaluates Pinocchio and writes `robots/<robot>_<root>_pinocchio.json` with the keys
of the shared reference files (q, v, tau, M, nle, ddq, com, h, frame_position, frame_J)
plus:
  frame_jdot_v   classical acceleration of the frame origin and angular acceleration at
                 zero joint acceleration (J̇ v), LOCAL_WORLD_ALIGNED, rows (linear; angular)
  frames         {name: {position, J, jdot_v}} for every end-effector frame of the robot
  integrate      q ⊕ v·dt (pinocchio.integrate) with dt = DT, in our convention
  difference     pinocchio.difference(q, q_next) for the next state's q
  kinetic_energy 0.5 vᵀ M v as Pinocchio computes it (computeKineticEnergy)
Gravity is zero. The Rust tests read these files and need no Python.
"""

import json
import math
import os
import sys

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
ROBOTS = os.path.join(HERE, "robots")
DT = 0.3
N_STATES = 12

# robot file -> (main frame, end-effector frames)
CASES = {
    "tree_mixed.urdf": ("left_ee", ["left_ee", "right_ee", "probe", "flap", "tool", "hub"]),
    "arm7_spacecraft.urdf": ("tool0", ["tool0", "camera", "link4", "arm_joint6"]),
    "two_arm_hub.urdf": ("left_ee", ["left_ee", "right_ee", "right_finger_link"]),
}
ROOTS = ["free-flyer", "planar", "fixed"]


def build(path, root):
    if root == "free-flyer":
        return pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    if root == "planar":
        c = pin.JointModelComposite()
        c.addJoint(pin.JointModelPX())
        c.addJoint(pin.JointModelPY())
        c.addJoint(pin.JointModelRZ())
        return pin.buildModelFromUrdf(path, c)
    return pin.buildModelFromUrdf(path)


def tree_joints(model, root):
    """Pinocchio's joints of the tree (the root joint left out)."""
    first = 1 if root == "fixed" else 2
    return [model.joints[i] for i in range(first, model.njoints)]


def is_continuous(j):
    return j.nq == 2 and j.nv == 1


def to_pin_q(model, root, q):
    nqr = {"free-flyer": 7, "planar": 3, "fixed": 0}[root]
    out = list(q[:nqr])
    k = nqr
    for j in tree_joints(model, root):
        if is_continuous(j):
            out += [math.cos(q[k]), math.sin(q[k])]
        else:
            out.append(q[k])
        k += 1
    return np.array(out)


def from_pin_q(model, root, qp, near):
    """Back to our convention; a continuous angle is taken nearest to `near`."""
    nqr = {"free-flyer": 7, "planar": 3, "fixed": 0}[root]
    out = list(qp[:nqr])
    k = nqr
    for j in tree_joints(model, root):
        if is_continuous(j):
            a = math.atan2(qp[k + 1], qp[k])
            ref = near[len(out)]
            a += 2 * math.pi * round((ref - a) / (2 * math.pi))
            out.append(a)
            k += 2
        else:
            out.append(qp[k])
            k += 1
    return out


def random_q(rng, model, root):
    q = []
    if root == "free-flyer":
        q += list(rng.uniform(-1, 1, 3))
        quat = rng.normal(size=4)
        q += list(quat / np.linalg.norm(quat))
    elif root == "planar":
        q += list(rng.uniform(-1, 1, 2)) + [rng.uniform(-math.pi, math.pi)]
    for j in tree_joints(model, root):
        prismatic = j.shortname().startswith("JointModelP")
        q.append(rng.uniform(-0.3, 0.3) if prismatic else rng.uniform(-math.pi, math.pi))
    return q


def frame_data(model, data, qp, v, fid):
    pin.forwardKinematics(model, data, qp, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    pos = data.oMf[fid].translation.copy()
    J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
    pin.forwardKinematics(model, data, qp, v, np.zeros(model.nv))
    acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    return pos.tolist(), J.tolist(), acc.vector.tolist()


def frame_id(model, name):
    for kind in (pin.BODY, pin.JOINT, pin.FIXED_JOINT):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    raise KeyError(name)


def main():
    for urdf, (main_frame, frames) in CASES.items():
        path = os.path.join(ROBOTS, urdf)
        for root in ROOTS:
            model = build(path, root)
            model.gravity.setZero()
            data = model.createData()
            seed = sum(map(ord, urdf + root))
            rng = np.random.default_rng(seed)
            qs = [random_q(rng, model, root) for _ in range(N_STATES + 1)]
            states = []
            for s in range(N_STATES):
                q = qs[s]
                qp = to_pin_q(model, root, q)
                v = rng.uniform(-1, 1, model.nv)
                tau = rng.uniform(-2, 2, model.nv)
                M = pin.crba(model, data, qp)
                M = np.triu(M) + np.triu(M, 1).T
                nle = pin.nonLinearEffects(model, data, qp, v)
                ddq = pin.aba(model, data, qp, v, tau)
                com = pin.centerOfMass(model, data, qp)
                pin.forwardKinematics(model, data, qp, v)
                h = pin.Force.Zero()
                for i in range(1, model.njoints):
                    h += data.oMi[i].act(model.inertias[i] * data.v[i])
                ke = pin.computeKineticEnergy(model, data, qp, v)
                st = {
                    "q": q,
                    "v": v.tolist(),
                    "tau": tau.tolist(),
                    "M": M.tolist(),
                    "nle": nle.tolist(),
                    "ddq": ddq.tolist(),
                    "com": com.tolist(),
                    "h": h.linear.tolist() + h.angular.tolist(),
                    "kinetic_energy": ke,
                }
                fid = frame_id(model, main_frame)
                st["frame_position"], st["frame_J"], st["frame_jdot_v"] = frame_data(
                    model, data, qp, v, fid)
                st["frames"] = {}
                for name in frames:
                    pos, J, acc = frame_data(model, data, qp, v, frame_id(model, name))
                    st["frames"][name] = {"position": pos, "J": J, "jdot_v": acc}
                qi = pin.integrate(model, qp, v * DT)
                nqr, nvr = {"free-flyer": (7, 6), "planar": (3, 3), "fixed": (0, 0)}[root]
                near = q[:nqr] + [a + b * DT for a, b in zip(q[nqr:], v[nvr:])]
                st["integrate"] = from_pin_q(model, root, qi, near)
                qn = to_pin_q(model, root, qs[s + 1])
                st["difference"] = pin.difference(model, qp, qn).tolist()
                st["q_next"] = qs[s + 1]
                states.append(st)
            doc = {
                "urdf": urdf,
                "root": root,
                "frame": main_frame,
                "nq": model.nq - sum(1 for j in tree_joints(model, root) if is_continuous(j)),
                "nv": model.nv,
                "mass": float(sum(model.inertias[i].mass for i in range(model.njoints))),
                "generated_by": "pinocchio " + pin.__version__ + " (tests/data/gen_pinocchio.py)",
                "dt": DT,
                "joint_order": [model.names[i] for i in range(1, model.njoints)],
                "states": states,
            }
            name = urdf[:-5] + "_" + root.replace("-", "") + "_pinocchio.json"
            with open(os.path.join(ROBOTS, name), "w") as f:
                json.dump(doc, f, indent=1)
            print("wrote", name, file=sys.stderr)


if __name__ == "__main__":
    main()
