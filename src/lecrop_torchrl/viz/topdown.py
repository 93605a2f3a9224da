"""Top-down matplotlib views of a field: rows, gaps, start pose, driven paths and collisions."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lecrop_torchrl.envs.field import Field
from lecrop_torchrl.envs.scenario import Scenario


def plot_field(ax, scenario: Scenario, field: Field, *, lane: int | None = None, direction: int = 1):
    """Draw plants (coloured dots), gaps (shaded) and the start arrow on ``ax`` in world coordinates."""
    ax.scatter(field.x, field.y, s=4, c=np.clip(field.rgba[:, :3], 0, 1), marker="o", linewidths=0)
    for row, x0, x1 in field.gaps:
        y = scenario.row_y(row)
        ax.fill_between([x0, x1], y - 0.12, y + 0.12, color="orange", alpha=0.35, lw=0)
    lane = scenario.start_lane if lane is None else lane
    y = scenario.lane_center(lane)
    x = 0.3 if direction > 0 else scenario.row_length - 0.3
    heading = math.radians(np.mean(scenario.start["heading"])) + (0 if direction > 0 else math.pi)
    ax.annotate("", xy=(x + 1.2 * math.cos(heading), y + 1.2 * math.sin(heading)), xytext=(x, y),
                arrowprops=dict(arrowstyle="->", color="k", lw=1.5))
    ax.set_xlabel("x along the row [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("auto")


def plot_topdown(scenario: Scenario, field: Field, path_png, *, lane=None, direction=1, runs=None, title=None):
    """Save a top-down PNG of the field; ``runs`` is a list of (path [T,2], failures [{x_world, y}], label)."""
    rows_y = [scenario.row_y(r) for r in sorted(set(field.row.tolist()))]
    fig, ax = plt.subplots(figsize=(max(6.0, min(scenario.row_length / 3.0, 20.0)), 3.2))
    plot_field(ax, scenario, field, lane=lane, direction=direction)
    for i, (path, fails, label) in enumerate(runs or []):
        if len(path):
            ax.plot(path[:, 0], path[:, 1], lw=1.0, color=f"C{i % 10}", label=label)
        for fx, fy in fails:
            ax.plot(fx, fy, "x", color="red", ms=7, mew=2)
    ax.set_ylim(min(rows_y) - 0.4, max(rows_y) + 0.4)
    ax.set_xlim(-1, scenario.row_length + 1)
    ax.set_title(title or f"{scenario.name} ({scenario.stage}) - gaps shaded, collisions x")
    if runs:
        ax.legend(loc="upper right", fontsize=7, ncol=min(len(runs), 5))
    fig.tight_layout()
    fig.savefig(path_png, dpi=120)
    plt.close(fig)
    return path_png
