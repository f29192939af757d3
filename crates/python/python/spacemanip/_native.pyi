"""Type stubs of the extension module ``spacemanip._native`` (built from crates/python/src).

Robot and PaperRobot are re-exported by ``spacemanip``; the rest is wrapped there.
"""

from typing import Any, Optional

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

class ScenarioError(ValueError):
    """Bad input, with the CLI's message (file, key, line, value, what was expected)."""

class NumericalError(RuntimeError):
    """A numerical failure of a run."""

    time: Optional[float]
    """Time of the fault [s]."""
    state: FloatArray
    """The state (q, q̇, z) at the fault (or the last recorded (q, q̇))."""
    kind: str
    """The CLI's ``error_kind`` (non_finite, j_hat_singular, unstable_step, …)."""
    run: Any
    """The ``spacemanip.Run`` up to the fault (``simulate`` only), else None."""

class RunData:
    summary_json: str
    name: str
    status: str
    def arrays(self) -> dict[str, FloatArray]: ...
    def names(self) -> dict[str, list[str]]: ...
    def write(self, dir: str, force: bool = False, report: bool = False) -> None: ...

def simulate(scenario: str, is_text: bool, set: list[str], run_index: int = 0) -> RunData: ...
def monte_carlo(scenario: str, is_text: bool, set: list[str], runs: int,
                threads: Optional[int], shard: str, redraw: str, out: str,
                force: bool) -> None: ...
def merge(dirs: list[str], out: str, force: bool = False) -> None: ...
def compare_runs(scenarios: list[str], set: list[str], out: str, force: bool) -> None: ...
def check_hypotheses(scenario: str, is_text: bool, set: list[str], run_index: int,
                     estimate_a: bool, out: str, force: bool) -> None: ...

class Robot:
    """Any robot read from a URDF file (Pinocchio's conventions, docs/model.md). Arrays
    in are 1-D float64 of the stated length (``ValueError`` otherwise); the state is not
    normalised (a free-flyer's quaternion q[3:7] is taken as given, as Pinocchio does)."""

    @staticmethod
    def from_urdf(path: str, root: str = "free-flyer") -> "Robot":
        """Reads ``path``; ``root`` is how the root link moves: "free-flyer" (q: position
        [m], quaternion (x, y, z, w); v: base-frame linear [m/s] and angular [rad/s]
        velocity), "planar" (x, y [m], θ [rad] about z) or "fixed". ``ScenarioError``
        names the URDF element and line of bad input."""
    nq: int
    nv: int
    root: str
    joint_names: list[str]
    joints: list[tuple[str, int, int]]
    """(name, index in q, index in v) of each moving joint."""
    frame_names: list[str]
    total_mass: float
    """[kg]"""
    def neutral(self) -> FloatArray:
        """The neutral configuration (nq)."""
    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """M(q) (nv × nv) by CRBA [kg, kg·m, kg·m²]."""
    def nle(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """C(q, v) v + g(q) (nv) (gravity zero: space)."""
    def rnea(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """τ = M a + C v + g (nv)."""
    def aba(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """v̇ = M⁻¹(τ − C v − g) (nv) by ABA (free-flyer: base-frame rates)."""
    def aba_derivatives(
        self, q: FloatArray, v: FloatArray, tau: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(∂v̇/∂q, ∂v̇/∂v, M⁻¹) (each nv × nv), ∂/∂q in the tangent space at q (q ⊕ δq),
        as Pinocchio's computeABADerivatives."""
    def rnea_derivatives(
        self, q: FloatArray, v: FloatArray, a: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(∂τ/∂q, ∂τ/∂v, M) (each nv × nv), as Pinocchio's computeRNEADerivatives."""
    def frame_position(self, q: FloatArray, frame: str) -> FloatArray:
        """World position of a frame (link or joint name) [m] (3)."""
    def frame_rotation(self, q: FloatArray, frame: str) -> FloatArray:
        """The frame's axes in world coordinates (3 × 3)."""
    def frame_jacobian(self, q: FloatArray, frame: str) -> FloatArray:
        """6 × nv Jacobian (linear; angular), LOCAL_WORLD_ALIGNED."""
    def com(self, q: FloatArray) -> FloatArray:
        """Centre of mass [m] (3)."""
    def momentum(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """(linear [kg·m/s]; angular about the world origin [kg·m²/s]) (6), world axes."""
    def integrate(self, q: FloatArray, v: FloatArray, dt: float) -> FloatArray:
        """q ⊕ v dt (nq)."""
    def difference(self, q0: FloatArray, q1: FloatArray) -> FloatArray:
        """q1 ⊖ q0 (nv)."""

class PaperRobot:
    """The paper's planar robot, Section 4: q = (x_c, y_c, θ, y1, y2, y3) [m, m, rad,
    rad, rad, rad]; 8 thrusters [N] and 3 joint motors [N·m]."""

    def __init__(self) -> None: ...
    def M(self, q: FloatArray) -> FloatArray:
        """Mass matrix M(q) (6 × 6) of (1)."""
    def c_qd(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """C(q, q̇) q̇ (6) of (1)."""
    def p(self, q: FloatArray) -> FloatArray:
        """Extended task vector p = f(q), eqs (21)–(22): (x_e, y_e, φ3, x_c, y_c, θ)."""
    def J(self, q: FloatArray) -> FloatArray:
        """Extended Jacobian ∂f/∂q (6 × 6), eq. (5)."""
    def jdot_qd(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """J̇ q̇ (6)."""
    def B(self, q: FloatArray) -> FloatArray:
        """Control matrix B(q) (6 × 11), eq. (25)."""
    def momentum(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """(p_x, p_y [kg·m/s], L about the world origin [kg·m²/s])."""
    def kinetic_energy(self, q: FloatArray, qd: FloatArray) -> float:
        """[J]"""

class Law:
    def __init__(self, kind: str, **settings: Any) -> None: ...
    kind: str
    settings: dict[str, Any]
    def evaluate(self, z: FloatArray, e: FloatArray, e_dot: FloatArray,
                 e_dot0: FloatArray, pdd_d: FloatArray, j_hat: FloatArray,
                 b_hat: Optional[FloatArray] = None, v_norm_sq: float = 0.0,
                 disturbance_gain: float = 0.0, mass: Optional[FloatArray] = None,
                 nle: Optional[FloatArray] = None,
                 bias: Optional[FloatArray] = None) -> dict[str, Any]: ...

class Tsm:
    def __init__(self, **gains: Any) -> None: ...
    gains: dict[str, Any]
