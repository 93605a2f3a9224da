"""Plots of a training run's curves (``eval.csv``): the eval return, and all curves together (``curves.png``)."""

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


#: the panels of :func:`plot_training_curves`: (title, [(column of eval.csv, label)], y-limits or None)
CURVE_PANELS = [
    ("return", [("return_mean", "eval"), ("train_return", "train episodes")], None),
    ("episode length (env steps)", [("length_mean", "eval"), ("train_length", "train episodes")], None),
    ("episodes ended by a termination (crop_row: collision)",
     [("terminated", "eval"), ("train_terminated", "train episodes")], (-0.05, 1.05)),
    ("value and termination head (eval steps)",
     [("q_return_corr", "corr(Q, discounted return)"), ("term_recall", "termination recall"),
      ("term_false_pos", "termination false positives")], (-1.05, 1.05)),
]


def plot_training_curves(rows: list[dict], png_path, *, title: str = "") -> None:
    """The training run's curves from ``eval.csv``'s rows (:data:`~.loop.EVAL_FIELDS`), one panel per
    :data:`CURVE_PANELS` entry, against env steps; written atomically to ``png_path``."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lecrop_torchrl.io import atomic_path

    x = [int(r["step"]) for r in rows]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), dpi=100, sharex=True)
    for ax, (name, series, ylim) in zip(axes.flat, CURVE_PANELS, strict=True):
        for key, label in series:
            y = [float(r.get(key, math.nan)) for r in rows]
            if not all(math.isnan(v) for v in y):
                ax.plot(x, y, marker="o", ms=3, label=label)
        ax.set_title(name, fontsize=9)
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("env steps")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(png_path, suffix=".tmp.png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)
