"""The best open-loop leader under a speed bound: r50 against orbit frequency and direction.

``python -m baselines.omega_sweep --scenario case1 --samples 200`` runs the region-of-attraction
estimator for every orbit that the speed bound admits (``omega * rho(omega) + max target speed <=
leader_max_speed``), both directions, over a grid of radii, and writes one CSV row per
(direction, omega, radius) as soon as it is measured, so an interrupted sweep keeps its rows and
``--resume`` skips them. It ends with the r50 of each orbit, the best one, and a plot.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys

import numpy as np

from agents.open_loop import OpenLoopLeader
from confine_env.analysis.roa import confinement_probability, r50
from confine_env.core.params import orbit_radius
from confine_env.core.scenarios import make_scenario

FIELDS = ["direction", "omega", "radius", "samples", "successes", "fraction", "ci_low", "ci_high"]


def admissible_omegas(scenario, step: float) -> np.ndarray:
    th = np.linspace(0.0, scenario.horizon_time / scenario.T, 4001)
    target_speed = float(np.max(np.abs(scenario.trajectory.derivative(th)))) / scenario.T
    omegas = []
    w = step
    while w * scenario.dt < math.pi:
        if w * orbit_radius(scenario.physics.R, w, scenario.dt) + target_speed <= scenario.leader.max_speed:
            omegas.append(round(w, 6))
        w += step
    return np.array(omegas)


def load_rows(path: str) -> list[dict]:
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def summarize(rows: list[dict]) -> list[dict]:
    out = []
    for d in sorted({r["direction"] for r in rows}):
        for w in sorted({r["omega"] for r in rows if r["direction"] == d}):
            sel = sorted((r for r in rows if r["direction"] == d and r["omega"] == w), key=lambda r: r["radius"])
            out.append({"direction": int(d), "omega": w,
                        "r50": r50([r["radius"] for r in sel], [r["fraction"] for r in sel])})
    return out


def plot(summary: list[dict], path: str, paper_omega: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for d, name in ((-1, "clockwise"), (1, "counter-clockwise")):
        pts = [(s["omega"], s["r50"] if s["r50"] is not None else 0.0) for s in summary if s["direction"] == d]
        if pts:
            ax.plot(*zip(*pts), marker="o", ms=3, label=name)
    ax.axvline(paper_omega, color="gray", ls=":", label=f"paper omega = {paper_omega:g}")
    ax.set_xlabel("orbit frequency omega")
    ax.set_ylabel("r50 (0 where even small balls fail)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="case1")
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--omega-step", type=float, default=0.5)
    p.add_argument("--radii", type=float, nargs="*", default=[0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6])
    p.add_argument("--out", default="results/omega_sweep")
    p.add_argument("--resume", action="store_true", help="keep rows already in the CSV and skip them")
    args = p.parse_args(argv)
    scenario = make_scenario(args.scenario)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "rows.csv")
    rows = load_rows(path) if args.resume else []
    done = {(r["direction"], r["omega"], r["radius"]) for r in rows}
    with open(path, "a" if args.resume else "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if not rows:
            writer.writeheader()
        for direction in (-1, 1):
            for omega in admissible_omegas(scenario, args.omega_step):
                sc = make_scenario(args.scenario, omega=float(omega))
                leader = OpenLoopLeader(sc, direction=direction)
                for radius in args.radii:
                    if (direction, omega, radius) in done:
                        continue
                    res = confinement_probability(sc, leader, radius, args.samples, args.seed)
                    row = {"direction": direction, "omega": float(omega), "radius": radius, "samples": res.samples,
                           "successes": res.successes, "fraction": res.fraction, "ci_low": res.ci_low,
                           "ci_high": res.ci_high}
                    writer.writerow(row)
                    f.flush()  # a finished measurement is never lost
                    rows.append(row)
                    if res.fraction == 0.0:
                        break  # larger balls do no better (the 4-ball draws are nested in the seed)
    summary = summarize(rows)
    plot(summary, os.path.join(args.out, "r50_vs_omega.png"), scenario.leader.omega)
    best = max(summary, key=lambda s: s["r50"] or 0.0)
    for s in summary:
        print(f"direction {s['direction']:+d} omega {s['omega']:6.2f}  r50 {s['r50']}")
    print(f"best: direction {best['direction']:+d}, omega {best['omega']}, r50 {best['r50']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
