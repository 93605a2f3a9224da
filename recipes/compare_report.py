"""Compare two methods inside one ``evaluate.py`` report: gap successes (Fisher's exact test) or collisions per
run (Mann-Whitney U), one or more comparisons per call.

    python recipes/compare_report.py metrics=docs/results/field_calibration/claim_test/metrics.json \
        'tests=[{experiment: gap, a: lecropfollow, b: cfpp, measure: success, alternative: greater}]' out=...

``alternative``: ``greater`` (one-sided: A's successes, or A's collisions, are the larger), ``less`` or
``two-sided``; say which before the runs. Writes each comparison's per-run values, its test, the input file's
sha256 and what made it to ``out``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.evaluation.stats import compare_in_report
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="compare_report", version_base="1.3")
def main(cfg: DictConfig) -> None:
    if not cfg.tests:
        raise SystemExit("compare_report: no comparisons given (tests=[{experiment, a, b, measure, alternative}])")
    results = []
    for i, t in enumerate(cfg.tests):
        try:
            r = compare_in_report(cfg.metrics, experiment=t.experiment, a=t.a, b=t.b, measure=t.measure,
                                  alternative=t.alternative)
        except (ValueError, AttributeError) as err:
            raise SystemExit(f"compare_report: tests[{i}]: {err}") from err
        k = r["test"]
        print(f"{t.experiment} {t.measure}: {t.a} against {t.b}: {k['sidedness']} {k['test']} p = {k['p_value']:.4f} "
              f"({k['hypothesis']})")
        results.append(r)
    out = {"comparisons": results, "provenance": provenance(OmegaConf.to_container(cfg, resolve=True))}
    if cfg.out:
        write_json_atomic(out, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
