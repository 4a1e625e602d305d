"""Regenerate the paper's Fig. Sims (Section Simulations) for Case 1 and Case 2, in both orbit
directions (docs: notes on the paper, erratum 1), and tabulate what was confined.

``confine reproduce [--out DIR] [--seed S]`` writes one PNG per case and direction (paths of the
leader, the followers and the target; follower-target distance against time; leader-target
distance against time), ``summary.json``, and prints the table.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from agents.open_loop import OpenLoopLeader
from baselines.atomic import write_text_atomically
from confine_env.core.engine import reason_name
from confine_env.core.scenarios import make_scenario
from confine_env.envs.single import ConfineEnv

__all__ = ["Rollout", "simulate", "plot", "reproduce", "format_table"]

DIRECTIONS = {1: "ccw (eq:MainContr)", -1: "cw (eq:RedSys)"}


@dataclass
class Rollout:
    scenario: str
    direction: int
    seed: int
    R: float  # the confinement radius the episode ran with
    t: np.ndarray
    followers: np.ndarray  # (T, N, 4)
    leader: np.ndarray  # (T, 2)
    target: np.ndarray  # (T, 2)
    leader_chord_distance: np.ndarray  # (T,) closest approach during each step
    termination: str | None

    @property
    def tracking_error(self) -> np.ndarray:
        return np.linalg.norm(self.followers[:, :, :2] - self.target[:, None, :], axis=2)

    def summary(self) -> dict:
        err = self.tracking_error
        closest = float(self.leader_chord_distance[1:].min())
        return {
            "scenario": self.scenario,
            "direction": self.direction,
            "seed": self.seed,
            "max_follower_target_distance": float(err.max()),
            "min_leader_target_distance": closest,
            "confined": bool(err.max() < self.R and closest >= self.R and self.termination is None),
            "duration": float(self.t[-1]),
            "termination": self.termination,
        }


def simulate(scenario: str, direction: int, seed: int = 0, **overrides) -> Rollout:
    """One episode of the open-loop leader with the paper's parameters and initial ball."""
    return _rollout(ConfineEnv(scenario=scenario, **overrides), direction, seed)


def _rollout(env: ConfineEnv, direction: int, seed: int | None = None, options: dict | None = None) -> Rollout:
    """One episode of the open-loop leader in ``env``, recorded at every control instant."""
    leader = OpenLoopLeader.from_env(env, direction=direction)
    _, info = env.reset(seed=seed, options=options)
    rows = [info]
    for k in range(env.scenario.max_steps):
        _, _, terminated, truncated, info = env.step(leader.action(k))
        rows.append(info)
        if terminated or truncated:
            break
    reason = reason_name(info["termination_reason"])
    return Rollout(env.scenario.name, direction, seed or 0, env.scenario.physics.R, np.array([r["t"] for r in rows]),
                   np.array([r["followers"] for r in rows]), np.array([r["leader"] for r in rows]),
                   np.array([r["target"] for r in rows]), np.array([r["leader_distance"] for r in rows]),
                   None if reason == "none" else reason)


def plot(rollout: Rollout, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    ax.plot(rollout.leader[:, 0], rollout.leader[:, 1], color="C0", lw=0.3, alpha=0.5, label="leader")
    ax.plot(rollout.target[:, 0], rollout.target[:, 1], color="C2", lw=1.5, label="target gamma(t/T)")
    for i in range(rollout.followers.shape[1]):
        ax.plot(rollout.followers[:, i, 0], rollout.followers[:, i, 1], color="C3", lw=0.8,
                label="followers" if i == 0 else None)
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{rollout.scenario}, {DIRECTIONS[rollout.direction]}")
    ax = axes[1]
    ax.plot(rollout.t, rollout.tracking_error / rollout.R, lw=0.8)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel("|p_i - gamma(t/T)| / R")
    ax.set_title("follower tracking error")
    ax = axes[2]
    ax.plot(rollout.t, np.linalg.norm(rollout.leader - rollout.target, axis=1) / rollout.R, lw=0.5,
            label="at control instants")
    ax.plot(rollout.t[1:], rollout.leader_chord_distance[1:] / rollout.R, lw=0.5, label="closest on each chord")
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel("|p_l - gamma(t/T)| / R")
    ax.set_title("leader keep-out")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_table(rows: list[dict]) -> str:
    lines = ["| scenario | direction | max follower-target distance | min leader-target distance | confined | "
             "P(confined) over draws from the paper's ball [95% CI] |", "|---|---|---|---|---|---|"]
    for r in rows:
        end = "" if r["termination"] is None else f" ({r['termination']} at t={r['duration']:.1f})"
        p = r.get("roa")
        prob = "" if p is None else f"{p['fraction']:.3f} [{p['ci_low']:.3f}, {p['ci_high']:.3f}] of {p['samples']}"
        lines.append(f"| {r['scenario']} | {DIRECTIONS[r['direction']]} | {r['max_follower_target_distance']:.4f} | "
                     f"{r['min_leader_target_distance']:.6f} | {'yes' if r['confined'] else 'no'}{end} | {prob} |")
    return "\n".join(lines)


def reproduce(out: str = "results/reproduce", seed: int = 0, scenarios=("case1", "case2"),
              samples: int = 200) -> list[dict]:
    """Simulate, plot and tabulate every scenario in both directions. One episode shows what a
    single draw of 3 followers does; ``samples`` draws from the same ball (the ROA estimator) say
    how typical it is."""
    from confine_env.analysis.roa import confinement_probability

    os.makedirs(out, exist_ok=True)
    rows = []
    for name in scenarios:
        for direction in (1, -1):
            ro = simulate(name, direction, seed)
            plot(ro, os.path.join(out, f"{name}_{'ccw' if direction == 1 else 'cw'}.png"))
            row = ro.summary()
            if samples:
                sc = make_scenario(name)
                res = confinement_probability(sc, OpenLoopLeader(sc, direction=direction), sc.init_radius,
                                              samples, seed)
                row["roa"] = {"samples": res.samples, "fraction": res.fraction, "ci_low": res.ci_low,
                              "ci_high": res.ci_high}
            rows.append(row)
    write_text_atomically(os.path.join(out, "summary.json"), json.dumps(rows, indent=2))
    return rows



def simulate_pheeno(direction: int = 1, robot_offset: float = -10.0, overrides: dict | None = None,
                    **robot_overrides) -> dict[str, Rollout]:
    """The robot experiment (Section Robot Experiments): a simulated holonomic follower starting
    at the centre of the leader's orbit and the differential-drive robot starting ``robot_offset``
    cm from it along x (inside the region of confinement), under the same open-loop leader.
    ``overrides`` change the scenario of both, ``robot_overrides`` the robot's only."""
    runs = {}
    for label, model, start in (("holonomic", "point", 0.0), ("robot", "unicycle", robot_offset)):
        extra = {**(overrides or {}), **(robot_overrides if model == "unicycle" else {})}
        env = ConfineEnv(scenario="pheeno", follower_model=model, **extra)
        center = env.scenario.trajectory.position(np.zeros(1))[:, 0]
        runs[label] = _rollout(env, direction, options={"followers": [[center[0] + start, center[1], 0.0, 0.0]]})
    return runs


def reproduce_pheeno(out: str = "results/reproduce", direction: int = 1, **overrides) -> list[dict]:
    """Fig. experimentalResultsCircle: both followers' paths and deviations from gamma_E, each
    confined when it stays within the scenario's R (``R_L``; ``overrides`` change the scenario)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    runs = simulate_pheeno(direction, overrides=overrides)
    rows = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    ro = runs["holonomic"]
    axes[0].plot(ro.leader[:, 0], ro.leader[:, 1], color="C0", lw=0.3, alpha=0.5, label="leader")
    axes[0].plot(ro.target[:, 0], ro.target[:, 1], color="C2", lw=1.5, label="gamma_E")
    for (label, r), color in zip(runs.items(), ("C3", "k")):
        dev = r.tracking_error[:, 0]
        rows.append({"follower": label, "max_deviation_cm": float(dev.max()), "mean_deviation_cm": float(dev.mean()),
                     "confined": bool(dev.max() < r.R and r.termination is None), "duration_s": float(r.t[-1]),
                     "R_cm": r.R})
        axes[0].plot(r.followers[:, 0, 0], r.followers[:, 0, 1], color=color, lw=0.9, label=f"{label} follower")
        axes[1].plot(r.t, dev, color=color, lw=0.8, label=label)
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("x [cm]")
    axes[0].set_ylabel("y [cm]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"pheeno, {DIRECTIONS[direction]}")
    axes[1].axhline(ro.R, color="gray", ls="--", lw=0.8, label=f"R_L = {ro.R:g} cm")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|p - gamma_E| [cm]")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "pheeno.png"), dpi=110)
    plt.close(fig)
    write_text_atomically(os.path.join(out, "pheeno.json"), json.dumps(rows, indent=2))
    return rows


def format_pheeno_table(rows: list[dict]) -> str:
    within = f"{rows[0]['R_cm']:g} cm" if rows else "R"
    lines = [f"| follower | max deviation from gamma_E [cm] | mean deviation [cm] | confined (within {within}) |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['follower']} | {r['max_deviation_cm']:.2f} | {r['mean_deviation_cm']:.2f} | "
                     f"{'yes' if r['confined'] else 'no'} |")
    return "\n".join(lines)
