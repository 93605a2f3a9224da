"""The exported networks on ``onnxruntime``, behind the interface the MPPI planner calls.

:class:`OnnxNetworks` offers what :class:`~lecrop_torchrl.planning.snapshot.SnapshotNetworks` offers
(``refresh``, ``encode``, ``step``, ``ended``, ``policy``, ``q_avg_two``), so
:class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner` runs its MPPI loop unchanged on either. Tensors
cross the boundary as torch CPU tensors (zero-copy numpy views both ways); the random draws (π's noise, the
two Q members) are made here with torch's RNG in the same order and shapes as the torch networks make
them, so both runtimes consume the same random stream.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .export import FORMAT, MANIFEST, PLAN_INPUTS, PLAN_OUTPUTS, draw, sha256

__all__ = ["OnnxBackbone", "OnnxError", "OnnxNetworks", "OnnxPlan", "read_manifest"]


class OnnxError(RuntimeError):
    """An ONNX folder is missing, incomplete, corrupt or of another format."""


def read_manifest(onnx_dir: str | Path, *, verify: bool = True) -> dict[str, Any]:
    """The manifest of an export folder; ``verify`` checks every listed file exists with its sha256."""
    folder = Path(onnx_dir)
    path = folder / MANIFEST
    if not path.is_file():
        raise OnnxError(f"no ONNX export at {folder}: {path} does not exist (write one with recipes/export.py)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise OnnxError(f"ONNX manifest {path} is unreadable: {err}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise OnnxError(f"ONNX manifest {path} has format {found!r}, expected {FORMAT!r}")
    if verify:
        for name, entry in manifest["files"].items():
            file = folder / entry["file"]
            if not file.is_file():
                raise OnnxError(f"ONNX export {folder}: {name} file {file} is missing")
            if sha256(file) != entry["sha256"]:
                raise OnnxError(f"ONNX export {folder}: {file} does not match its sha256 in {path}")
    return manifest


def _graph(path: Path, threads: int | None):
    import onnxruntime as ort

    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = int(threads)
        options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    # one thread pool per loaded graph: the spinning workers of a dozen idle graphs would take the cores from the
    # running one
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    try:
        return ort.InferenceSession(str(path), sess_options=options, providers=["CPUExecutionProvider"])
    except Exception as err:  # noqa: BLE001 - onnxruntime raises its own error types for a bad graph
        raise OnnxError(f"onnxruntime cannot load {path}: {err}") from None


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().float().contiguous().numpy()


class OnnxBackbone:
    """``backbone.onnx``: normalised image [B, 3, h, w] -> heatmap [B, 3, 56, 80] (torch tensors)."""

    def __init__(self, onnx_dir: str | Path, manifest: dict[str, Any], threads: int | None = None) -> None:
        self.graph = _graph(Path(onnx_dir) / manifest["files"]["backbone"]["file"], threads)
        self.input_size = tuple(manifest["backbone"]["input_size"])

    def __call__(self, image: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.graph.run(["heatmap"], {"image": _np(image)})[0])


class OnnxNetworks:
    """The planner's network calls on the onnxruntime graphs of an export folder (see :mod:`.export`)."""

    def __init__(self, onnx_dir: str | Path, manifest: dict[str, Any], threads: int | None = None) -> None:
        folder = Path(onnx_dir)
        files = manifest["files"]
        agent = manifest["agent"]
        self.num_q = int(agent["num_q"])
        self.latent_dim = int(agent["signature"]["agent"]["latent_dim"])
        missing = [n for n in ["encoder", "step", "pi", *[f"q{i}" for i in range(self.num_q)]] if n not in files]
        if missing:
            raise OnnxError(f"ONNX export {folder}: the manifest lists no {missing}")
        self.graphs = {name: _graph(folder / entry["file"], threads)
                         for name, entry in files.items() if name != "backbone" and not name.startswith("plan_")}
        self.q = [self.graphs[f"q{i}"] for i in range(self.num_q)]
        self.episodic = bool(agent["episodic"])
        # ``step`` computes c(d(z, a)) with d and r; the planner asks ``ended`` of that latent next: kept here
        self._ended: tuple[torch.Tensor, torch.Tensor] | None = None

    def refresh(self) -> None:
        """Nothing to refresh: the weights live in the graphs."""

    @staticmethod
    def _run(graph, output: str, feeds: dict[str, torch.Tensor], batch: torch.Size) -> torch.Tensor:
        """Run on 2-D views of ``feeds`` (leading dims ``batch`` flattened); the output reshaped back."""
        flat = {k: _np(v.reshape(-1, v.shape[-1])) for k, v in feeds.items()}
        out = graph.run([output], flat)[0]
        return torch.from_numpy(out).reshape(*batch, out.shape[-1])

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        return self._run(self.graphs["encoder"], "latent", {"observation": obs}, obs.shape[:-1])

    def step(self, z: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(d(z, a), r(z, a))`` (one ``step.onnx`` call, which also evaluates c on the next latent);
        ``z`` may broadcast against ``a`` (one latent for all samples of an env)."""
        batch = torch.broadcast_shapes(z.shape[:-1], a.shape[:-1])
        flat = {"latent": _np(z.expand(*batch, z.shape[-1]).reshape(-1, z.shape[-1])),
                "action": _np(a.expand(*batch, a.shape[-1]).reshape(-1, a.shape[-1]))}
        z_next, reward, logit = (torch.from_numpy(o) for o in
                                 self.graphs["step"].run(["next_latent", "reward", "logit"], flat))
        z_next = z_next.reshape(*batch, z_next.shape[-1])
        self._ended = (z_next, (logit.reshape(batch) > 0).float())
        return z_next, reward.reshape(batch)

    def ended(self, z: torch.Tensor) -> torch.Tensor:
        """1.0 where the termination head says "ended" (logit > 0); zeros for a non-episodic agent."""
        if not self.episodic:
            return torch.zeros(z.shape[:-1])
        if self._ended is not None and self._ended[0] is z:  # the latent the last ``step`` returned
            return self._ended[1]
        return (self._run(self.graphs["termination"], "logit", {"latent": z}, z.shape[:-1]).squeeze(-1) > 0).float()

    def policy(self, z: torch.Tensor, sample: bool = True) -> torch.Tensor:
        """``π(z)``: a tanh-squashed Gaussian sample (the noise from torch's RNG) or its mean."""
        flat = {"latent": _np(z.reshape(-1, z.shape[-1]))}
        mean, std = (torch.from_numpy(o).reshape(*z.shape[:-1], o.shape[-1])
                     for o in self.graphs["pi"].run(["mean", "std"], flat))
        if not sample:
            return torch.tanh(mean)
        return torch.tanh(mean + torch.randn_like(mean) * std)

    def q_avg_two(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Mean of two random Q members' decoded values (members drawn as the torch planner draws them)."""
        members = torch.randperm(self.num_q)[:2].tolist()
        batch = torch.broadcast_shapes(z.shape[:-1], a.shape[:-1])
        feeds = {"latent": z.expand(*batch, z.shape[-1]), "action": a.expand(*batch, a.shape[-1])}
        values = [self._run(self.q[m], "value", feeds, batch) for m in members]
        return ((values[0] + values[1]) / 2).squeeze(-1)


class OnnxPlan:
    """``plan_<mode>.onnx``: the whole agent side of a control step in one onnxruntime call.

    ``observation`` [1, obs_dim] and the previous fitted mean (``None`` after a reset) in; the planner's outputs
    (:data:`~lecrop_torchrl.deploy.export.PLAN_OUTPUTS`) out, as torch tensors. The graph is the torch planner's
    own MPPI loop traced with its random draws as inputs; they are made here from torch's RNG in the order the
    export recorded (the torch planner's order), so both runtimes consume the same random stream.
    """

    def __init__(self, onnx_dir: str | Path, manifest: dict[str, Any], mode: str, threads: int | None = None) -> None:
        plan = manifest.get("plans", {}).get(mode)
        if plan is None or plan["file"] not in manifest["files"]:
            raise OnnxError(f"ONNX export {onnx_dir}: no plan graph for mode {mode!r} (export again with recipes/export.py)")
        entry = manifest["files"][plan["file"]]
        self.graph = _graph(Path(onnx_dir) / entry["file"], threads)
        self.choice, self.draws = plan["choice"], plan["draws"]
        self._fresh = np.zeros(entry["outputs"]["mean"], np.float32)
        self._init = {True: np.ones(1, bool), False: np.zeros(1, bool)}
        # the exporter drops inputs a mode never reads (the prior's warm start and normals)
        self._inputs = [name for name in PLAN_INPUTS if name in entry["inputs"]]

    def __call__(self, observation: torch.Tensor, prev_mean: torch.Tensor | None) -> dict[str, torch.Tensor]:
        normals, permutations = draw(self.draws)
        values = dict(zip(PLAN_INPUTS, [
            _np(observation), self._fresh if prev_mean is None else _np(prev_mean), self._init[prev_mean is None],
            normals.numpy(), permutations.numpy()], strict=True))
        feeds = {name: values[name] for name in self._inputs}
        return {name: torch.from_numpy(o) for name, o in zip(PLAN_OUTPUTS, self.graph.run(PLAN_OUTPUTS, feeds),
                                                              strict=True)}
