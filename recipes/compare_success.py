"""Compare two methods' gap successes from their ``navigate.py`` summaries with Fisher's exact test.

    python recipes/compare_success.py 'a=[outputs/l3/summary.json]' 'b=[outputs/cfpp/summary.json]' \
        alternative=greater out=outputs/l3_vs_cfpp.json

A run succeeds when it has no collision. ``alternative``: ``greater`` (one-sided, A succeeds more often than B),
``less`` or ``two-sided``; say which before the runs. Writes the counts, the inputs (with their sha256), the test
and what made it to ``out``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.evaluation.stats import compare_success
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="compare_success", version_base="1.3")
def main(cfg: DictConfig) -> None:
    try:
        result = compare_success(list(cfg.a), list(cfg.b), alternative=cfg.alternative)
    except ValueError as err:
        raise SystemExit(f"compare_success: {err}") from err
    result["provenance"] = provenance(OmegaConf.to_container(cfg, resolve=True))
    t, a, b = result["test"], result["a"], result["b"]
    print(f"{a['method']} {a['successes']} / {a['runs']} against {b['method']} {b['successes']} / {b['runs']}: "
          f"{t['sidedness']} Fisher exact p = {t['p_value']:.4f} ({t['hypothesis']}; odds ratio {t['odds_ratio']:.2f})")
    if cfg.out:
        write_json_atomic(result, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
