"""Control laws for plants written in Python.

:class:`Tsm` is the paper's terminal sliding-mode law, eqs (9), (12), (14), (15)/(20), for
any number ``n`` of task coordinates, with its memory explicit: the integrated state ``z``
(12) and ``ė(0)``, which the caller keeps and integrates (``ż`` is returned).

:class:`Law` is any registered law by the ``kind`` a scenario names it with (``"tsm"``,
``"transpose-pd"``, ``"computed-torque"``), with the same evaluation, and the model
``mass``, ``nle`` and ``bias`` that the model-based ones read.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from . import _native

__all__ = ["Law", "Tsm"]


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
        # The evaluation is every registered law's (`Law`), with the gains checked above.
        self._eval = _native.Law("tsm", **gains)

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
        return self._eval.evaluate(
            _vec(z), _vec(e), _vec(e_dot), _vec(e_dot0), _vec(pdd_d), _mat(j_hat),
            None if b_hat is None else _mat(b_hat), float(v_norm_sq),
            float(disturbance_gain))

    def __repr__(self) -> str:
        return f"spacemanip.control.Tsm(**{self.gains!r})"


class Law:
    """A registered law by its ``kind``, with its settings checked.

    ``kind``: a scenario's ``[controller].kind`` (``"tsm"``, ``"transpose-pd"``,
    ``"computed-torque"``); keyword settings: that section's other keys (for the TSM law
    those of :class:`Tsm`; for the baselines ``kp`` (25) and ``kd`` (10)). ``ValueError``
    names an unknown kind, an unknown key or a bad value.
    """

    def __init__(self, kind: str, **settings: Any) -> None:
        self._law = _native.Law(kind, **settings)

    @property
    def kind(self) -> str:
        """The law's kind."""
        return self._law.kind

    @property
    def settings(self) -> dict:
        """Its settings, ``kind`` among them, as a scenario's ``[controller]`` writes them."""
        return self._law.settings

    def initial_state(self, n: int) -> np.ndarray:
        """The integrated state z(0) = 0 for ``n`` task coordinates."""
        return np.zeros(n)

    def evaluate(self, z: Any, e: Any, e_dot: Any, e_dot0: Any, pdd_d: Any, j_hat: Any,
                 b_hat: Optional[Any] = None, v_norm_sq: float = 0.0,
                 disturbance_gain: float = 0.0, mass: Optional[Any] = None,
                 nle: Optional[Any] = None, bias: Optional[Any] = None) -> dict:
        """The law at one instant, as :meth:`Tsm.evaluate` (``e_dot0`` = ė(0), the rate the
        run started with), and for a model-based law its model: ``mass`` M̂ (n × n, the
        identity if absent), ``nle`` = Ĉ q̇ and ``bias`` = J̇ q̇ (n, zeros if absent).

        Returns a dict: ``s``, ``w_bound`` (zero for a law without them), ``u`` (the law's
        own control), ``y`` (the generalised force to realise), ``z_dot`` and, with
        ``b_hat``, ``inputs`` = B̂⁺ y (9).
        """
        return self._law.evaluate(
            _vec(z), _vec(e), _vec(e_dot), _vec(e_dot0), _vec(pdd_d), _mat(j_hat),
            None if b_hat is None else _mat(b_hat), float(v_norm_sq),
            float(disturbance_gain), None if mass is None else _mat(mass),
            None if nle is None else _vec(nle), None if bias is None else _vec(bias))

    def __repr__(self) -> str:
        s = dict(self.settings)
        kind = s.pop("kind")
        return f"spacemanip.control.Law({kind!r}, **{s!r})"
