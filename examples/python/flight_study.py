#!/usr/bin/env python3
"""Does the law survive flight? Monte Carlo of a scenario's claims, divergence and
propellant against the flight computer's rate, its delay, sensor noise and on/off
thrusters (issue 27); writes a CSV table, a Markdown table and one figure.

    python3 examples/python/flight_study.py [--runs 100] [--t-end 5] [--out runs/flight-study]

Each cell is `spacemanip mc` of the scenario with a `[flight]` section (the continuous cell:
without one), every run redrawing the force, the model error, the initial perturbation and
the sensor noise. Rates: continuous, 1 kHz, 200, 100, 50, 10 Hz (no delay, no noise,
continuous thrusters); then at 100 Hz: a delay of ½ and 1 period, typical and 10× typical
sensor noise, and on/off thrusters (PWM). Rates carry 95 % Wilson intervals.
"""

import argparse
import csv
import json
import math
from pathlib import Path

import spacemanip

REPO = Path(__file__).resolve().parents[2]
CONFIGS = {"paper": "configs/paper.toml", "freeflyer-arm3": "configs/freeflyer-arm3.toml"}
RATES = [1000, 200, 100, 50, 10]  # [Hz]
PROBE_RATE = 100  # [Hz]: the rate of the delay, noise and on/off cells
ISP = 70.0  # [s]: a cold-gas (N2) thruster's specific impulse
G0 = 9.80665  # [m/s²]

# Typical sensors of a free-flying servicer: relative navigation to 1 mm, a star tracker's
# 1e-4 rad (20″), rates to 1e-4 m/s and rad/s, a tactical gyro's bias walk 1e-5 rad/s/√s, a
# 17-bit joint encoder (2π / 2¹⁷ = 4.8e-5 rad) and tachometers to 1e-3 rad/s.
TYPICAL = {"base_position_sigma": 1e-3, "base_attitude_sigma": 1e-4,
           "base_rate_sigma": [1e-4, 1e-4], "gyro_bias_walk": 1e-5,
           "joint_angle_quantum": 2 * math.pi / 2**17, "joint_rate_sigma": 1e-3}

# Full thrust of the on/off valves [N]: the paper's 1 N claim bound, the bus's 10 N limit.
MAX_FORCE = {"paper": 1.0, "freeflyer-arm3": 10.0}


def scaled(sensors, k):
    """Every sensor's error `k` times (the encoder's quantum too)."""
    return {key: [k * x for x in v] if isinstance(v, list) else k * v
            for key, v in sensors.items()}


def cells(config):
    """(cell name, varied factor, value, the `flight` table or None)."""
    out = [("continuous", "rate", "continuous", None)]
    for r in RATES:
        out.append((f"{r} Hz", "rate", r, {"rate": r, "isp": ISP}))
    period = 1.0 / PROBE_RATE
    for frac, label in ((0.5, "½"), (1.0, "1")):
        out.append((f"{PROBE_RATE} Hz, delay {label} T", "delay", frac,
                    {"rate": PROBE_RATE, "isp": ISP, "delay": frac * period}))
    for k, label in ((1, "typical"), (10, "10× typical")):
        out.append((f"{PROBE_RATE} Hz, {label} noise", "noise", label,
                    {"rate": PROBE_RATE, "isp": ISP, "sensors": scaled(TYPICAL, k)}))
    out.append((f"{PROBE_RATE} Hz, on/off PWM", "thrusters", "on-off",
                {"rate": PROBE_RATE, "isp": ISP,
                 "thrusters": {"mode": "on-off", "max_force": MAX_FORCE[config],
                               "min_on_time": 1e-3, "carry_remainder": True}}))
    return out


def rate_cell(r):
    """A rate's (value, low, high) from summary.json's {rate, wilson95}, or NaNs."""
    if r is None or r.get("rate") is None:
        return (math.nan, math.nan, math.nan)
    return (r["rate"], r["wilson95"][0], r["wilson95"][1])


def propellant_continuous(path, sets, runs):
    """The continuous loop's propellant per run [kg], from each run's thruster impulse."""
    out = []
    for r in range(runs):
        try:
            s = spacemanip.simulate(path, set=sets, run=r).summary
        except spacemanip.NumericalError as e:
            s = e.run.summary
        out.append(s["impulse"]["total"] / (ISP * G0))
    return out


def p50(percentiles):
    """The median of summary.json's percentiles (null when no run gave one: NaN)."""
    x = (percentiles or {}).get("p50")
    return math.nan if x is None else x


def median(xs):
    xs = sorted(x for x in xs if math.isfinite(x))
    if not xs:
        return math.nan
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def study(config, runs, t_end, threads, out):
    path = REPO / CONFIGS[config]
    rows = []
    for name, factor, value, flight in cells(config):
        sets = {"integrator.t_end": t_end, "output.figures": False}
        if flight is not None:
            sets["flight"] = flight
        d = out / config / name.replace(" ", "_").replace(",", "").replace("/", "-")
        mc = spacemanip.monte_carlo(path, runs, threads=threads, set=sets, out=d, force=True)
        s = mc.summary
        if flight is None:
            prop = median(propellant_continuous(path, sets, runs))
        else:
            prop = p50(s.get("propellant_kg"))
        e3 = p50(s["e_norm_at"].get("3"))
        row = {"config": config, "cell": name, "factor": factor, "value": value,
               "runs": s["runs"], "wall_s": s["wall_s"]}
        for key, r in (("diverged", s["divergence"]),
                       ("tracking", s["success"]["e_norm_le_1e-6_after_3s"]),
                       ("thrust", s["success"]["thrust_in_0_1_N"])):
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = rate_cell(r)
        row["e_norm_3s_p50"] = e3
        row["thrust_max_p50"] = p50(s["thrust_max"])
        row["propellant_kg_p50"] = prop
        rows.append(row)
        print(f"{config:>15} {name:<28} diverged {fmt_rate(row, 'diverged')}, "
              f"||e||(3 s) p50 {e3:.3e}, propellant p50 {prop:.4g} kg "
              f"({s['wall_s']:.1f} s)", flush=True)
    return rows


def fmt_rate(row, key):
    v, lo, hi = row[key], row[f"{key}_lo"], row[f"{key}_hi"]
    if math.isnan(v):
        return "—"
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def fmt_num(x, spec):
    return "—" if math.isnan(x) else format(x, spec)


def markdown(rows):
    lines = ["| robot | cell | diverged | ‖e‖ ≤ 1e-6 after 3 s | 0 ≤ v ≤ 1 N | "
             "median ‖e‖(3 s) | median max v [N] | median propellant [kg] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        # A run that ran away spent what its exploding command asked until it stopped:
        # no propellant figure where every run did.
        all_diverged = r["diverged"] == 1.0
        prop = "—" if all_diverged else f"{r['propellant_kg_p50']:.3g}"
        thrust = "—" if all_diverged else f"{r['thrust_max_p50']:.3g}"
        lines.append(f"| {r['config']} | {r['cell']} | {fmt_rate(r, 'diverged')} | "
                     f"{fmt_rate(r, 'tracking')} | {fmt_rate(r, 'thrust')} | "
                     f"{fmt_num(r['e_norm_3s_p50'], '.2e')} | {thrust} | {prop} |")
    return "\n".join(lines) + "\n"


def figure(rows, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_d, ax_e) = plt.subplots(1, 2, figsize=(10, 3.8))
    for config in CONFIGS:
        rs = [r for r in rows if r["config"] == config and r["factor"] == "rate"]
        # The continuous loop is drawn at 10 kHz's place, to the right of 1 kHz.
        x = [1e4 if r["value"] == "continuous" else r["value"] for r in rs]
        d = [r["diverged"] for r in rs]
        err = [[r["diverged"] - r["diverged_lo"] for r in rs],
               [r["diverged_hi"] - r["diverged"] for r in rs]]
        ax_d.errorbar(x, [100 * v for v in d], yerr=[[100 * v for v in e] for e in err],
                      marker="o", capsize=3, label=config)
        ax_e.loglog(x, [r["e_norm_3s_p50"] for r in rs], marker="o", label=config)
    for ax in (ax_d, ax_e):
        ax.set_xscale("log")
        ax.set_xlabel("flight computer rate [Hz] (10⁴: continuous)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    ax_d.set_ylabel("diverged runs [%] (95 % Wilson)")
    ax_e.set_ylabel("median ‖e‖ at 3 s (surviving runs)")
    fig.suptitle("The TSM law on a sampled flight computer")
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="Monte Carlo runs per cell")
    ap.add_argument("--t-end", type=float, default=5.0, help="horizon of each run [s]")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--out", type=Path, default=Path("runs/flight-study"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for config in args.configs:
        rows += study(config, args.runs, args.t_end, args.threads, args.out)
    with open(args.out / "flight_study.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (args.out / "flight_study.md").write_text(markdown(rows))
    (args.out / "flight_study.json").write_text(json.dumps(rows, indent=1) + "\n")
    figure(rows, args.out / "flight_study.png")
    print(markdown(rows))
    print("wrote", args.out / "flight_study.csv", args.out / "flight_study.png")


if __name__ == "__main__":
    main()
