"""ONNX export of the RowFollowNet backbone and the TD-MPC2 agent's networks, with a manifest.

One ``.onnx`` file per network the robot-side controller calls:

========================  ==================================================  ==============================
file                      inputs                                              outputs
========================  ==================================================  ==============================
``backbone.onnx``         ``image`` [B, 3, h, w] (normalised, see manifest)   ``heatmap`` [B, 3, 56, 80]
``encoder.onnx``          ``observation`` [B, 13442]                          ``latent`` [B, L]
``dynamics.onnx``         ``latent`` [B, L], ``action`` [B, A]                ``next_latent`` [B, L]
``reward.onnx``           ``latent``, ``action``                              ``reward`` [B, 1] (decoded)
``termination.onnx``      ``latent``                                          ``logit`` [B, 1] (episodic only)
``pi.onnx``               ``latent``                                          ``mean``, ``std`` [B, A]
``q<i>.onnx``             ``latent``, ``action``                              ``value`` [B, 1] (decoded)
``step.onnx``             ``latent``, ``action``                              ``next_latent``, ``reward``,
                                                                              ``logit`` (d, r, c in one graph)
========================  ==================================================  ==============================

The batch dimension ``B`` is dynamic. The networks are re-expressed with plain operators before tracing:
the training-time :class:`~lecrop_torchrl.world_model.layers.FastMish` (in-place ops, a custom autograd
function) becomes the same closed form ``x − 2x / (eˣ(eˣ + 2) + 2)`` out of place, dropout (the identity when
planning) is dropped, SimNorm is a reshape + softmax, the two-hot decoding of reward and Q is part of the
graph. Each Q member is its own file (the ensemble's ``vmap`` does not trace; the planner evaluates two
random members per call, so a stacked graph would compute 2.5× the work). What stays outside the graphs is
the randomness (π's Gaussian noise, the choice of Q members, MPPI's samples) and the squashing ``tanh``, so
that the controller's MPPI loop draws exactly what the torch planner draws.

The manifest (``manifest.json``) lists the source checkpoints with their sha256, the opset, every file's
input / output names and shapes, the backbone's pre-processing, the agent's signature (config, sizes) and
the provenance of the export.
"""

from __future__ import annotations

import copy
import hashlib
import warnings
from pathlib import Path
from typing import Any

import torch
from torch import nn

from lecrop_torchrl.io import atomic_path, write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE
from lecrop_torchrl.perception.backbone import IMAGENET_MEAN, IMAGENET_STD, RowFollowNet, load_backbone
from lecrop_torchrl.world_model.agent import TdMpc2Agent
from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint
from lecrop_torchrl.world_model.layers import FastMish
from lecrop_torchrl.world_model.math import SimNorm

__all__ = ["DEFAULT_OPSET", "MANIFEST", "ExportError", "export_onnx", "plain_networks", "sha256"]

DEFAULT_OPSET = 17  # LayerNormalization is an ONNX op from 17
MANIFEST = "manifest.json"
FORMAT = "lecrop_torchrl.onnx/1"


class ExportError(RuntimeError):
    """The networks could not be exported (or a written graph fails its check)."""


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ------------------------------------------------------------------ plain-operator networks
class PlainMish(nn.Module):
    """Mish as :class:`~lecrop_torchrl.world_model.layers.FastMish` computes it, out of place (traceable)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e = torch.exp(torch.clamp(x, max=20.0))
        return x - 2.0 * x / (e * (e + 2.0) + 2.0)


class PlainSimNorm(nn.Module):
    """Softmax over consecutive groups of ``dim`` features (SimNorm) as reshape + softmax."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = int(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape
        return torch.softmax(x.reshape(*shape[:-1], -1, self.dim), dim=-1).reshape(shape)


def _plain(layers: list[tuple[str, nn.Module]], param=None) -> nn.Sequential:
    """A ``make_mlp`` stack with plain operators; ``param(name, kind)`` overrides a layer's weight / bias."""
    out = []
    for name, layer in layers:
        if isinstance(layer, nn.Dropout):
            continue  # the identity when planning
        if isinstance(layer, nn.Linear | nn.LayerNorm):
            new = copy.deepcopy(layer) if param is None else _with_params(layer, name, param)
            out.append(new)
        elif isinstance(layer, FastMish | nn.Mish):
            out.append(PlainMish())
        elif isinstance(layer, SimNorm):
            out.append(PlainSimNorm(layer.dim))
        else:
            raise ExportError(f"ONNX export: unsupported layer {layer!r} (make_mlp stacks only)")
    return nn.Sequential(*out).eval()


def _with_params(layer: nn.Module, name: str, param) -> nn.Module:
    if isinstance(layer, nn.Linear):
        w = param(name, "weight")
        new = nn.Linear(w.shape[1], w.shape[0])
    else:
        new = nn.LayerNorm(layer.normalized_shape, eps=layer.eps)
    with torch.no_grad():
        new.weight.copy_(param(name, "weight"))
        new.bias.copy_(param(name, "bias"))
    return new


def _sequential(net: nn.Module, what: str) -> nn.Sequential:
    if not isinstance(net, nn.Sequential):
        raise ExportError(f"ONNX export: the {what} network is a {type(net).__name__}, not a make_mlp stack")
    return _plain(list(net.named_children()))


class _Decoded(nn.Module):
    """``(latent, action) -> symexp(softmax(logits) · support)``: TD-MPC2's two-hot decoding in the graph."""

    def __init__(self, net: nn.Sequential, vmin: float, vmax: float, num_bins: int) -> None:
        super().__init__()
        self.net = net
        self.register_buffer("support", torch.linspace(vmin, vmax, num_bins))

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        logits = self.net(torch.cat([latent, action], dim=-1))
        value = (torch.softmax(logits, dim=-1) * self.support).sum(-1, keepdim=True)
        return torch.sign(value) * (torch.exp(torch.abs(value)) - 1.0)


class _Dynamics(nn.Module):
    def __init__(self, net: nn.Sequential) -> None:
        super().__init__()
        self.net = net

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([latent, action], dim=-1))


class _Policy(nn.Module):
    """``latent -> (mean, std)`` of π's Gaussian before the tanh squashing (TorchRL's bounded log-std)."""

    def __init__(self, net: nn.Sequential, log_std_min: float, log_std_dif: float) -> None:
        super().__init__()
        self.net, self.low, self.dif = net, float(log_std_min), float(log_std_dif)

    def forward(self, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, raw = self.net(latent).chunk(2, dim=-1)
        return mean, torch.exp(self.low + 0.5 * self.dif * (torch.tanh(raw) + 1.0))


class _Backbone(nn.Module):
    """Normalised image -> per-channel spatial softmax (RowFollowNet's forward after its pre-processing)."""

    def __init__(self, model: RowFollowNet) -> None:
        super().__init__()
        self.model = model

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        logits = self.model.logits(image)
        return logits.flatten(-2).softmax(-1).view_as(logits)


class _Step(nn.Module):
    """One imagined step in one graph: ``(latent, action) -> (next_latent, reward, termination logit of next_latent)``.

    The planner's inner loop calls d, r and c on the same inputs in a row; one onnxruntime call instead of three
    shares the concatenated input and saves two calls' overhead per step. Without a termination head the logit
    output is a constant −1 (never ended)."""

    def __init__(self, dynamics: _Dynamics, reward: _Decoded, termination: nn.Sequential | None) -> None:
        super().__init__()
        self.dyn, self.rew, self.term = dynamics.net, reward, termination

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        z_next = self.dyn(torch.cat([latent, action], dim=-1))
        reward = self.rew(latent, action)
        logit = self.term(z_next) if self.term is not None else -torch.ones_like(reward)
        return z_next, reward, logit


def plain_networks(agent: TdMpc2Agent) -> dict[str, nn.Module]:
    """The agent's networks as plain-operator modules (what is exported), by file stem."""
    q = agent.q_ensemble
    vmin, vmax, bins = q.vmin, q.vmax, q.num_bins
    prior = agent.policy_prior.module
    nets: dict[str, nn.Module] = {
        "encoder": _sequential(agent.encoder, "encoder"),
        "dynamics": _Dynamics(_sequential(agent.world_model.dynamics.module, "dynamics")),
        "reward": _Decoded(_sequential(agent.world_model.reward_head.module, "reward"), vmin, vmax, bins),
        "pi": _Policy(_sequential(prior.network, "policy"), float(prior.log_std_min), float(prior.log_std_dif)),
    }
    if agent.termination is not None:
        nets["termination"] = _sequential(agent.termination.module, "termination")
    params, template = q._source("detached")
    children = list(template.named_children())
    for m in range(q.num_q):
        member = _plain(children, lambda name, kind, m=m: params[name, kind][m])
        nets[f"q{m}"] = _Decoded(member, vmin, vmax, bins)
    nets["step"] = _Step(nets["dynamics"], nets["reward"], nets.get("termination"))
    return {k: v.eval() for k, v in nets.items()}


# ------------------------------------------------------------------ export
def _export(module: nn.Module, args: tuple[torch.Tensor, ...], path: Path, inputs: list[str], outputs: list[str],
            opset: int) -> dict[str, Any]:
    """Trace ``module`` on ``args`` into ``path`` (atomically) with a dynamic batch dimension; its manifest entry."""
    import onnx

    axes = {name: {0: "batch"} for name in inputs + outputs}
    with atomic_path(path, suffix=".onnx") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript-based exporter announces its deprecation
        torch.onnx.export(module, args, str(tmp), input_names=inputs, output_names=outputs, opset_version=opset,
                          dynamic_axes=axes, dynamo=False, do_constant_folding=True)
        try:
            onnx.checker.check_model(str(tmp))
        except Exception as err:  # noqa: BLE001 - any checker failure means the graph is unusable
            raise ExportError(f"ONNX export of {path.name} failed its check: {err}") from None
    with torch.no_grad():
        outs = module(*args)
    outs = outs if isinstance(outs, tuple) else (outs,)
    return {
        "file": path.name,
        "sha256": sha256(path),
        "inputs": {n: ["batch", *a.shape[1:]] for n, a in zip(inputs, args, strict=True)},
        "outputs": {n: ["batch", *o.shape[1:]] for n, o in zip(outputs, outs, strict=True)},
    }


def export_onnx(out_dir: str | Path, *, backbone: str | Path = BACKBONE_DIR, agent: str | Path = AGENT_CHECKPOINT,
                opset: int = DEFAULT_OPSET, provenance: dict[str, Any] | None = None) -> Path:
    """Write the backbone's and the agent's ONNX files and ``manifest.json`` into ``out_dir``; returns the manifest.

    Every file is written to a temporary name and moved into place; the manifest is written last, so a
    folder with a manifest holds every file it lists. ``provenance`` (e.g.
    :func:`lecrop_torchrl.provenance.provenance` of the recipe's config) is recorded in the manifest.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    backbone_dir = Path(backbone)
    backbone_file = backbone_dir / "model.pt" if backbone_dir.is_dir() else backbone_dir
    model = load_backbone(backbone_file)
    agent_path = Path(agent)
    tdmpc2 = agent_from_checkpoint(agent_path)
    L, A = tdmpc2.cfg.latent_dim, tdmpc2.action_dim
    files: dict[str, Any] = {}
    with torch.no_grad():
        image = torch.randn(1, 3, *model.input_size)
        files["backbone"] = _export(_Backbone(model).eval(), (image,), out / "backbone.onnx", ["image"], ["heatmap"],
                                    opset)
        z, a = torch.softmax(torch.randn(2, L), -1), torch.rand(2, A) * 2 - 1
        obs = torch.rand(2, tdmpc2.obs_dim)
        for name, net in plain_networks(tdmpc2).items():
            if name == "encoder":
                args, ins, outs = (obs,), ["observation"], ["latent"]
            elif name == "dynamics":
                args, ins, outs = (z, a), ["latent", "action"], ["next_latent"]
            elif name == "pi":
                args, ins, outs = (z,), ["latent"], ["mean", "std"]
            elif name == "termination":
                args, ins, outs = (z,), ["latent"], ["logit"]
            elif name == "step":
                args, ins, outs = (z, a), ["latent", "action"], ["next_latent", "reward", "logit"]
            else:  # reward, q<i>
                args, ins, outs = (z, a), ["latent", "action"], ["reward" if name == "reward" else "value"]
            files[name] = _export(net, args, out / f"{name}.onnx", ins, outs, opset)
    q = tdmpc2.q_ensemble
    manifest = {
        "format": FORMAT,
        "opset": opset,
        "sources": {
            "backbone": {"path": str(backbone_file), "sha256": sha256(backbone_file)},
            "agent": {"path": str(agent_path), "sha256": sha256(agent_path)},
        },
        "backbone": {"config": model.config, "input_size": list(model.input_size), "mean": list(IMAGENET_MEAN),
                     "std": list(IMAGENET_STD), "heatmap_shape": list(HEATMAP_SHAPE),
                     "preprocess": "RGB uint8 / 255, area resize to input_size, (x - mean) / std, NCHW"},
        "agent": {"signature": tdmpc2.signature(), "num_q": q.num_q, "num_bins": q.num_bins, "vmin": q.vmin,
                  "vmax": q.vmax, "episodic": tdmpc2.termination is not None},
        "files": files,
        "provenance": provenance or {},
    }
    return write_json_atomic(manifest, out / MANIFEST)
