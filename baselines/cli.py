"""``confine``: the command line. Each subcommand is a thin layer over a library function."""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["main"]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from baselines.reproduce import format_pheeno_table, format_table, reproduce, reproduce_pheeno

    if args.experiment == "pheeno":
        rows = reproduce_pheeno(out=args.out)
        print(format_pheeno_table(rows))
        holo, robot = rows
        print(f"\nrobot confined: {'yes' if robot['confined'] else 'no'}; robot deviates farther than the "
              f"holonomic follower: {'yes' if robot['mean_deviation_cm'] > holo['mean_deviation_cm'] else 'no'}")
        print(f"figure pheeno.png and pheeno.json in {args.out}/")
        return 0
    rows = reproduce(out=args.out, seed=args.seed, samples=args.samples)
    print(format_table(rows))
    print(f"\nfigures and summary.json in {args.out}/")
    return 0


def _cmd_roa(args: argparse.Namespace) -> int:
    from agents.loading import load_policy, policy_env_kwargs
    from agents.spec import parse_policy_spec
    from confine_env.analysis.plots import plot_sweep
    from confine_env.analysis.roa import Execution, r50, sweep
    from confine_env.core.scenarios import make_scenario

    spec = parse_policy_spec(args.policy).with_defaults(direction=args.direction, omega=args.omega)
    overrides = {} if args.omega is None else {"omega": args.omega}
    overrides.update(policy_env_kwargs(spec))  # its orbit frequency, or the residual mode a model was trained in
    if args.leader_max_speed is not None:
        overrides["leader_max_speed"] = args.leader_max_speed
    if args.n_followers is not None:
        overrides["n_followers"] = args.n_followers
    if args.n_leaders != 1:
        overrides["n_leaders"] = args.n_leaders
    if args.method is not None:
        overrides["method"] = args.method
    if args.tol is not None:
        overrides.update(rtol=args.tol, atol=args.tol)
    if args.graph != "none":
        from confine_env.core.params import named_graph
        from confine_env.core.scenarios import make_scenario as _make

        n = args.n_followers or _make(args.scenario).n_followers
        overrides.update(graph=named_graph(args.graph, n), consensus_position_gain=args.consensus_gains[0],
                         consensus_velocity_gain=args.consensus_gains[1])
    scenario = make_scenario(args.scenario, **overrides)
    from agents.planning import parse_planner_options

    planner = parse_planner_options(args.planner)
    policy = load_policy(spec, scenario, planner)  # checks the spec and options before any task starts
    radii = args.radius or [0.125]
    if args.ray:
        from baselines.ray_sweep import RoaPlay, distributed_roa

        play = RoaPlay(args.scenario, overrides, args.policy, planner,
                       defaults={"direction": args.direction, "omega": args.omega})
        results = distributed_roa(play, radii, args.samples, args.seed, args.ray, args.ray_address,
                                  progress=not args.no_progress)
    else:
        results = sweep(scenario, policy, radii, samples=args.samples, seed=args.seed,
                        execution=Execution(num_threads=args.threads), progress=not args.no_progress)
    r_half = r50(radii, [r.fraction for r in results]) if len(radii) > 1 else None
    for res in results:
        row = {"radius": res.radius, "samples": res.samples, "fraction": res.fraction,
               "ci_low": res.ci_low, "ci_high": res.ci_high}
        if len(radii) > 1:
            row["r50"] = r_half
        if args.json:
            print(json.dumps(row))
        else:
            print(f"r={res.radius:<8g} confined {res.successes}/{res.samples} = {res.fraction:.3f} "
                  f"[{res.ci_low:.3f}, {res.ci_high:.3f}]")
    if len(radii) > 1 and not args.json:
        print(f"r50 = {r_half}")
    if args.plot:
        plot_sweep(results, args.plot, f"{args.scenario}, {args.policy}, direction {args.direction}", r_half)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from benchmarks.throughput import main as bench_main

    record = ["--record", args.record] if args.record else []
    return bench_main((["--quick"] if args.quick else []) + ["--out", args.out_json] + record) or 0


def _delegate(command: str, argv: list[str]) -> int:
    """``train``, ``evaluate`` and ``benchmark`` own their argument parsers (baselines/train_command.py,
    evaluate.py, benchmark.py)."""
    if command == "train":
        from baselines.train_command import main as sub_main
    elif command == "benchmark":
        from baselines.benchmark import main as sub_main
    else:
        from baselines.evaluate import main as sub_main
    return sub_main(argv)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="confine", description="confinement-control environments and tools")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("reproduce", help="regenerate the paper's Fig. Sims and the confinement table")
    r.add_argument("--out", default="results/reproduce")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--samples", type=int, default=200, help="draws for the P(confined) column (0: skip)")
    r.add_argument("--experiment", default="simulations", choices=["simulations", "pheeno"],
                   help="the paper's Section Simulations, or its robot experiment")
    r.set_defaults(func=_cmd_reproduce)

    a = sub.add_parser("roa", help="estimate the probability of R-confinement from a 4-ball of initial states")
    a.add_argument("--scenario", default="case1")
    a.add_argument("--radius", type=float, action="append", help="ball radius r (repeat for a sweep)")
    a.add_argument("--samples", type=int, default=1000)
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--direction", type=int, default=-1, choices=[1, -1],
                   help="open-loop orbit direction where the policy spec gives none")
    a.add_argument("--omega", type=float, default=None,
                   help="orbit frequency of the scenario and of the open loop (default: the scenario's)")
    a.add_argument("--leader-max-speed", type=float, default=None)
    a.add_argument("--n-followers", type=int, default=None)
    a.add_argument("--n-leaders", type=int, default=1, help="M open-loop leaders phased 2 pi j / M on one orbit")
    a.add_argument("--graph", default="none", choices=["none", "ring", "complete"],
                   help="consensus coupling among followers (the paper's Remark)")
    a.add_argument("--method", default=None, help="the integrator's Runge-Kutta pair (default: the scenario's)")
    a.add_argument("--tol", type=float, default=None, help="the integrator's rtol = atol (default: the scenario's)")
    a.add_argument("--consensus-gains", type=float, nargs=2, default=[1.0, 1.0], metavar=("POSITION", "VELOCITY"))
    a.add_argument("--policy", default="open_loop",
                   help="open_loop[:cw|ccw[:OMEGA]] | zero | random[:SEED] | PATH to an SB3 model | plan:BASE")
    a.add_argument("--planner", action="append", metavar="KEY=VALUE",
                   help="a plan: policy's option (agents.planning.PlannerOptions), repeatable: --planner horizon=6")
    a.add_argument("--json", action="store_true", help="one JSON object per radius")
    a.add_argument("--plot", default=None, help="write the fraction-vs-radius plot to this PNG")
    a.add_argument("--no-progress", action="store_true")
    a.add_argument("--threads", type=int, default=1, help="integrate on this many threads (opt-in)")
    a.add_argument("--ray", type=int, default=0, metavar="CHUNKS",
                   help="split each radius's draws into CHUNKS Ray tasks (the distributed extra; for plan: policies)")
    a.add_argument("--ray-address", default=None, help="Ray cluster address (default: RAY_ADDRESS or local)")
    a.set_defaults(func=_cmd_roa)

    sub.add_parser("train", help="train a leader with SB3 (confine train --help)", add_help=False)
    sub.add_parser("evaluate", help="compare leaders on the same seeds (confine evaluate --help)", add_help=False)
    sub.add_parser("benchmark", help="the benchmark protocol's scorecard of policies (confine benchmark --help)",
                   add_help=False)

    b = sub.add_parser("bench", help="throughput benchmark (benchmarks/throughput.py)")
    b.add_argument("--quick", action="store_true")
    b.add_argument("--out-json", default="results/throughput.json")
    b.add_argument("--record", default=None, help="also write a record (results/records/bench.json) for the docs")
    b.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("train", "evaluate", "benchmark"):
        return _delegate(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
