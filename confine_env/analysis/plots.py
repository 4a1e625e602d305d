"""Figures of the analysis results (matplotlib, imported only when a figure is drawn)."""

from __future__ import annotations

from collections.abc import Sequence

from confine_env.analysis.roa import RoaResult

__all__ = ["plot_sweep"]


def plot_sweep(results: Sequence[RoaResult], path: str, title: str = "", r50_value: float | None = None) -> None:
    """Success fraction against radius with Wilson 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = [x.radius for x in results]
    f = [x.fraction for x in results]
    err = [[x.fraction - x.ci_low for x in results], [x.ci_high - x.fraction for x in results]]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(r, f, yerr=err, marker="o", capsize=3)
    ax.axhline(0.5, color="gray", lw=0.8, ls=":")
    if r50_value is not None:
        ax.axvline(r50_value, color="C3", lw=1, ls="--", label=f"r50 = {r50_value:.3f}")
        ax.legend()
    ax.set_xlabel("initial-state ball radius r")
    ax.set_ylabel("P(R-confined over horizon)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
