"""spacemanip: simulate and control free-flying space manipulators from Python.

The paper "Robust Trajectory Tracking Control of Space Manipulators in Extended Task
Space" (a TSM controller with an estimated extended transposed Jacobian, a planar 3-link
arm on an 8-thruster spacecraft), and any URDF robot with thrusters and motors, through
the same runner library as the ``spacemanip`` command line: the results are the CLI's.

- :func:`simulate` runs a scenario (``spacemanip sim``) and returns a :class:`Run`;
- :func:`monte_carlo` (``spacemanip mc``), :func:`merge`, :func:`compare`, :func:`check`;
- :class:`Robot` (any URDF robot: M, nle, ABA, frames, centre of mass, momentum) and
  :class:`PaperRobot` (the paper's M, C q̇, p, J, B);
- :class:`spacemanip.control.Tsm`, the paper's law with explicit state, for a plant
  written in Python.

Units are SI throughout: m, rad, s, kg, N, N·m. While Rust works the GIL is released, and
Ctrl-C stops a run (the tests bound it at 0.5 s) with ``KeyboardInterrupt``. Bad input raises
:class:`ScenarioError` (a ``ValueError``) with the CLI's message (file, key, line, value,
what was expected); a numerical failure raises :class:`NumericalError`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import NumericalError, PaperRobot, Robot, ScenarioError
from . import control

__all__ = [
    "simulate",
    "monte_carlo",
    "merge",
    "compare",
    "check",
    "Run",
    "MonteCarlo",
    "Robot",
    "PaperRobot",
    "ScenarioError",
    "NumericalError",
    "control",
    "toml_value",
]

Scenario = Union[str, "os.PathLike[str]"]


def toml_value(value: Any) -> str:
    """``value`` (bool, int, float, str, list/tuple of these, dict) as TOML text, as the
    CLI's ``--set KEY=VALUE`` reads it. ``ScenarioError`` for anything else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(value, (str, os.PathLike)):
        # A JSON string is a TOML basic string (the same escapes).
        return json.dumps(os.fspath(value), ensure_ascii=False)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise ScenarioError(
        f"`set` value {value!r} of type {type(value).__name__} is invalid: expected a bool, "
        "number, string, or a list or dict of these"
    )


def _overrides(set: Optional[Mapping[str, Any]]) -> list[str]:
    if set is None:
        return []
    if not isinstance(set, Mapping):
        raise ScenarioError(
            f"`set` = {set!r} is invalid: expected a dict of dotted keys, "
            "e.g. {'controller.eps': 0.02}"
        )
    return [f"{k}={toml_value(v)}" for k, v in set.items()]


def _scenario(scenario: Scenario) -> tuple[str, bool]:
    """(path or text, is_text): a str containing a newline or ``=`` that is not an
    existing file is TOML text; anything else is a path."""
    if isinstance(scenario, os.PathLike):
        return os.fspath(scenario), False
    if not isinstance(scenario, str):
        raise ScenarioError(
            f"`scenario` = {scenario!r} is invalid: expected a path or TOML text"
        )
    if ("\n" in scenario or "=" in scenario) and not os.path.isfile(scenario):
        return scenario, True
    return scenario, False


class Run:
    """One run of a scenario, as ``spacemanip sim`` computes it.

    Arrays (C-contiguous float64, one row per recorded time, every
    ``output.record_interval`` seconds):

    - ``t`` (n_t,): time [s];
    - ``q`` (n_t, nq): configuration (paper: x_c, y_c [m], θ, y1, y2, y3 [rad]; a URDF
      robot: Pinocchio's layout);
    - ``qd`` (n_t, nv): generalised velocity;
    - ``e`` (n_t, nv): task error e = f(q) − p_d(t), eq. (10); ``e_norm`` (n_t,): ‖e‖;
    - ``s_norm`` (n_t,): ‖s‖ of the sliding vector (12); ``w`` (n_t,): the bound W (14);
    - ``v`` (n_t, m): applied inputs (thrusters [N], then joint torques [N·m]);
      ``v_cmd`` (n_t, m): commanded inputs (9);
    - ``F`` (n_t, 2 or 3): the disturbance force on the end-effector, world frame [N].

    With a ``[flight]`` computer (else ``None``), at each row the last sample or
    application at or before it (timeseries.csv's ``xim…``, ``vm…``, ``dem_…``, ``mod_…``):

    - ``xi_measured`` (n_t, nv): the measured tangent coordinates ξ (base position and
      attitude, joint angles as the encoders read them); ``qd_measured`` (n_t, nv): the
      measured generalised velocity (NaN before the first sample);
    - ``demand`` (n_t, m): the held command after the actuators' post-processing
      (thrusters clipped and doubled) [N, N·m];
    - ``modulated`` (n_t, thrusters): each thruster's modulated force [N] (on/off: full
      thrust while its valve is commanded open, else 0).

    ``summary`` is the dict of the CLI's ``summary.json``; ``names`` the column names of
    ``timeseries.csv``; ``to_pandas()`` the time series as a DataFrame; ``write(dir)``
    writes the CLI's outputs.
    """

    def __init__(self, data: Any) -> None:
        self._data = data
        arrays = data.arrays()
        for a in arrays.values():
            a.flags.writeable = False
        self._arrays = arrays
        self._summary: Optional[dict] = None

    t = property(lambda self: self._arrays["t"], doc="Time [s] (n_t,).")
    q = property(lambda self: self._arrays["q"], doc="Configuration (n_t, nq).")
    qd = property(lambda self: self._arrays["qd"], doc="Generalised velocity (n_t, nv).")
    e = property(lambda self: self._arrays["e"], doc="Task error e (10) (n_t, nv).")
    e_norm = property(lambda self: self._arrays["e_norm"], doc="‖e‖ (n_t,).")
    s_norm = property(lambda self: self._arrays["s_norm"], doc="‖s‖ (12) (n_t,).")
    w = property(lambda self: self._arrays["w"], doc="The bound W (14) (n_t,).")
    v = property(lambda self: self._arrays["v"], doc="Applied inputs [N, N·m] (n_t, m).")
    v_cmd = property(lambda self: self._arrays["v_cmd"], doc="Commanded inputs (9) (n_t, m).")
    F = property(lambda self: self._arrays["F"], doc="Disturbance force, world [N] (n_t, 2|3).")
    xi_measured = property(lambda self: self._arrays.get("xi_measured"),
                           doc="Measured tangent coordinates (n_t, nv), or None.")
    qd_measured = property(lambda self: self._arrays.get("qd_measured"),
                           doc="Measured generalised velocity (n_t, nv), or None.")
    demand = property(lambda self: self._arrays.get("demand"),
                      doc="Held command after clip-and-double [N, N·m] (n_t, m), or None.")
    modulated = property(lambda self: self._arrays.get("modulated"),
                         doc="Modulated thruster force [N] (n_t, thrusters), or None.")

    @property
    def summary(self) -> dict:
        """``summary.json`` as a dict (a fresh copy each time)."""
        return json.loads(self._data.summary_json)

    @property
    def names(self) -> dict:
        """Column names: keys q, qd, e, v, v_cmd, F, inputs and header (timeseries.csv's);
        with a flight computer also xi_measured, qd_measured, demand and modulated."""
        return self._data.names()

    @property
    def name(self) -> str:
        """The scenario's name."""
        return self._data.name

    @property
    def status(self) -> str:
        """``"ok"``, ``"diverged"``, ``"failed"`` (see NumericalError.run) or ``"interrupted"``."""
        return self._data.status

    def to_pandas(self) -> Any:
        """The time series as a pandas DataFrame with timeseries.csv's columns (needs
        pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_pandas() needs pandas: pip install pandas") from e
        n = self.names
        cols: dict[str, np.ndarray] = {"t": self.t}
        for key, arr in (("q", self.q), ("qd", self.qd), ("e", self.e)):
            for j, name in enumerate(n[key]):
                cols[name] = arr[:, j]
        cols["e_norm"] = self.e_norm
        cols["s_norm"] = self.s_norm
        cols["W"] = self.w
        for key, arr in (("v", self.v), ("v_cmd", self.v_cmd), ("F", self.F)):
            for j, name in enumerate(n[key]):
                cols[name] = arr[:, j]
        for key in ("xi_measured", "qd_measured", "demand", "modulated"):
            arr = self._arrays.get(key)
            if arr is not None:
                for j, name in enumerate(n[key]):
                    cols[name] = arr[:, j]
        frame = pd.DataFrame(cols)
        header = n["header"]
        if len(header) == len(frame.columns):
            frame.columns = header
        return frame

    def write(self, dir: Union[str, "os.PathLike[str]"], force: bool = False,
              report: bool = False) -> Path:
        """Writes what ``spacemanip sim`` writes to ``dir``: timeseries.csv, summary.json,
        the figures (if the scenario's ``output.figures``) and with ``report`` report.html.
        A non-empty ``dir`` needs ``force``. Returns ``dir``."""
        self._data.write(os.fspath(dir), force, report)
        return Path(dir)

    def __repr__(self) -> str:
        return f"<spacemanip.Run {self.name!r}: {self.status}, {len(self.t)} rows>"


def simulate(scenario: Scenario, set: Optional[Mapping[str, Any]] = None, *,
             run: int = 0) -> Run:
    """Runs a scenario as ``spacemanip sim SCENARIO --set KEY=VALUE … --run RUN``.

    ``scenario`` is a path to a TOML scenario or TOML text (relative files then resolve
    against the working directory); ``set`` maps dotted keys to Python values, converted
    to TOML (``{"integrator.t_end": 1, "integrator.method": "rk4"}``); ``run`` selects the
    Monte Carlo run whose draws (force, model error, initial perturbation) to use.

    Raises ``ScenarioError`` on bad input, ``NumericalError`` (with ``.time``, ``.state``,
    ``.kind`` and ``.run``, the :class:`Run` up to the fault) on a numerical failure, and
    ``KeyboardInterrupt`` on Ctrl-C.
    """
    text, is_text = _scenario(scenario)
    try:
        data = _native.simulate(text, is_text, _overrides(set), run)
    except NumericalError as e:
        if getattr(e, "run", None) is not None:
            e.run = Run(e.run)
        raise
    return Run(data)


def _read_csv(path: Path) -> dict[str, Any]:
    """A CSV file as columns: float64 arrays where every entry is a number or empty
    (NaN), lists of str otherwise."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    out: dict[str, Any] = {}
    for j, name in enumerate(header):
        col = [r[j] if j < len(r) else "" for r in body]
        try:
            out[name] = np.array([float(x) if x != "" else math.nan for x in col],
                                 dtype=np.float64)
        except ValueError:
            out[name] = col
    return out


class MonteCarlo:
    """A Monte Carlo sweep's results, as ``spacemanip mc`` writes them to ``dir``:
    ``runs`` (runs.csv as columns), ``summary`` (summary.json), ``enorm_grid``
    (enorm_grid.csv as columns), ``to_pandas()`` (runs.csv as a DataFrame)."""

    def __init__(self, dir: Path) -> None:
        self.dir = Path(dir)
        self.runs = _read_csv(self.dir / "runs.csv")
        self.summary = json.loads((self.dir / "summary.json").read_text())
        grid = self.dir / "enorm_grid.csv"
        self.enorm_grid = _read_csv(grid) if grid.exists() else {}

    def to_pandas(self) -> Any:
        """runs.csv as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        return pd.read_csv(self.dir / "runs.csv")

    def __repr__(self) -> str:
        n = len(next(iter(self.runs.values()), []))
        return f"<spacemanip.MonteCarlo {n} runs in {str(self.dir)!r}>"


def _out_dir(out: Optional[Union[str, "os.PathLike[str]"]], prefix: str) -> Path:
    if out is not None:
        return Path(out)
    return Path(tempfile.mkdtemp(prefix=f"spacemanip-{prefix}-"))


def monte_carlo(scenario: Scenario, runs: int, *, threads: Optional[int] = None,
                set: Optional[Mapping[str, Any]] = None, shard: str = "0/1",
                redraw: str = "all", out: Optional[Union[str, "os.PathLike[str]"]] = None,
                force: bool = False) -> MonteCarlo:
    """``spacemanip mc SCENARIO --runs RUNS``: ``runs`` seeded realisations in parallel on
    ``threads`` threads (default one per core; the results do not depend on it).
    ``shard="i/K"`` runs only the indices r with r mod K = i (join with :func:`merge`);
    ``redraw`` a subset of force,uncertainty,initial (or all, none). Outputs go to ``out``
    (default: a new temporary directory). Ctrl-C raises ``KeyboardInterrupt``."""
    text, is_text = _scenario(scenario)
    d = _out_dir(out, "mc")
    _native.monte_carlo(text, is_text, _overrides(set), int(runs), threads, shard, redraw,
                        os.fspath(d), force)
    return MonteCarlo(d)


def merge(dirs: Sequence[Union[str, "os.PathLike[str]"]],
          out: Union[str, "os.PathLike[str]"], force: bool = False) -> MonteCarlo:
    """``spacemanip merge DIRS --out OUT``: joins Monte Carlo shards into one result,
    byte-identical to a single sweep's."""
    _native.merge([os.fspath(d) for d in dirs], os.fspath(out), force)
    return MonteCarlo(Path(out))


def compare(scenarios: Sequence[Union[str, "os.PathLike[str]"]], *,
            set: Optional[Mapping[str, Any]] = None,
            out: Optional[Union[str, "os.PathLike[str]"]] = None,
            force: bool = False) -> dict:
    """``spacemanip compare SCENARIOS``: runs the scenario files and compares them;
    returns compare.json as a dict (with ``"dir"``, where compare.csv and the figures
    are)."""
    d = _out_dir(out, "compare")
    _native.compare_runs([os.fspath(s) for s in scenarios], _overrides(set), os.fspath(d),
                         force)
    doc = json.loads((d / "compare.json").read_text())
    if isinstance(doc, dict):
        doc.setdefault("dir", str(d))
    return doc


def check(scenario: Scenario, *, set: Optional[Mapping[str, Any]] = None, run: int = 0,
          estimate_a: bool = False, out: Optional[Union[str, "os.PathLike[str]"]] = None,
          force: bool = False) -> dict:
    """``spacemanip check SCENARIO``: evaluates Theorem 1's hypotheses (7), (8), (14), (2)
    along a run; returns check.json as a dict (with ``"dir"``, where check.csv and the
    figure are)."""
    text, is_text = _scenario(scenario)
    d = _out_dir(out, "check")
    _native.check_hypotheses(text, is_text, _overrides(set), run, estimate_a, os.fspath(d),
                             force)
    doc = json.loads((d / "check.json").read_text())
    if isinstance(doc, dict):
        doc.setdefault("dir", str(d))
    return doc
