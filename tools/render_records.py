"""Render the docs' result tables from the recorded runs in ``results/records/``.

A page marks a table with ``<!-- record:NAME -->`` (or ``<!-- record:NAME:VIEW -->`` for one of
several views of a record) and ``<!-- /record -->``; what lies between is rendered from
``results/records/NAME.json``, never typed by hand.

    python tools/render_records.py           # rewrite the marked tables of every page
    python tools/render_records.py --check   # exit 1, naming each table that differs from its record

``tests/test_records.py`` runs the check, so a page that no longer says what its record says fails CI.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script from anywhere: benchmarks/ is importable
RECORDS = ROOT / "results" / "records"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_BLOCK = re.compile(r"(<!-- record:(?P<name>[\w.-]+)(?::(?P<view>\w+))? -->\n)(?P<body>.*?)(<!-- /record -->)", re.S)


def _interval(value: float | None, ci: list[float] | None = None, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    return f"{value:.{digits}f}" + ("" if ci is None else f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]")


def _improvement(metric: dict) -> str:
    return _interval(metric["probability_of_improvement"], metric["probability_of_improvement_ci"], 2)


def _recorded_by(record: dict, detail: str = "") -> str:
    """Where a table comes from: the command and the commit (the record also holds the date and the
    processor; the pages carry neither)."""
    changes = " with uncommitted changes" if record.get("uncommitted_changes") else ""
    return f"Recorded by `{record['command']}`{detail} at commit `{(record['commit'] or '?')[:10]}`{changes}."


def _updates(record: dict) -> str:
    """The rows that later runs (``confine benchmark --update``) replaced or added, and their runs."""
    labels = {row["spec"]: row["label"] for row in record["rows"]}
    return "".join(f" The {', '.join(f'`{labels[spec]}`' for spec in update['specs'])} row: "
                   + _recorded_by(update)[0].lower() + _recorded_by(update)[1:] for update in record.get("updates", []))


def _r50(scored: dict, protocol: dict) -> str:
    """A run's r50, or where the sweep left it: below its smallest radius (counted as 0 in the
    aggregates) or beyond its largest."""
    if scored["r50"] is not None:
        return _interval(scored["r50"])
    radii = protocol["radii"]
    return f"< {min(radii):g} (counted as 0)" if scored["roa_fractions"][0] < 0.5 else f"> {max(radii):g}"


def _with_leaders(record: dict) -> str:
    m = record.get("n_leaders", 1)
    return f" with {m} leaders" if m > 1 else ""


def render_multi_seed(record: dict, view: str | None = None) -> str:
    """The per-seed rows, rliable's aggregates, the shipped model and the baseline."""
    agg, seeds = record["aggregate"], record["per_seed"]
    if view is not None:
        raise ValueError(f"a multi-seed record has one view, the full table, not {view!r}")
    p = record["protocol"]
    lines = ["| | held-out success (95% CI) | r50 |", "|---|---|---|"]
    for s in seeds:
        lines.append(f"| seed {s['seed']} | {_interval(s['success'], s['success_ci'])} | {_r50(s, p)} |")
    n = len(seeds)
    lines += [f"| **IQM over {n} seeds** (stratified bootstrap 95% CI) | "
              f"**{_interval(agg['success']['iqm'], agg['success']['iqm_ci'])}** | "
              f"**{_interval(agg['r50']['iqm'], agg['r50']['iqm_ci'])}** |",
              f"| mean over {n} seeds (95% CI) | {_interval(agg['success']['mean'], agg['success']['mean_ci'])} | "
              f"{_interval(agg['r50']['mean'], agg['r50']['mean_ci'])} |",
              f"| P(a seed beats the baseline) (95% CI) | {_improvement(agg['success'])} | "
              f"{_improvement(agg['r50'])} |",
              f"| shipped `{Path(record['shipped']['spec']).name}` | "
              f"{_interval(record['shipped']['success'], record['shipped']['success_ci'])} | "
              f"{_interval(record['shipped']['r50'])} |",
              f"| baseline `{record['baseline']['spec']}` | "
              f"{_interval(record['baseline']['success'], record['baseline']['success_ci'])} | "
              f"{_interval(record['baseline']['r50'])} |",
              "",
              f"Success: {p['episodes']} Case 1 episodes{_with_leaders(record)} from the 0.125 ball (env seeds "
              f"{p['episode_seed']}.."
              f"{p['episode_seed'] + p['episodes'] - 1}); r50: {p['roa_samples']} draws per radius (seed "
              f"{p['roa_seed']:,}). " + _recorded_by(record)]
    return "\n".join(lines) + "\n"


def render_work_precision(record: dict, view: str | None = None) -> str:
    """Every row of the work-precision run, then the peer closest to us per workload."""
    z = record["sizes"]
    lines = ["| workload | solver | rtol = atol | us per lane-interval | max error over one interval | "
             "max trajectory deviation |", "|---|---|---|---|---|---|"]
    for r in record["rows"]:
        if r["note"]:
            lines.append(f"| {r['workload']} | {r['solver']} | | | | {r['note']} |")
            continue
        lines.append(f"| {r['workload']} | {r['solver']} | {r['tol']:g} | {r['us_per_lane_interval']:.3g} | "
                     f"{r['interval_error']:.1e} | {r['trajectory_error']:.1e} |")
    lines += ["", "| workload | the peer closest to us (its interval error) | its time over ours at that error |",
              "|---|---|---|"]
    for name, c in record["closest_peer"].items():
        q = c["peer"]
        lines.append(f"| {name} | {q['solver']} at {q['tol']:g} ({q['interval_error']:.1e}) | {c['ratio']:.1f} |")
    lines += ["", f"Time: {z['lanes']} lanes over {z['time_intervals']} intervals, one thread; errors: "
              f"{z['error_lanes']} lanes over {z['error_intervals']} intervals against scipy's DOP853 at rtol = 1e-13, "
              "atol = 1e-15. " + _recorded_by(record, f" ({record['wall_s'] / 60:.1f} min on {record['cores']} cores)")]
    return "\n".join(lines) + "\n"


def render_bench(record: dict, view: str | None = None) -> str:
    """``confine bench``'s summary (the README's speed table), or with view ``tables`` its full tables."""
    from benchmarks.throughput import summary, table

    results = dict(record["results"])
    results["cartpole_vector"] = {int(k): v for k, v in results["cartpole_vector"].items()}  # JSON keys are str
    if view not in (None, "summary", "tables"):
        raise ValueError(f"record bench has the views summary and tables, not {view!r}")
    text = table(results, processor=False) if view == "tables" else summary(results)
    return text + "\n\n" + _recorded_by(record, ", one thread") + "\n"


def render_accuracy(record: dict, view: str | None = None) -> str:
    """``benchmarks.accuracy``'s table."""
    from benchmarks.accuracy import table

    return table(record["rows"]) + "\n\n" + _recorded_by(record) + "\n"


def render_evaluate(record: dict, view: str | None = None) -> str:
    """``confine evaluate``'s table, with the episodes it played."""
    from baselines.evaluate import Metrics, format_table

    rows = [Metrics(**row) for row in record["results"]]
    seed, n = record["seed"], record["episodes"]
    return (format_table(rows) + "\n\n" + f"{record['scenario']}, {n} episodes per policy (env seeds {seed}.."
            f"{seed + n - 1}). " + _recorded_by(record) + "\n")


def render_suite(record: dict, view: str | None = None) -> str:
    """``confine evaluate --suite``'s table: success per variant and policy, on the same episodes."""
    from baselines.generalization import SuiteRow, format_suite_table

    rows = [SuiteRow(**row) for row in record["rows"]]
    seed, n = record["seed"], record["episodes"]
    return (format_suite_table(rows) + "\n\n" + f"{n} episodes per variant and policy (env seeds {seed}.."
            f"{seed + n - 1}); n/a: the policy cannot read the variant's observation. " + _recorded_by(record) + "\n")


def render_leaderboard(record: dict, view: str | None = None) -> str:
    """``confine benchmark``'s scorecard of every leader, then, for the learned ones trained over
    several seeds, the IQM of their seeds beside the shipped model (from the ``seeds_`` records);
    view ``scorecard``: the scorecard alone."""
    from baselines.benchmark import format_scorecard

    p = record["protocol"]
    lines = [format_scorecard(record["rows"]), "",
             f"Success: {p['episodes']} episodes from the scenario's ball (0.125 in Case 1, 0.5 in Case 2; env seeds "
             f"{p['episode_seed']}.."
             f"{p['episode_seed'] + p['episodes'] - 1}); r50: {p['roa_samples']} draws per radius (seed "
             f"{p['roa_seed']:,}). " + _recorded_by(record) + _updates(record)]
    if view not in (None, "scorecard"):
        raise ValueError(f"record leaderboard has the views scorecard and the full page, not {view!r}")
    seeds = sorted(RECORDS.glob("seeds_*.json"))
    if seeds and view is None:
        lines += ["", "| learned leader | Case 1 success: IQM over training seeds (95% CI) | r50: IQM (95% CI) | "
                  "shipped model: success, r50 | training seeds |", "|---|---|---|---|---|"]
        for path in seeds:
            r = json.loads(path.read_text())
            agg = r["aggregate"]
            lines.append(f"| `{r['model']}` | {_interval(agg['success']['iqm'], agg['success']['iqm_ci'])} | "
                         f"{_interval(agg['r50']['iqm'], agg['r50']['iqm_ci'])} | "
                         f"{_interval(r['shipped']['success'])}, {_interval(r['shipped']['r50'])} | "
                         f"{', '.join(str(s['seed']) for s in r['per_seed'])} |")
    return "\n".join(lines) + "\n"


def render_fault_injection(record: dict, view: str | None = None) -> str:
    """One row per command: its kills and starts, and what the comparisons found."""
    if view is not None:
        raise ValueError(f"record fault_injection has one view, the full table, not {view!r}")
    lines = ["| command | uninterrupted (s) | kills | of them with finished work on disk | starts | attempts | "
             "outputs equal to the uninterrupted run's | finished work lost or altered | failed starts |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in record["commands"].items():
        attempts = r["attempts"]
        equal = ", ".join("yes" if not a["differences"] else f"no ({len(a['differences'])} differ)" for a in attempts)
        lost = sum(len(a["lost_or_altered"]) for a in attempts)
        failed = sum(len(a["failed_starts"]) for a in attempts)
        after_work = sum(n > 0 for a in attempts for n in a["complete_at_kill"])
        lines.append(f"| {name} | {r['uninterrupted_wall_s']:.1f} | {r['kills']} | {after_work} | "
                     f"{sum(a['starts'] for a in attempts)} | {len(attempts)} | {equal} | {lost} | {failed} |")
    verdict = "no problem" if not record["problems"] else f"{len(record['problems'])} problems"
    return "\n".join(lines + ["", f"{verdict.capitalize()} found. " + _recorded_by(record)]) + "\n"


def render_soak(record: dict, view: str | None = None) -> str:
    """One row per configuration and adversarial leader, then the totals and the wall time."""
    if view is not None:
        raise ValueError(f"record soak has one view, the full table, not {view!r}")
    lines = ["| leaders | followers | alpha | keep-out filter | adversary | lane-steps | episodes | integration "
             "failures | non-finite | outside the space | max substeps | RSS (MB) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in record["runs"]:
        c = r["config"]
        lines.append(f"| {c['n_leaders']} | {c['n_followers']} | {c['alpha']:g} | "
                     f"{'off' if c['keepout_filter'] is None else c['keepout_filter']} | {r['leader']} | "
                     f"{r['lane_steps']:,} | {r['episodes']:,} | {r['integration_failed']} | {r['non_finite']} | "
                     f"{r['outside_space']} | {r['max_substeps']:,} | {min(r['rss_mb'])}-{max(r['rss_mb'])} |")
    t = record["total"]
    lines += ["", f"In all: {t['lane_steps']:,} lane-steps, {t['episodes']:,} episodes, {t['integration_failed']} "
              f"integration failures, {t['non_finite']} non-finite values, {t['outside_space']} observations "
              f"outside the space, in {record['wall_s'] / 60:.1f} min on {record['workers']} workers. "
              + _recorded_by(record)]
    return "\n".join(lines) + "\n"


def render_curves(record: dict, view: str | None = None) -> str:
    """The learning curves' ends: per method and seed, its env steps, its last training episodes'
    length as a fraction of the horizon and, where logged, its last selection success."""
    if view is not None:
        raise ValueError(f"record curves has one view, the full table, not {view!r}")
    lines = ["| method | seed | env steps | last training episodes / horizon | last selection success |",
             "|---|---|---|---|---|"]
    for method in record["methods"].values():
        for seed, c in sorted(method["seeds"].items(), key=lambda item: int(item[0])):
            selection = f"{c['selection_success'][-1]:.3f}" if c.get("selection_success") else "n/a"
            lines.append(f"| {method['label']} | {seed} | {c['env_steps'][-1]:,} | {c['train_fraction'][-1]:.3f} | "
                         f"{selection} |")
    return "\n".join(lines + ["", _recorded_by(record)]) + "\n"


RENDERERS = {"leaderboard": render_leaderboard, "fault_injection": render_fault_injection, "soak": render_soak,
             "accuracy": render_accuracy, "seeds_": render_multi_seed, "work_precision": render_work_precision,
             "bench": render_bench, "evaluate": render_evaluate, "curves_": render_curves, "suite_": render_suite}


def render(name: str, view: str | None = None) -> str:
    path = RECORDS / f"{name}.json"
    if not path.exists():
        raise FileNotFoundError(f"a page marks record {name!r}, but {path} does not exist")
    record = json.loads(path.read_text())
    for prefix, renderer in RENDERERS.items():
        if name.startswith(prefix):
            return renderer(record, view)
    raise ValueError(f"no renderer for record {name!r} (known prefixes: {sorted(RENDERERS)})")


def rendered(text: str) -> str:
    """``text`` with every marked table rendered from its record."""
    return _BLOCK.sub(lambda m: m.group(1) + render(m.group("name"), m.group("view")) + m.group(5), text)


def differences(pages: list[Path] = PAGES) -> list[str]:
    """The marked tables that differ from their records, as ``page: record NAME``."""
    out = []
    for page in pages:
        text = page.read_text()
        for m in _BLOCK.finditer(text):
            if m.group("body") != render(m.group("name"), m.group("view")):
                out.append(f"{page.relative_to(ROOT)}: record {m.group('name')}")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="report differences instead of rewriting")
    args = p.parse_args(argv)
    if args.check:
        diff = differences()
        for line in diff:
            print(f"differs from its record: {line}", file=sys.stderr)
        return 1 if diff else 0
    for page in PAGES:
        text = page.read_text()
        new = rendered(text)
        if new != text:
            page.write_text(new)
            print(f"rendered {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
