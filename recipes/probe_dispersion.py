"""Is the agent's training world at least as dispersed as the field? The backbone's heatmap entropy per channel in
each world of ``worlds``, at the same poses (``draw``), compared with the ``training`` world's (one-sided
Mann-Whitney U, H1: training more dispersed; and two-sided).

    python recipes/probe_dispersion.py [draw.fields=8] [draw.per_field=12] [out=outputs/probe_dispersion]
    python recipes/probe_dispersion.py '+worlds.gap_sparse={scenario: tasks/gap_row.yaml, overrides: {...}}'

Writes ``dispersion.json`` (summaries, comparisons, provenance), ``dispersion.csv`` (one row per world and
channel) and ``dispersion.png`` (the entropy distributions side by side).
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402
from tqdm import tqdm  # noqa: E402

from lecrop_torchrl.envs import load_scenario  # noqa: E402
from lecrop_torchrl.evaluation.dispersion import PoseDraw, compare_to_training, summarise, world_dispersion  # noqa: E402
from lecrop_torchrl.evaluation.report import write_csv  # noqa: E402
from lecrop_torchrl.geometry.keypoints import CHANNELS  # noqa: E402
from lecrop_torchrl.io import write_json_atomic  # noqa: E402
from lecrop_torchrl.provenance import provenance  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _plot(entropy: dict[str, np.ndarray], training: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(entropy)
    fig, axes = plt.subplots(1, len(CHANNELS), figsize=(4.2 * len(CHANNELS), 4.0), sharey=False)
    for j, (ax, c) in enumerate(zip(axes, CHANNELS, strict=True)):
        parts = ax.boxplot([entropy[n][:, j] for n in names], patch_artist=True, showfliers=False)
        for k, box in enumerate(parts["boxes"]):
            box.set_facecolor("tab:orange" if names[k] == training else "tab:green")
        ax.set_xticks(range(1, len(names) + 1), names, rotation=35, ha="right", fontsize=8)
        ax.set_title(c.replace("_", " "))
        ax.set_ylabel("spatial entropy (nats)" if j == 0 else "")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"heatmap dispersion: training world ({training}, orange) against the field's worlds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def probe_dispersion(cfg: DictConfig) -> dict:
    torch.set_num_threads(int(cfg.threads))
    worlds = OmegaConf.to_container(cfg.worlds, resolve=True)
    if cfg.training not in worlds:
        raise SystemExit(f"probe_dispersion: training={cfg.training!r} is not one of worlds {sorted(worlds)}")
    draw = PoseDraw(**OmegaConf.to_container(cfg.draw, resolve=True))
    scenarios = {}
    for name, w in worlds.items():
        if not isinstance(w, dict) or "scenario" not in w:
            raise SystemExit(f"probe_dispersion: worlds.{name} needs a scenario (and optional overrides), got {w!r}")
        try:
            scenarios[name] = load_scenario(ROOT / w["scenario"], **(w.get("overrides") or {}))
        except (ValueError, FileNotFoundError) as err:
            raise SystemExit(f"probe_dispersion: worlds.{name}: {err}") from err
    entropy = {}
    with tqdm(total=len(worlds) * draw.fields * draw.per_field, desc="frames", unit="frame", dynamic_ncols=True) as bar:
        for name, scn in scenarios.items():
            bar.set_postfix_str(name)
            entropy[name] = world_dispersion(scn, perception=cfg.perception, backbone=cfg.backbone, draw=draw,
                                             progress=bar.update)
    train = entropy[cfg.training]
    summary = {n: summarise(e) for n, e in entropy.items()}
    comparisons = {n: compare_to_training(train, e, alpha=float(cfg.alpha)) for n, e in entropy.items() if n != cfg.training}
    verdict = all(v["at_least_as_dispersed"] for comp in comparisons.values() for v in comp.values())
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"training": cfg.training, "training_at_least_as_dispersed_everywhere": verdict,
              "summary": summary, "comparisons": comparisons,
              "test": "Mann-Whitney U per channel: one-sided (H1 training more dispersed) and two-sided",
              "provenance": provenance(OmegaConf.to_container(cfg, resolve=True),
                                       overrides={n: w.get("overrides") or {} for n, w in worlds.items()},
                                       seeds=draw.seed)}
    write_json_atomic(result, out / "dispersion.json")
    blank = dict.fromkeys(next(iter(comparisons.values()))[CHANNELS[0]]) if comparisons else {}
    rows = [{"world": n, "channel": c, **s, **(comparisons[n][c] if n in comparisons else blank)}
            for n, per in summary.items() for c, s in per.items()]
    write_csv(out / "dispersion.csv", rows)
    _plot(entropy, cfg.training, out / "dispersion.png")
    for n, per in summary.items():
        line = "  ".join(f"{c} {s['mean']:.2f} [{s['p10']:.2f}, {s['p90']:.2f}]" for c, s in per.items())
        tag = "" if n == cfg.training else "  " + " ".join(
            f"{c[:4]} {'ok' if v['at_least_as_dispersed'] else 'LESS'} (Δ {v['mean_diff']:+.2f}, p1 {v['p_greater_one_sided']:.3f})"
            for c, v in comparisons[n].items())
        print(f"{n:28s} {line}{tag}")
    print(f"training world at least as dispersed as every field world, every channel: {verdict}; wrote {out}")
    return result


@hydra.main(config_path="config", config_name="probe_dispersion", version_base="1.3")
def main(cfg: DictConfig) -> None:
    probe_dispersion(cfg)


if __name__ == "__main__":
    main()
