#!/usr/bin/env python3
"""The paper's TSM law on a plant written in Python: a planar point mass (a double
integrator, m q̈ = v + d) tracking a circle, with a 10 % error in the law's Jacobian and
control matrix, integrated by RK4 in NumPy.

    python3 examples/python/own_plant.py [--t-end 3] [--dt 1e-4]

The law's memory is explicit: z of (12), integrated beside the plant's state with the
ż that `Tsm.evaluate` returns, and ė(0), fixed at the start so that s(0) = 0.
"""

import argparse

import numpy as np

from spacemanip.control import Tsm

MASS = 2.0  # [kg]
RADIUS, OMEGA = 0.1, 0.5  # the circle [m] and its angular rate [rad/s]
# The law's estimates: the true J and B are the identity.
J_HAT = np.array([[1.1, 0.05], [-0.05, 0.9]])
B_HAT = np.array([[0.95, 0.0], [0.05, 1.05]])


def desired(t):
    """p_d, ṗ_d, p̈_d of the circle [m, m/s, m/s²]."""
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    return (RADIUS * np.array([c, s]), RADIUS * OMEGA * np.array([-s, c]),
            -RADIUS * OMEGA**2 * np.array([c, s]))


def disturbance(t):
    """A bounded force on the mass [N] (‖d‖ ≤ 0.05 N ≤ F_bound)."""
    return 0.03 * np.array([np.sin(3 * t), np.cos(2 * t)])


def run(t_end=3.0, dt=1e-4):
    # Faster than the paper's ω0 = 2, ω1 = 6 (tuned for its small initial error): on s = 0,
    # ë = −ω0 sig(e)^α1 − ω1 sig(ė)^α2 (12) settles a 5 cm error in about a second.
    law = Tsm(omega0=40.0, omega1=8.0, eps=0.01)
    q, qd = np.array([0.15, -0.04]), np.zeros(2)
    p, pd, _ = desired(0.0)
    e_dot0 = qd - pd
    z = law.initial_state(2)

    def rates(t, q, qd, z):
        p, pd, pdd = desired(t)
        e, e_dot = q - p, qd - pd
        cmd = law.evaluate(z, e, e_dot, e_dot0, pdd, J_HAT, b_hat=B_HAT,
                           v_norm_sq=float(qd @ qd), disturbance_gain=1.0)
        qdd = (cmd["inputs"] + disturbance(t)) / MASS
        return qd, qdd, cmd["z_dot"], e

    ts, errs = [0.0], [float(np.linalg.norm(q - p))]
    t = 0.0
    for step in range(int(round(t_end / dt))):
        k1 = rates(t, q, qd, z)
        k2 = rates(t + dt / 2, q + dt / 2 * k1[0], qd + dt / 2 * k1[1], z + dt / 2 * k1[2])
        k3 = rates(t + dt / 2, q + dt / 2 * k2[0], qd + dt / 2 * k2[1], z + dt / 2 * k2[2])
        k4 = rates(t + dt, q + dt * k3[0], qd + dt * k3[1], z + dt * k3[2])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        z = z + dt / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        t = (step + 1) * dt
        ts.append(t)
        errs.append(float(np.linalg.norm(q - desired(t)[0])))
    return np.array(ts), np.array(errs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=3.0, help="[s]")
    ap.add_argument("--dt", type=float, default=1e-4, help="RK4 step [s]")
    args = ap.parse_args()
    t, e = run(args.t_end, args.dt)
    for when in (0.0, 0.5, 1.0, 2.0, 3.0):
        if when <= t[-1] + 1e-9:
            k = int(np.searchsorted(t, when - 1e-12))
            print(f"||e||({when:4.1f} s) = {e[k]:.4e} m")


if __name__ == "__main__":
    main()
