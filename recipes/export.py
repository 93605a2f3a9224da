"""Export the backbone and the agent's networks to ONNX, with a manifest (``lecrop_torchrl.deploy.export``).

    python recipes/export.py out=outputs/onnx
    python recipes/export.py agent=outputs/agent/agent.pt backbone=checkpoints/rowfollownet out=outputs/onnx_mine

Then ``Controller(runtime="onnx", onnx_dir=<out>)`` or ``recipes/replay_bag.py runtime=onnx onnx_dir=<out>``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from lecrop_torchrl.deploy.export import export_onnx
from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="export", version_base="1.3")
def main(cfg: DictConfig) -> None:
    manifest = export_onnx(cfg.out, backbone=cfg.backbone or BACKBONE_DIR, agent=cfg.agent or AGENT_CHECKPOINT,
                           opset=int(cfg.opset), provenance=provenance(cfg))
    print(f"wrote {manifest}")


if __name__ == "__main__":
    main()
