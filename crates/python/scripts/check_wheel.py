"""The installed wheel as a user runs it: no Rust toolchain on PATH, the package imported
from the environment's site-packages, `simulate` on a scenario (`just test-wheel`).

Usage: python check_wheel.py SCENARIO
"""

import pathlib
import shutil
import sys

for tool in ("cargo", "rustc", "maturin"):
    if shutil.which(tool):
        sys.exit(f"check_wheel: `{tool}` is on PATH ({shutil.which(tool)}): not a machine "
                 "without a Rust toolchain")

import spacemanip  # noqa: E402  (after the PATH check: importing must not need the toolchain)

where = pathlib.Path(spacemanip.__file__).resolve().parent
if "site-packages" not in where.parts:
    sys.exit(f"check_wheel: spacemanip imported from {where}, not from an installed wheel")

scenario = sys.argv[1]
run = spacemanip.simulate(scenario, set={"integrator.t_end": 0.5})
e0, e1 = run.summary["e_norm_initial"], run.summary["e_norm_final"]
if run.status != "ok" or not e1 < e0:
    sys.exit(f"check_wheel: simulate({scenario}) gave status {run.status}, ||e|| {e0} -> {e1}")
print(f"check_wheel: spacemanip from {where}: simulate({scenario}, t_end = 0.5 s) "
      f"status {run.status}, ||e|| {e0:.3e} -> {e1:.3e} over {len(run.t)} records")
