"""Ship a trained agent: weights (no optimiser, no buffer) + a manifest, under ``checkpoints/lecropfollow/``.

    python recipes/ship_agent.py run=outputs/train_agent/lecropfollow-s1 [out=checkpoints/lecropfollow]
        [checkpoint=best.pt] [nav=outputs/eval/gap_row/summary.json ...] [probe=<probe_value.py / probe_termination.py json> ...]

``run`` is a ``recipes/train_agent.py`` output folder (its ``checkpoint.pt`` is read, or ``checkpoint=best.pt``:
the weights of the best training-world evaluation, written with ``keep_best=true``). The manifest is written by
:func:`lecrop_torchrl.training.shipping.ship_agent`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.training.shipping import ship_agent


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("args", nargs="*", help="run=<train folder> out=<ship folder> checkpoint=<file> nav=<summary.json> probe=<probe json> ...")
    opts = {"out": str(AGENT_CHECKPOINT.parent)}
    nav: list[Path] = []
    probes: list[Path] = []
    for item in parser.parse_args(argv).args:
        key, _, value = item.partition("=")
        if key == "nav":
            nav.append(Path(value))
        elif key == "probe":
            probes.append(Path(value))
        elif key in ("run", "out", "checkpoint"):
            opts[key] = value
        else:
            raise SystemExit(f"ship_agent: unknown option {key!r} (run=, out=, checkpoint=, nav=, probe=)")
    if "run" not in opts:
        raise SystemExit("ship_agent: run=<recipes/train_agent.py output folder> is required")
    try:
        manifest = ship_agent(Path(opts["run"]), Path(opts["out"]), nav, opts.get("checkpoint", "checkpoint.pt"),
                              probes)
    except ValueError as err:
        raise SystemExit(f"ship_agent: {err}") from None
    print(json.dumps({k: manifest[k] for k in ("weights", "size_bytes", "env_steps", "wall_clock_s", "commit")}))


if __name__ == "__main__":
    main()
