"""The robot-side LeCropFollow controller: one camera frame in, one command ``(v, ω)`` out.

``Controller.step(rgb, stamp)`` runs what the simulator's LeCropFollow policy runs on a rendered frame,
with the simulator taken out:

1. RowFollowNet's pre-processing (:func:`~lecrop_torchrl.perception.backbone.preprocess_images`);
2. the backbone -> heatmap [3, 56, 80];
3. the observation ``[heatmap * 44.8, previous filtered action]``
   (:func:`~lecrop_torchrl.perception.observation.heatmap_observation`);
4. MPPI in the world model's latent space (:class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner` in the
   chosen mode, with its warm start from the previous step, executing the weighted mean of the elites);
5. the paper's action map and filter ``c_t = 0.3 scale(a_t) + 0.7 c_{t-1}``
   (:func:`~lecrop_torchrl.robot.filter_command`): the command sent to the wheels.

Given the same frames it issues the same commands as the simulator's policy (``tests/test_deploy.py``
drives the simulator, records the frames, and replays them here). The networks run on torch
(``runtime="torch"``, from the checkpoints) or on onnxruntime (``runtime="onnx"``, from a folder written by
:func:`~lecrop_torchrl.deploy.export.export_onnx`); the MPPI loop and its random draws are the same code
for both. The controller keeps its own random stream (``seed``), so other code drawing from torch's global
RNG between two frames does not change its commands.

This module never imports the simulator (``lecrop_torchrl.envs``, dm_control, MuJoCo).
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE
from lecrop_torchrl.perception.backbone import load_backbone, preprocess_images
from lecrop_torchrl.perception.observation import heatmap_observation
from lecrop_torchrl.planning.lecropfollow import DEFAULT_CHOICE
from lecrop_torchrl.planning.mppi import PLAN_KEYS, BatchedTdMpc2Planner
from lecrop_torchrl.robot import REST_COMMAND, filter_command, unscale_action
from lecrop_torchrl.world_model.agent import TdMpc2Agent
from lecrop_torchrl.world_model.checkpoint import CheckpointError, agent_from_checkpoint
from lecrop_torchrl.world_model.config import PLANNER_MODES, AgentConfig

__all__ = ["RUNTIMES", "ControlStep", "Controller"]

RUNTIMES = ("torch", "onnx")


@dataclasses.dataclass
class ControlStep:
    """What :meth:`Controller.step` returns for one frame.

    Attributes:
        stamp: the frame's stamp, as given.
        v: commanded forward speed (m/s), after the action map and the 0.3 / 0.7 filter.
        omega: commanded yaw rate (rad/s), likewise.
        action: the planner's normalised action ``a_t`` in [-1, 1]^2 (before the filter).
        heatmap: the backbone's heatmap [3, 56, 80] (VP, left row, right row; each channel sums to 1).
        plan: the plan for logging: ``elite_actions`` [K, H, 2], ``elite_returns`` [K], ``elite_weights`` [K],
            ``chosen_actions`` [H, 2] (the executed sequence), ``latent`` [L]; ``pred_reward`` and ``pred_value``
            (floats): the world model's reward ``r(z, a)`` and value ``Q(z, a)`` of the executed action.
        timings: seconds spent in ``preprocess``, ``backbone`` and ``plan`` (the filter included).
    """

    stamp: Any
    v: float
    omega: float
    action: np.ndarray
    heatmap: np.ndarray
    plan: dict[str, np.ndarray]
    timings: dict[str, float]

    @property
    def command(self) -> np.ndarray:
        """``(v, omega)`` as an array."""
        return np.array([self.v, self.omega])


class Controller:
    """LeCropFollow on a robot: ``step(rgb, stamp) -> ControlStep``; ``reset()`` drops the warm start.

    Args:
        backbone: RowFollowNet checkpoint folder (or ``model.pt``); default the shipped one.
        agent: TD-MPC2 agent checkpoint (``agent.pt``); default the shipped one.
        mode: ``"full"`` (H-step MPPI), ``"h1"`` (one-step MPPI) or ``"prior"`` (the policy prior alone).
        runtime: ``"torch"`` (the checkpoints) or ``"onnx"`` (the files in ``onnx_dir``).
        onnx_dir: an export folder (``recipes/export.py``); required with ``runtime="onnx"``, which then
            reads neither checkpoint.
        seed: seed of the controller's own random stream (MPPI's samples); ``None``: torch's global RNG.
        threads: intra-op threads of torch (process-wide) and of onnxruntime's graphs; ``None``: as is.
        choice: the executed elite rule (``"mean"``: the paper's weighted mean of the elites).
        plan_graph: with ``runtime="onnx"``, run the agent's side of a step (encoder, MPPI, predictions) as the one
            graph ``plan_<mode>.onnx`` where the export has it for ``choice`` (the fast path); ``False``: the MPPI
            loop in Python over one graph per network (``encoder``, ``step``, ``pi``, ``q<i>``).
    """

    def __init__(self, backbone: str | Path = BACKBONE_DIR, agent: str | Path = AGENT_CHECKPOINT, *,
                 mode: str = "full", runtime: str = "torch", onnx_dir: str | Path | None = None,
                 seed: int | None = 0, threads: int | None = None, choice: str = DEFAULT_CHOICE,
                 plan_graph: bool = True) -> None:
        if mode not in PLANNER_MODES:
            raise ValueError(f"Controller: mode must be one of {PLANNER_MODES}, got {mode!r}")
        if runtime not in RUNTIMES:
            raise ValueError(f"Controller: runtime must be one of {RUNTIMES}, got {runtime!r}")
        if threads is not None:
            torch.set_num_threads(int(threads))
        self.mode, self.runtime = mode, runtime
        self._plan_graph = None
        # building a network draws its random initial weights: keep that off torch's global stream
        with torch.random.fork_rng(devices=[]):
            if runtime == "torch":
                self._init_torch(Path(backbone), Path(agent), choice)
            else:
                if onnx_dir is None:
                    raise ValueError("Controller: runtime='onnx' needs onnx_dir (a folder from recipes/export.py)")
                self._init_onnx(Path(onnx_dir), choice, threads, plan_graph)
        self.planner.eval()
        self.seed = seed
        self._rng: torch.Tensor | None = None
        self.reset()

    # ------------------------------------------------------------------ construction
    def _init_torch(self, backbone: Path, agent: Path, choice: str) -> None:
        if not agent.is_file():
            raise CheckpointError(f"Controller: agent checkpoint {agent} does not exist")
        model = load_backbone(backbone)
        self.input_size = model.input_size
        self._mean, self._std = model.mean, model.std
        self._backbone = model.logits
        tdmpc2 = agent_from_checkpoint(agent)
        self.sources = {"backbone": str(backbone), "agent": str(agent)}
        # the planner's default networks: the fp32 weight snapshot, as the simulator's LeCropFollow policy
        self.planner = BatchedTdMpc2Planner(tdmpc2, mode=self.mode, expose_plan=True, choice=choice)

    def _init_onnx(self, onnx_dir: Path, choice: str, threads: int | None, plan_graph: bool) -> None:
        from .onnx_runtime import OnnxBackbone, OnnxNetworks, OnnxPlan, read_manifest

        manifest = read_manifest(onnx_dir)
        backbone = OnnxBackbone(onnx_dir, manifest, threads)
        self.input_size = backbone.input_size
        self._mean = torch.tensor(manifest["backbone"]["mean"]).view(1, 3, 1, 1)
        self._std = torch.tensor(manifest["backbone"]["std"]).view(1, 3, 1, 1)
        self._backbone = backbone
        sig = manifest["agent"]["signature"]
        cfg = AgentConfig.from_dict(sig["agent"], where=f"ONNX manifest in {onnx_dir}")
        # The planner is built around an agent of the exported configuration for its settings (horizon,
        # samples, elites, temperature, std bounds, prior coefficient); its networks are then the ONNX
        # graphs, so the torch weights (random here) are never called. ``fused=False`` skips the snapshot.
        shell = TdMpc2Agent(cfg, sig["obs_dim"], sig["action_dim"]).eval()
        self.planner = BatchedTdMpc2Planner(shell, mode=self.mode, expose_plan=True, choice=choice, fused=False)
        self.planner.nets = OnnxNetworks(onnx_dir, manifest, threads)
        if plan_graph and manifest.get("plans", {}).get(self.mode, {}).get("choice") == choice:
            self._plan_graph = OnnxPlan(onnx_dir, manifest, self.mode, threads)
        self.sources = {"onnx_dir": str(onnx_dir), **{k: v["path"] for k, v in manifest["sources"].items()}}

    # ------------------------------------------------------------------ control
    def reset(self) -> None:
        """Drop the warm start, the filter's state (at rest) and the stamp order; restart the random stream."""
        self._prev_mean: torch.Tensor | None = None
        self._command = np.array(REST_COMMAND, float)
        self._last_stamp = None
        if self.seed is not None:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed)
                self._rng = torch.get_rng_state()

    @property
    def command(self) -> np.ndarray:
        """The last filtered command ``(v, omega)`` (the filter's state; at rest after :meth:`reset`)."""
        return self._command.copy()

    @property
    def prev_action(self) -> np.ndarray:
        """The normalised filtered command the next observation carries (the agent's ``prev_action``)."""
        return unscale_action(self._command)

    def _check_frame(self, rgb: Any) -> torch.Tensor:
        if not isinstance(rgb, np.ndarray):
            raise TypeError(f"Controller.step: rgb must be a numpy array (H x W x 3 uint8), got {type(rgb).__name__}")
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"Controller.step: rgb must be H x W x 3 uint8, got shape {rgb.shape} dtype {rgb.dtype}")
        if rgb.shape[0] < 2 or rgb.shape[1] < 2:
            raise ValueError(f"Controller.step: frame of {rgb.shape[0]} x {rgb.shape[1]} pixels is too small")
        rgb = np.ascontiguousarray(rgb)
        return torch.from_numpy(rgb if rgb.flags.writeable else rgb.copy())[None]  # e.g. a message buffer

    @contextlib.contextmanager
    def _random_stream(self):
        if self._rng is None:
            yield
            return
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._rng)
            yield
            self._rng = torch.get_rng_state()

    @torch.no_grad()
    def step(self, rgb: np.ndarray, stamp: Any = None) -> ControlStep:
        """One control step on camera frame ``rgb`` (H x W x 3 uint8 RGB) taken at ``stamp``.

        ``stamp`` (e.g. nanoseconds of the image header) is returned as given; stamps must not decrease
        between two :meth:`reset` calls (a frame from the past would plan on a stale warm start).
        """
        if stamp is not None and self._last_stamp is not None and stamp < self._last_stamp:
            raise ValueError(f"Controller.step: stamp {stamp} is earlier than the previous frame's "
                             f"{self._last_stamp}; call reset() before replaying from an earlier time")
        t0 = time.perf_counter()
        frame = self._check_frame(rgb)
        x = preprocess_images(frame, self.input_size, self._mean, self._std)
        t1 = time.perf_counter()
        if self.runtime == "torch":
            logits = self._backbone(x)
            heatmap = logits.flatten(-2).softmax(-1).view_as(logits)
        else:
            heatmap = self._backbone(x)
        t2 = time.perf_counter()
        prev = torch.as_tensor(self.prev_action, dtype=torch.float32)[None]
        observation = heatmap_observation(heatmap.float(), prev)
        with self._random_stream():
            out = self._plan(observation) if self._plan_graph is None else self._plan_graph(observation, self._prev_mean)
        self._prev_mean = out["mean"]
        action = out["action"][0].numpy().astype(float)
        self._command = filter_command(self._command, action)
        t3 = time.perf_counter()
        self._last_stamp = stamp if stamp is not None else self._last_stamp
        plan = {name: out[name][0].numpy().copy() for name in PLAN_KEYS}
        plan["pred_reward"], plan["pred_value"] = float(out["pred_reward"][0]), float(out["pred_value"][0])
        return ControlStep(stamp=stamp, v=float(self._command[0]), omega=float(self._command[1]), action=action,
                           heatmap=heatmap[0].numpy().reshape(HEATMAP_SHAPE).copy(), plan=plan,
                           timings={"preprocess": t1 - t0, "backbone": t2 - t1, "plan": t3 - t2})

    def _plan(self, observation: torch.Tensor) -> dict[str, torch.Tensor]:
        """The planner's step on its network calls (torch, or one onnxruntime graph per network)."""
        td = TensorDict({"observation": observation}, batch_size=[1])
        if self._prev_mean is not None:
            td.set(self.planner.prev_mean_key, self._prev_mean)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            td = self.planner(td)
            # the world model's reward and value of the executed action, as the simulator's policy logs them
            # (the value's two random Q members are one draw of the stream there too)
            z, executed = td.get(PLAN_KEYS["latent"]), td.get("action").float()
            pred_reward = self.planner.nets.step(z, executed)[1]
            pred_value = self.planner.nets.q_avg_two(z, executed)
        out = {name: td.get(key) for name, key in PLAN_KEYS.items()}
        return {**out, "action": td.get("action"), "mean": td.get(self.planner.next_prev_mean_key).clone(),
                "pred_reward": pred_reward, "pred_value": pred_value}

    def describe(self) -> dict[str, Any]:
        """What the controller runs: runtime, mode, sources, planner settings (for logs and manifests)."""
        p = self.planner
        return {"runtime": self.runtime, "mode": self.mode, "sources": self.sources, "seed": self.seed,
                "input_size": list(self.input_size), "horizon": p.horizon, "num_samples": p.num_samples,
                "num_elites": p.num_elites, "iterations": p.iterations, "choice": p.choice,
                "plan_graph": self._plan_graph is not None}

