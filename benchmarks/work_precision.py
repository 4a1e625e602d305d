"""Work against precision: each Runge-Kutta pair of ours at several tolerances, beside peer solvers.

``python -m benchmarks.work_precision [--quick] [--no-peers] [--figure PATH] [--record PATH]``

Every row integrates the same workload: the same initial follower states and the same leader path
(zero-order hold, as the env does), recorded once per workload. Workloads:

* ``case1-open-loop``: Case 1 under the clockwise open loop, the initial states drawn in the
  paper's ball (r = 0.125);
* ``case1-random``: the same draws under uniformly random leader velocities (close passes);
* ``case2-open-loop``: Case 2 under its open loop.

Measures, per row:

* ``us/lane-interval``: wall time to advance a batch of lanes over a few control intervals, per
  lane and interval, on one thread; one interval of the same lanes goes first, so compiling
  (numba's once, JAX's once per batch shape) is left out;
* ``interval error``: the largest error of one control interval, each restarted from the
  reference's state, over a few lanes and intervals (:class:`Sizes`);
* ``trajectory error``: the largest deviation over the same intervals of a trajectory that carries
  its own state.

The reference is scipy's DOP853 at rtol = 1e-13, atol = 1e-15, one solve per interval. Peers
(``pip install -e ".[bench-peers]"``; a missing one is skipped with a note): scipy's ``solve_ivp``
(RK45, DOP853; the batch as one system), diffrax on JAX's CPU backend (Tsit5, Dopri5, Dopri8,
vmapped over lanes and jitted) and torchdiffeq's dopri5 (the batch as one tensor). The last table
gives, per workload, the peer that comes closest to us: its time over ours at its own interval
error, ours read off our work-precision front by log-log interpolation.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from benchmarks.records import provenance, write_record
from confine_env.core import kernels
from confine_env.core.engine import sample_followers
from confine_env.core.params import Scenario
from confine_env.core.scenarios import make_scenario
from confine_env.core.tableaus import METHODS

REFERENCE_RTOL, REFERENCE_ATOL = 1e-13, 1e-15
OUR_TOLERANCES = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
PEER_TOLERANCES = (1e-6, 1e-8, 1e-10)


@dataclass(frozen=True)
class Workload:
    """Initial followers ``fol0 (4, N, B)``, leader positions ``pos (K, 2, B)`` at each interval's
    start and velocities ``vel (K, 2, B)`` held over it, and the scenario's physics and ``dt``."""

    name: str
    scenario: Scenario
    fol0: np.ndarray
    pos: np.ndarray
    vel: np.ndarray


@dataclass
class Row:
    workload: str
    solver: str
    tol: float
    us_per_lane_interval: float
    interval_error: float
    trajectory_error: float
    note: str = ""


def make_workload(name: str, lanes: int, intervals: int, seed: int = 0) -> Workload:
    """One of the three workloads, ``lanes`` lanes over ``intervals`` control intervals."""
    from agents.open_loop import OpenLoopLeader

    scenario = make_scenario("case2" if name.startswith("case2") else "case1")
    rngs = [np.random.default_rng([seed, b]) for b in range(lanes)]
    center = scenario.trajectory.position(np.zeros(1))[:, 0]
    fol0 = np.ascontiguousarray(sample_followers(rngs, scenario.n_followers, scenario.init_radius, center)
                                .transpose(2, 1, 0))
    vmax = scenario.leader.max_speed
    if name.endswith("random"):
        vel = np.random.default_rng([seed, 1 << 20]).uniform(-vmax, vmax, (intervals, 2, lanes))
        start = center + scenario.orbit_radius * np.array([1.0, 0.0])
    else:
        leader = OpenLoopLeader(scenario, direction=-1)
        vel = np.repeat((leader.actions_at(np.arange(intervals)) * vmax)[:, :, None], lanes, axis=2)
        start = leader.leader_position(np.zeros(1))[:, 0]
    pos = start[None, :, None] + np.concatenate([np.zeros((1, 2, lanes)), np.cumsum(vel[:-1], axis=0)]) * scenario.dt
    return Workload(name, scenario, fol0, np.ascontiguousarray(pos), np.ascontiguousarray(vel))


# ------------------------------------------------------------------ solvers
# A solver advances follower states (4, N, B) over intervals k0 .. k1 of a workload's leader path,
# or over one interval k for each lane (restarts), and returns the states after each interval.

def ours(method: str, tol: float) -> Callable:
    def run(w: Workload, fol: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """States after each interval ``(K, 4, N, B)`` for leader ``pos, vel (K, 2, B)``."""
        args = kernels.kernel_args(w.scenario.physics, fol.shape[1], tol, tol, method)
        fol = np.array(fol, order="C")
        h = np.full(fol.shape[2], w.scenario.dt)
        out = np.empty((len(pos),) + fol.shape)
        for k in range(len(pos)):
            status, _ = kernels.integrate_interval(fol, pos[k], vel[k], w.scenario.dt, h, args)
            if status.any():
                raise RuntimeError(f"{method} at {tol:g}: {int((status != 0).sum())} lanes failed")
            out[k] = fol
        return out
    return run


def _rhs_numpy(physics):
    A, k, alpha = physics.A, physics.k, physics.alpha

    def rhs(t, z, p0, v):  # z: (4, N, B) flattened; p0, v: (2, B)
        z = z.reshape(4, -1, p0.shape[1])
        dx = z[0] - (p0[0] + v[0] * t)
        dy = z[1] - (p0[1] + v[1] * t)
        g = A / (dx * dx + dy * dy) ** alpha
        return np.stack([z[2], z[3], g * dx - k * z[2], g * dy - k * z[3]]).ravel()
    return rhs


def scipy_solver(method: str, tol: float) -> Callable:
    from scipy.integrate import solve_ivp

    def run(w, fol, pos, vel):
        rhs, dt = _rhs_numpy(w.scenario.physics), w.scenario.dt
        z = np.asarray(fol, float).ravel()
        out = np.empty((len(pos),) + fol.shape)
        for k in range(len(pos)):
            sol = solve_ivp(rhs, (0.0, dt), z, method=method, rtol=tol, atol=tol, args=(pos[k], vel[k]))
            if not sol.success:
                raise RuntimeError(sol.message)
            z = sol.y[:, -1]
            out[k] = z.reshape(fol.shape)
        return out
    return run


def reference(w: Workload, fol, pos, vel):
    """scipy's DOP853 at the reference tolerances, each lane alone (so its error control is the lane's)."""
    from scipy.integrate import solve_ivp

    rhs, dt = _rhs_numpy(w.scenario.physics), w.scenario.dt
    out = np.empty((len(pos),) + fol.shape)
    for b in range(fol.shape[2]):
        z = fol[:, :, b].ravel()
        for k in range(len(pos)):
            sol = solve_ivp(rhs, (0.0, dt), z, method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL,
                            args=(pos[k][:, b:b + 1], vel[k][:, b:b + 1]))
            z = sol.y[:, -1]
            out[k, :, :, b] = z.reshape(4, -1)
    return out


_DIFFRAX: dict = {}  # one compiled interval per (solver, lanes): tolerances and physics are arguments


def _diffrax_interval(name: str):
    import diffrax
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    solver = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8}[name]()

    def field(t, z, args):  # one lane: z (4, N)
        p0, v, A, kd, alpha = args
        dx = z[0] - (p0[0] + v[0] * t)
        dy = z[1] - (p0[1] + v[1] * t)
        g = A / (dx * dx + dy * dy) ** alpha
        return jnp.stack([z[2], z[3], g * dx - kd * z[2], g * dy - kd * z[3]])

    term = diffrax.ODETerm(field)

    def lane(z, p0, v, dt, physics, tol):
        sol = diffrax.diffeqsolve(term, solver, 0.0, dt, None, z, (p0, v, *physics),
                                  stepsize_controller=diffrax.PIDController(rtol=tol, atol=tol),
                                  max_steps=100_000, saveat=diffrax.SaveAt(t1=True))
        return sol.ys[0]

    return jax.jit(jax.vmap(lane, in_axes=(2, 1, 1, None, None, None), out_axes=2))


def diffrax_solver(name: str, tol: float) -> Callable:
    import jax
    import jax.numpy as jnp

    def run(w, fol, pos, vel):
        if name not in _DIFFRAX:
            _DIFFRAX[name] = _diffrax_interval(name)
        step = _DIFFRAX[name]
        ph = w.scenario.physics
        physics = (jnp.float64(ph.A), jnp.float64(ph.k), jnp.float64(ph.alpha))
        z, dt, tol_ = jnp.asarray(fol), jnp.float64(w.scenario.dt), jnp.float64(tol)
        out = np.empty((len(pos),) + fol.shape)
        for k in range(len(pos)):
            z = step(z, jnp.asarray(pos[k]), jnp.asarray(vel[k]), dt, physics, tol_)
            out[k] = np.asarray(jax.block_until_ready(z))
        return out
    return run


def torchdiffeq_solver(tol: float) -> Callable:
    import torch
    from torchdiffeq import odeint

    torch.set_num_threads(1)

    def run(w, fol, pos, vel):
        A, kd, alpha, dt = w.scenario.physics.A, w.scenario.physics.k, w.scenario.physics.alpha, w.scenario.dt
        z = torch.tensor(fol, dtype=torch.float64)
        out = np.empty((len(pos),) + fol.shape)
        for k in range(len(pos)):
            p0, v = torch.tensor(pos[k]), torch.tensor(vel[k])

            def field(t, z, p0=p0, v=v):
                dx = z[0] - (p0[0] + v[0] * t)
                dy = z[1] - (p0[1] + v[1] * t)
                g = A / (dx * dx + dy * dy) ** alpha
                return torch.stack([z[2], z[3], g * dx - kd * z[2], g * dy - kd * z[3]])
            z = odeint(field, z, torch.tensor([0.0, dt], dtype=torch.float64), rtol=tol, atol=tol, method="dopri5")[-1]
            out[k] = z.numpy()
        return out
    return run


# ------------------------------------------------------------------ measuring
@dataclass(frozen=True)
class Sizes:
    lanes: int = 4096
    time_intervals: int = 20
    error_lanes: int = 4
    error_intervals: int = 200

    @classmethod
    def quick(cls) -> Sizes:
        return cls(lanes=512, time_intervals=10, error_lanes=2, error_intervals=50)


def _restart_batch(w: Workload, ref: np.ndarray, lanes: int):
    """Every (lane, interval) pair as a lane of its own, started from the reference's state."""
    K = ref.shape[0]
    starts = np.concatenate([w.fol0[:, :, :lanes][None], ref[:-1]])  # (K, 4, N, S)
    fol = starts.transpose(1, 2, 0, 3).reshape(4, -1, K * lanes)
    pos = w.pos[:K, :, :lanes].transpose(1, 0, 2).reshape(2, K * lanes)[None]
    vel = w.vel[:K, :, :lanes].transpose(1, 0, 2).reshape(2, K * lanes)[None]
    return np.ascontiguousarray(fol), np.ascontiguousarray(pos), np.ascontiguousarray(vel)


def measure(w: Workload, solver: Callable, ref: np.ndarray, sizes: Sizes) -> tuple[float, float, float]:
    S, K = sizes.error_lanes, ref.shape[0]
    fol, pos, vel = _restart_batch(w, ref, S)
    one = solver(w, fol, pos, vel)[0]
    interval_error = float(np.abs(one.reshape(4, -1, K, S).transpose(2, 0, 1, 3) - ref).max())
    carried = solver(w, w.fol0[:, :, :S], w.pos[:K, :, :S], w.vel[:K, :, :S])
    trajectory_error = float(np.abs(carried - ref).max())
    Kt = sizes.time_intervals
    timed = (w, w.fol0, w.pos[:Kt], w.vel[:Kt])
    solver(w, w.fol0, w.pos[:1], w.vel[:1])  # one interval of the same lanes first: JAX compiles per batch shape
    t0 = time.perf_counter()
    solver(*timed)
    elapsed = time.perf_counter() - t0
    return elapsed / (w.fol0.shape[2] * Kt) * 1e6, interval_error, trajectory_error


def _solvers(peers: bool) -> list[tuple[str, float, Callable | None, str]]:
    rows = [(f"ours {m}", tol, ours(m, tol), "") for m in METHODS for tol in OUR_TOLERANCES]
    if not peers:
        return rows
    for m in ("RK45", "DOP853"):
        rows += [(f"scipy {m}", tol, scipy_solver(m, tol), "") for tol in PEER_TOLERANCES]
    try:
        for name in ("tsit5", "dopri5", "dopri8"):
            rows += [(f"diffrax {name}", tol, diffrax_solver(name, tol), "") for tol in PEER_TOLERANCES]
    except ImportError as e:
        rows.append(("diffrax", math.nan, None, f"skipped: {e}"))
    try:
        rows += [("torchdiffeq dopri5", tol, torchdiffeq_solver(tol), "") for tol in PEER_TOLERANCES]
    except ImportError as e:
        rows.append(("torchdiffeq", math.nan, None, f"skipped: {e}"))
    return rows


def _time_at(front: list[Row], error: float) -> float:
    """Our time at interval error ``error``, interpolated log-log along our work-precision front
    (its cheapest row at or below ``error`` where ``error`` is outside the front)."""
    pts = sorted((r.interval_error, r.us_per_lane_interval) for r in front)
    for (e0, t0), (e1, t1) in zip(pts, pts[1:]):
        if e0 <= error <= e1 and e0 < e1:
            f = math.log(error / e0) / math.log(e1 / e0)
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    below = [t for e, t in pts if e <= error]
    return min(below) if below else math.nan


def _front(rows: list[Row]) -> list[Row]:
    """The rows no other row beats in both time and interval error."""
    return [r for r in rows if not any(q.us_per_lane_interval < r.us_per_lane_interval
                                       and q.interval_error <= r.interval_error for q in rows)]


def fastest_peer_ratio(rows: list[Row], workload: str) -> tuple[float, Row] | None:
    """The peer row closest to our speed at its own interval error: ``(peer time / our time at
    that error, the peer row)``, our time interpolated along our front (:func:`_time_at`)."""
    done = [r for r in rows if r.workload == workload and math.isfinite(r.us_per_lane_interval)]
    front = _front([r for r in done if r.solver.startswith("ours")])
    best = None
    for p in (r for r in done if not r.solver.startswith("ours")):
        ratio = p.us_per_lane_interval / _time_at(front, p.interval_error)
        if math.isfinite(ratio) and (best is None or ratio < best[0]):
            best = (ratio, p)
    return best


def plot(rows: list[Row], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    workloads = sorted({r.workload for r in rows})
    fig, axes = plt.subplots(1, len(workloads), figsize=(5 * len(workloads), 4), squeeze=False)
    for ax, name in zip(axes[0], workloads):
        for solver in dict.fromkeys(r.solver for r in rows if r.workload == name):
            pts = sorted((r.us_per_lane_interval, r.interval_error) for r in rows
                         if r.workload == name and r.solver == solver and math.isfinite(r.us_per_lane_interval))
            if pts:
                ax.loglog([p[1] for p in pts], [p[0] for p in pts], "o-" if solver.startswith("ours") else "s--",
                          label=solver)
        ax.set_xlabel("max error over one control interval")
        ax.set_ylabel("wall time per lane-interval [us]")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smaller batches and horizons (about a minute)")
    p.add_argument("--no-peers", action="store_true", help="our methods only")
    p.add_argument("--workload", action="append", choices=["case1-open-loop", "case1-random", "case2-open-loop"])
    p.add_argument("--figure", default=None, help="write the work-precision diagram to this PNG")
    p.add_argument("--record", default=None, help="write the run as a record (results/records/work_precision.json)")
    args = p.parse_args(argv)
    started = provenance("python -m benchmarks.work_precision" + (" --quick" if args.quick else ""))  # at the start
    start = time.perf_counter()
    sizes = Sizes.quick() if args.quick else Sizes()
    names = args.workload or ["case1-open-loop", "case1-random", "case2-open-loop"]
    solvers = _solvers(not args.no_peers)
    rows: list[Row] = []
    print(f"lanes {sizes.lanes} over {sizes.time_intervals} intervals for the time; {sizes.error_lanes} lanes over "
          f"{sizes.error_intervals} intervals for the errors; reference DOP853 rtol {REFERENCE_RTOL:g} "
          f"atol {REFERENCE_ATOL:g}")
    print("| workload | solver | tol | us / lane-interval | interval error | trajectory error | note |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        w = make_workload(name, sizes.lanes, max(sizes.time_intervals, sizes.error_intervals))
        S, K = sizes.error_lanes, sizes.error_intervals
        ref = reference(w, w.fol0[:, :, :S], w.pos[:K, :, :S], w.vel[:K, :, :S])
        for label, tol, solver, note in solvers:
            if solver is None:
                row = Row(name, label, tol, math.nan, math.nan, math.nan, note)
            else:
                try:
                    row = Row(name, label, tol, *measure(w, solver, ref, sizes))
                except Exception as e:  # a peer that fails at a tolerance is a row, not a crash
                    row = Row(name, label, tol, math.nan, math.nan, math.nan, f"failed: {type(e).__name__}: {e}"[:80])
            rows.append(row)
            print(f"| {name} | {row.solver} | {row.tol:g} | {row.us_per_lane_interval:.3g} | {row.interval_error:.2e} "
                  f"| {row.trajectory_error:.2e} | {row.note} |", flush=True)
    if not args.no_peers:
        print("\n| workload | the peer closest to us (its interval error) | its time over ours at that error |")
        print("|---|---|---|")
        for name in names:
            best = fastest_peer_ratio(rows, name)
            if best:
                ratio, q = best
                print(f"| {name} | {q.solver} at {q.tol:g} ({q.interval_error:.1e}) | {ratio:.1f} |")
    if args.figure:
        plot(rows, args.figure)
    if args.record:
        ratios = {}
        for name in names:
            best = fastest_peer_ratio(rows, name)
            if best:
                ratios[name] = {"ratio": best[0], "peer": asdict(best[1])}
        write_record(args.record, {**started, "sizes": asdict(sizes), "wall_s": time.perf_counter() - start,
                                   "rows": [asdict(r) for r in rows], "closest_peer": ratios})
    return 0


if __name__ == "__main__":
    sys.exit(main())
