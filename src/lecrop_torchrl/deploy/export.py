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

Besides, one graph per planner mode holds the whole agent side of a control step at batch 1:
``plan_<mode>.onnx`` (``observation``, ``prev_mean``, ``is_init`` and the plan's random draws ``normals`` and
``permutations`` in; :data:`PLAN_OUTPUTS` out) is :class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner`'s own
``plan`` traced over traceable networks, with every ``torch.randn`` / ``torch.randperm`` of the plan read from
those inputs (:class:`_Draws`); the manifest lists the draws in order (``plans.<mode>.draws``) and
:func:`draw` makes them from torch's RNG, as the torch planner would. It saves the per-call overhead of the
loop (a few dozen graph calls and the Python MPPI loop a frame) and imagines the π-trajectories once per plan
(:class:`_GraphPlanner`). It executes the paper's weighted mean of the elites (``choice="mean"``).

The manifest (``manifest.json``) lists the source checkpoints with their sha256, the opset, every file's
input / output names and shapes, the backbone's pre-processing, the agent's signature (config, sizes) and
the provenance of the export.
"""

from __future__ import annotations

import copy
import hashlib
import math
import warnings
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn
from torch.overrides import TorchFunctionMode
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.io import atomic_path, write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE
from lecrop_torchrl.perception.backbone import IMAGENET_MEAN, IMAGENET_STD, RowFollowNet, load_backbone
from lecrop_torchrl.planning.lecropfollow import DEFAULT_CHOICE
from lecrop_torchrl.planning.mppi import BatchedTdMpc2Planner
from lecrop_torchrl.world_model.agent import TdMpc2Agent
from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint
from lecrop_torchrl.world_model.config import PLANNER_MODES
from lecrop_torchrl.world_model.layers import FastMish
from lecrop_torchrl.world_model.math import SimNorm

__all__ = ["DEFAULT_OPSET", "MANIFEST", "PLAN_INPUTS", "PLAN_OUTPUTS", "ExportError", "draw", "export_onnx",
           "plain_networks", "sha256"]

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
    """Mish in :class:`~lecrop_torchrl.world_model.layers.FastMish`'s closed form, out of place (traceable)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # no clamp needed: where eˣ overflows the denominator is inf and the result x, as with a clamp at 20 (2x / e⁴⁰
        # is far below half an ulp of x there); one node less per activation
        e = torch.exp(x)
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


def _decode(logits: torch.Tensor, support: torch.Tensor) -> torch.Tensor:
    """TD-MPC2's two-hot decoding: ``symexp(softmax(logits) · support)`` [..., 1]."""
    value = (torch.softmax(logits, dim=-1) * support).sum(-1, keepdim=True)
    return torch.sign(value) * (torch.exp(torch.abs(value)) - 1.0)


class _Decoded(nn.Module):
    """``(latent, action) -> symexp(softmax(logits) · support)``: TD-MPC2's two-hot decoding in the graph."""

    def __init__(self, net: nn.Sequential, vmin: float, vmax: float, num_bins: int) -> None:
        super().__init__()
        self.net = net
        self.register_buffer("support", torch.linspace(vmin, vmax, num_bins))

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return _decode(self.net(torch.cat([latent, action], dim=-1)), self.support)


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


# ------------------------------------------------------------------ the whole plan as one graph
#: Inputs of ``plan_<mode>.onnx``: the observation, the warm start, and the plan's random draws.
PLAN_INPUTS = ["observation", "prev_mean", "is_init", "normals", "permutations"]
#: Outputs of ``plan_<mode>.onnx``: the planner's (``PLAN_KEYS`` and the fitted mean) and the executed action's
#: predicted reward and value.
PLAN_OUTPUTS = ["action", "mean", "elite_actions", "elite_returns", "elite_weights", "chosen_actions", "latent",
                "pred_reward", "pred_value"]


class _Draws(TorchFunctionMode):
    """The random draws of a plan (``torch.randn`` and ``torch.randperm``), in the order they are made.

    Recording (``normals is None``): the draws are made from torch's RNG and their kind and size listed in
    ``entries``. Replaying: each draw is the next slice of ``normals`` (all normal draws, flattened and
    concatenated) or the next row of ``permutations`` ``[n, num_q]``; under tracing they become graph inputs, so
    the exported plan consumes the draws a caller makes with :func:`draw` from the same list, i.e. exactly what the
    torch planner draws. Any other random call is an error: it would be frozen into the graph.
    """

    RANDOM = (torch.rand, torch.rand_like, torch.randn_like, torch.randint, torch.randint_like, torch.normal,
              torch.bernoulli, torch.multinomial, torch.Tensor.normal_, torch.Tensor.uniform_,
              torch.Tensor.exponential_, torch.Tensor.bernoulli_, torch.Tensor.random_)

    def __init__(self, normals: torch.Tensor | None = None, permutations: torch.Tensor | None = None) -> None:
        super().__init__()
        self.normals, self.permutations = normals, permutations
        self.entries: list[list[Any]] = []
        self._n = self._p = 0

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func is torch.randn:
            size = args[0] if len(args) == 1 and isinstance(args[0], tuple | list | torch.Size) else args
            size = [int(s) for s in size]
            self.entries.append(["randn", size])
            if self.normals is None:
                return func(*args, **kwargs)
            n = math.prod(size)
            out = self.normals[self._n : self._n + n].reshape(size)
            self._n += n
            return out
        if func is torch.randperm:
            self.entries.append(["randperm", int(args[0])])
            if self.permutations is None:
                return func(*args, **kwargs)
            self._p += 1
            return self.permutations[self._p - 1]
        if func is torch.Tensor.__setitem__ and isinstance(args[2], torch.Tensor) and not args[2].numel():
            return None  # an assignment of nothing (the warm start's shift at horizon 1): no ONNX index_put for it
        if func in self.RANDOM:
            raise ExportError(f"ONNX export of the plan: a random draw through {func} cannot be replayed")
        return func(*args, **kwargs)


def draw(entries: list[list[Any]]) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``normals`` and ``permutations`` inputs of a plan graph: its listed draws made from torch's RNG, in order
    (the torch planner's calls, so both consume the same stream)."""
    normals, perms = [], []
    for kind, arg in entries:
        if kind == "randn":
            normals.append(torch.randn(arg).reshape(-1))
        else:
            perms.append(torch.randperm(arg))
    return (torch.cat(normals) if normals else torch.zeros(0),
            torch.stack(perms) if perms else torch.zeros(0, 1, dtype=torch.long))


class _PlanNetworks(nn.Module):
    """The planner's network calls (the interface of :class:`~lecrop_torchrl.planning.snapshot.SnapshotNetworks`)
    on the plain-operator networks, traceable: π's noise and the Q members are drawn with ``torch.randn`` and
    ``torch.randperm`` (recorded or replayed by :class:`_Draws`), the two Q members are gathered from the stacked
    ensemble by index, and in the first imagined step (one latent shared by all samples of an env) the first
    layers of d and r compute ``W_z z`` once per env (as the snapshot does)."""

    def __init__(self, agent: TdMpc2Agent, nets: dict[str, nn.Module]) -> None:
        super().__init__()
        self.latent_dim, self.num_q = agent.cfg.latent_dim, agent.q_ensemble.num_q
        self.encoder, self.dyn, self.rew_net = nets["encoder"], nets["dynamics"].net, nets["reward"].net
        self.pi, self.term = nets["pi"], nets.get("termination")
        self.register_buffer("support", nets["reward"].support.clone())
        params, template = agent.q_ensemble._source("detached")
        self.q_layers: list[tuple[str, str | None]] = []
        for name, layer in template.named_children():
            if isinstance(layer, nn.Dropout):
                continue
            if isinstance(layer, nn.Linear | nn.LayerNorm):
                kind = "linear" if isinstance(layer, nn.Linear) else "norm"
                self.register_buffer(f"q{name}_w", params[name, "weight"].detach().clone())
                self.register_buffer(f"q{name}_b", params[name, "bias"].detach().clone())
                self.q_layers.append((kind, name))
            elif isinstance(layer, FastMish | nn.Mish):
                self.q_layers.append(("mish", None))
            else:
                raise ExportError(f"ONNX export of the plan: unsupported Q layer {layer!r}")
        self.mish = PlainMish()

    def refresh(self) -> None:
        """Nothing to refresh: the weights are the graph's."""

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        return self.encoder(obs)

    @staticmethod
    def _flat(net, x: torch.Tensor) -> torch.Tensor:
        """``net`` on the rows of ``x`` [..., F] as one matrix (every layer a 2-D Gemm, no reshape per layer)."""
        return net(x.reshape(-1, x.shape[-1])).reshape(*x.shape[:-1], -1)

    def _first(self, net: nn.Sequential, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """``net``'s output on ``[z, a]``; ``z`` [E, 1, L] shared by ``a`` [E, N, A]: ``W_z z`` once per env."""
        if z.shape[:-1] == a.shape[:-1]:
            return self._flat(net, torch.cat([z, a], dim=-1))
        first, L, (E, N, A) = net[0], self.latent_dim, a.shape
        hz = F.linear(z.reshape(E, L), first.weight[:, :L], first.bias)  # [E, D]
        h = F.linear(a.reshape(E * N, A), first.weight[:, L:]).reshape(E, N, -1) + hz[:, None]
        return net[1:](h.reshape(E * N, -1)).reshape(E, N, -1)

    def step(self, z: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self._first(self.dyn, z, a), _decode(self._first(self.rew_net, z, a), self.support).squeeze(-1)

    def ended(self, z: torch.Tensor) -> torch.Tensor:
        if self.term is None:
            return torch.zeros(z.shape[:-1])
        return (self._flat(self.term, z).squeeze(-1) > 0).float()

    def policy(self, z: torch.Tensor, sample: bool = True) -> torch.Tensor:
        out = self.pi(z.reshape(-1, z.shape[-1]))
        mean, std = (o.reshape(*z.shape[:-1], -1) for o in out)
        if not sample:
            return torch.tanh(mean)
        return torch.tanh(mean + torch.randn(mean.shape) * std)

    def _q(self, x: torch.Tensor, member: torch.Tensor) -> torch.Tensor:
        h = x
        for kind, name in self.q_layers:
            if kind == "mish":
                h = self.mish(h)
                continue
            w, b = getattr(self, f"q{name}_w")[member], getattr(self, f"q{name}_b")[member]  # one Gather each
            h = F.linear(h, w, b) if kind == "linear" else F.layer_norm(h, h.shape[-1:], w, b)
        return _decode(h, self.support)

    def q_avg_two(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        members = torch.randperm(self.num_q)[:2]
        batch = torch.broadcast_shapes(z.shape[:-1], a.shape[:-1])
        x = torch.cat([z.expand(*batch, z.shape[-1]), a.expand(*batch, a.shape[-1])], dim=-1).reshape(-1, z.shape[-1] + a.shape[-1])
        return ((self._q(x, members[0]) + self._q(x, members[1])) / 2).reshape(batch)


class _GraphPlanner(BatchedTdMpc2Planner):
    """The planner as traced into a plan graph: in the MPPI iterations the π-trajectories (the first
    ``num_pi_trajs`` samples, the same actions in every iteration) are imagined once per plan instead of once per
    iteration; their terminal value is drawn anew each iteration as before (π's noise, the Q members), so the
    random stream and the function are the torch planner's, up to float rounding."""

    def plan(self, z, prev_mean, is_init):
        self._pi_rollout = None
        try:
            return super().plan(z, prev_mean, is_init)
        finally:
            self._pi_rollout = None

    def _imagined_return(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        P = self.num_pi_trajs
        if self.mode == "prior" or not P or actions.dim() != 4 or actions.shape[1] != self.num_samples:
            return super()._imagined_return(z, actions)
        if self._pi_rollout is None:  # the first iteration: all samples; plan() puts the π-trajectories first
            rollout = self._rollout(z, actions)
            self._pi_rollout = [x[:, :P] for x in rollout[:3]]
            return self._terminal_return(*rollout)
        sampled = self._rollout(z, actions[:, P:])
        return self._terminal_return(*(torch.cat([a, b], dim=1) for a, b in zip(self._pi_rollout, sampled[:3],
                                                                                 strict=True)), sampled[3])


class _Plan(nn.Module):
    """One control step's agent side, frame-independent: ``h(observation)``, the MPPI plan of
    :class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner` (its own ``plan``, traced: the same loop), and the
    predicted reward and value of the executed action, as :class:`~lecrop_torchrl.deploy.Controller` logs them."""

    def __init__(self, agent: TdMpc2Agent, nets: _PlanNetworks, mode: str, choice: str) -> None:
        super().__init__()
        self.nets = nets
        planner = _GraphPlanner(agent, mode=mode, expose_plan=True, choice=choice, fused=False).eval()
        planner.nets = nets
        self._planner = (planner,)  # not a submodule: its networks are the agent's modules, not the graph's
        self.normals: torch.Tensor | None = None
        self.permutations: torch.Tensor | None = None

    @property
    def planner(self) -> BatchedTdMpc2Planner:
        return self._planner[0]

    def forward(self, observation, prev_mean, is_init, normals, permutations):
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), _Draws(normals, permutations):
            z = self.nets.encode(observation)
            out = self.planner.plan(z, prev_mean, is_init)
            executed = out["action"]
            pred_reward = self.nets.step(z, executed)[1]
            pred_value = self.nets.q_avg_two(z, executed)
        return tuple([out[k] for k in PLAN_OUTPUTS[:6]] + [z, pred_reward, pred_value])


def _plan_inputs(agent: TdMpc2Agent, mode: str, nets: _PlanNetworks) -> tuple[list[list[Any]], tuple]:
    """The random draws of one plan in ``mode`` (recorded on an eager run) and example inputs of its graph."""
    horizon = 1 if mode == "h1" else agent.cfg.horizon
    obs = torch.rand(1, agent.obs_dim)
    prev, is_init = torch.zeros(1, horizon, agent.action_dim), torch.ones(1, dtype=torch.bool)
    with torch.random.fork_rng(devices=[]), torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        planner = _GraphPlanner(agent, mode=mode, expose_plan=True, choice=DEFAULT_CHOICE, fused=False).eval()
        planner.nets = nets
        with _Draws() as recorder:
            z = nets.encode(obs)
            executed = planner.plan(z, prev, is_init)["action"]
            nets.step(z, executed)
            nets.q_avg_two(z, executed)
        normals, permutations = draw(recorder.entries)
    return recorder.entries, (obs, prev, is_init, normals, permutations)


# ------------------------------------------------------------------ export
def _export(module: nn.Module, args: tuple[torch.Tensor, ...], path: Path, inputs: list[str], outputs: list[str],
            opset: int, *, dynamic: bool = True) -> dict[str, Any]:
    """Trace ``module`` on ``args`` into ``path`` (atomically), with a dynamic batch dimension unless not ``dynamic``;
    its manifest entry."""
    import onnx

    axes = {name: {0: "batch"} for name in inputs + outputs} if dynamic else None
    with atomic_path(path, suffix=".onnx") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript-based exporter announces its deprecation
        torch.onnx.export(module, args, str(tmp), input_names=inputs, output_names=outputs, opset_version=opset,
                          dynamic_axes=axes, dynamo=False, do_constant_folding=True)
        try:
            onnx.checker.check_model(str(tmp))
        except Exception as err:  # noqa: BLE001 - any checker failure means the graph is unusable
            raise ExportError(f"ONNX export of {path.name} failed its check: {err}") from None
        kept = {i.name for i in onnx.load(str(tmp), load_external_data=False).graph.input}
    with torch.no_grad():
        outs = module(*args)
    outs = outs if isinstance(outs, tuple) else (outs,)
    return {
        "file": path.name,
        "sha256": sha256(path),
        # the exporter drops an input the graph never reads (e.g. the warm start of the prior-only plan)
        "inputs": {n: _shape(a, dynamic) for n, a in zip(inputs, args, strict=True) if n in kept},
        "outputs": {n: _shape(o, dynamic) for n, o in zip(outputs, outs, strict=True)},
    }


def _shape(x: torch.Tensor, dynamic: bool) -> list[Any]:
    return ["batch", *x.shape[1:]] if dynamic else list(x.shape)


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
        nets = plain_networks(tdmpc2)
        for name, net in nets.items():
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
        plan_nets = _PlanNetworks(tdmpc2, nets).eval()
        plans = {}
        for mode in PLANNER_MODES:
            draws, args = _plan_inputs(tdmpc2, mode, plan_nets)
            files[f"plan_{mode}"] = _export(_Plan(tdmpc2, plan_nets, mode, DEFAULT_CHOICE), args,
                                            out / f"plan_{mode}.onnx", PLAN_INPUTS, PLAN_OUTPUTS, opset, dynamic=False)
            plans[mode] = {"file": f"plan_{mode}", "choice": DEFAULT_CHOICE, "draws": draws}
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
        "plans": plans,
        "files": files,
        "provenance": provenance or {},
    }
    return write_json_atomic(manifest, out / MANIFEST)
