"""Success rate per method against a swept scenario value, from several ``evaluate.py`` output folders.

    python recipes/plot_sweep.py 'points=[[0.0, outputs/gap], [0.5, outputs/gap_p05]]' 'methods=[cfpp,lecropfollow]' \\
        xlabel="right-row missing-plant probability in the gap" out=outputs/sweep

Writes ``<out>.csv`` and ``<out>.png`` (95 % Clopper-Pearson intervals).
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from lecrop_torchrl.evaluation.report import LABELS, plot_sweep


@hydra.main(config_path="config", config_name="plot_sweep", version_base="1.3")
def main(cfg: DictConfig) -> None:
    if not cfg.points:
        raise SystemExit("plot_sweep: points=[[value, out_dir], ...] is empty")
    methods = None if cfg.methods is None else list(cfg.methods)
    rows = plot_sweep([(float(v), d) for v, d in cfg.points], cfg.out, xlabel=cfg.xlabel, experiment=cfg.experiment,
                      methods=methods)
    for r in rows:
        print(f"{r['value']:>6g}  {LABELS.get(r['method'], r['method']):<20} {r['successes']:>3}/{r['runs']:<3}"
              f" [{r['ci_low']:.2f}, {r['ci_high']:.2f}]")
    print(f"wrote {cfg.out}.csv and {cfg.out}.png")


if __name__ == "__main__":
    main()
