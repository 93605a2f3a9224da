"""Plots of a training run's curves (``eval.csv``)."""

from __future__ import annotations

import csv


def plot_eval_curve(csv_path: str, png_path: str, *, title: str = "", threshold: float | None = None) -> None:
    """Eval return (mean ± std over episodes, min/max band) against env steps (``step``), from ``eval.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    x = [int(r["step"]) for r in rows]
    mean = [float(r["return_mean"]) for r in rows]
    std = [float(r["return_std"]) for r in rows]
    lo = [float(r["return_min"]) for r in rows]
    hi = [float(r["return_max"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.fill_between(x, lo, hi, alpha=0.15, label="min-max")
    ax.fill_between(x, [m - s for m, s in zip(mean, std, strict=True)], [m + s for m, s in zip(mean, std, strict=True)], alpha=0.3, label="±1 std")
    ax.plot(x, mean, marker="o", label=f"eval return (mean of {rows[0]['episodes'] if rows else '?'} episodes)")
    if threshold is not None:
        ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"{threshold:g}")
    ax.set_xlabel("env steps (env.step calls, as TD-MPC2 and TorchRL count them)")
    ax.set_ylabel("return")
    ax.set_ylim(0, 1000)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)
