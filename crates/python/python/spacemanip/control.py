"""Control laws for plants written in Python.

:class:`Tsm` is the paper's terminal sliding-mode law, eqs (9), (12), (14), (15)/(20), for
any number ``n`` of task coordinates, with its memory explicit: the integrated state ``z``
(12) and ``ė(0)``, which the caller keeps and integrates (``ż`` is returned).
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from . import _native

__all__ = ["Tsm"]


def _vec(x: Any) -> np.ndarray:
    # Not reshaped: an array of another dimension is refused by name, not flattened.
    return np.ascontiguousarray(x, dtype=np.float64)


def _mat(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class Tsm:
    """The TSM controller with validated gains.

    Keyword gains (a scenario's ``[controller]`` keys; the others keep the paper's
    Section 4 values): ``law`` ("boundary-layer" (20), the default, or "sign" (15)),
    ``omega0`` (2), ``omega1`` (6), ``alpha1`` (3/5; α2 = 2α1/(1+α1)), ``eps`` (0.01, the
    boundary layer of (20)), ``c_prime`` (2.4 > 1), ``c0`` (0.77), ``a`` (0.1, lower bound
    of (7)), ``b1`` (0.03), ``b2`` (0.06, bounds of (8)), ``w1`` (1), ``w2`` (0.02, weights
    of (14)), ``f_bound`` (1 N, the force bound of (2)). ``ValueError`` names a gain that
    violates Theorem 1's conditions.
    """

    def __init__(self, **gains: Any) -> None:
        self._law = _native.Tsm(**gains)

    @property
    def gains(self) -> dict:
        """The gains, with the derived ``c`` = c'/(1 − (b1+b2)/a) and ``alpha2``."""
        return self._law.gains

    def initial_state(self, n: int) -> np.ndarray:
        """The integrated state z(0) = 0 (12) for ``n`` task coordinates."""
        return np.zeros(n)

    def evaluate(self, z: Any, e: Any, e_dot: Any, e_dot0: Any, pdd_d: Any, j_hat: Any,
                 b_hat: Optional[Any] = None, v_norm_sq: float = 0.0,
                 disturbance_gain: float = 0.0) -> dict:
        """The law at one instant.

        ``z`` (n): the integrated state of (12); ``e`` = f(q) − p_d(t) (n), ``e_dot`` =
        J(q) q̇ − ṗ_d(t), ``e_dot0`` = ė(0) (so that s(0) = 0), ``pdd_d`` = p̈_d(t);
        ``j_hat`` (n × n): the estimated Jacobian Ĵ; ``b_hat`` (n × m, optional): the
        estimated control matrix B̂ for the allocation (9); ``v_norm_sq`` = ‖q̇‖² and
        ``disturbance_gain`` = ‖J_dᵀ‖₂ for the bound (14) (α = ‖J_dᵀ‖₂ F_bound).

        Returns a dict: ``s`` (12), ``w_bound`` W (14), ``u`` = κ s (15)/(20), ``y`` =
        Ĵᵀ u (the generalised force to realise), ``z_dot`` (integrate z with it) and, with
        ``b_hat``, ``inputs`` = B̂⁺ y (9). ``NumericalError`` on non-finite inputs or a
        rank-deficient B̂.
        """
        return self._law.evaluate(
            _vec(z), _vec(e), _vec(e_dot), _vec(e_dot0), _vec(pdd_d), _mat(j_hat),
            None if b_hat is None else _mat(b_hat), float(v_norm_sq),
            float(disturbance_gain))

    def __repr__(self) -> str:
        return f"spacemanip.control.Tsm(**{self.gains!r})"
