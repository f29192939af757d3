#!/usr/bin/env python3
"""The paper's Section 4 scenario from Python: runs configs/paper.toml, prints ‖e‖ at the
checkpoints and the paper's claims, and plots ‖e‖(t) (log scale) to a PNG.

    python3 examples/python/paper.py [--t-end 25] [--png paper_enorm.png]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import spacemanip  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=None,
                    help="override integrator.t_end [s] (default: the scenario's)")
    ap.add_argument("--png", default="paper_enorm.png", help="the figure to write")
    args = ap.parse_args()
    sets = {} if args.t_end is None else {"integrator.t_end": args.t_end}
    run = spacemanip.simulate(SCENARIO, set=sets)
    s = run.summary
    for t, e in s["e_norm_at"].items():
        print(f"||e||({t} s) = {e:.4e}")
    print(f"||e||({run.t[-1]:g} s, final) = {run.e_norm[-1]:.4e}")
    print("claims:", {k: v for k, v in s["claims"].items()})
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(run.t, run.e_norm)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖e‖")
    ax.set_title(f"{run.name}: task error norm (Fig. 2)")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    print("wrote", args.png)


if __name__ == "__main__":
    main()
