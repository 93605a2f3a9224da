"""The unicycle model the geometric baselines predict with, and their two controllers.

State in the lane frame (``x`` along the row, ``y`` lateral, + left): ``(y, psi, a_v, a_w)`` with ``psi`` the
heading relative to the row and ``(a_v, a_w)`` the *filtered* normalised command the wheels currently
receive. One prediction step does what the env does every 0.05 s: filter the new normalised action
(``a~ = 0.3 a + 0.7 a~_prev``), scale it to ``(v, omega)`` with the same limits, and integrate
``y' = v sin psi``, ``psi' = omega``. Everything is batched over leading dims (samples), looping only
over the horizon.

* :class:`TrackingMPC` (G1, CropFollow++'s model-predictive controller): ``v`` fixed at the target speed,
  the normalised yaw-rate sequence minimises a quadratic tracking cost by projected Gauss-Newton
  (a few iterations, box bounds by projection, warm-started from the shifted previous solution).
* :class:`MPPITracker` (G2): Gaussian sampling of whole ``(v, omega)`` sequences (MPPI with elites,
  temperature, std bounds and warm start) scored with the same geometric cost plus a speed term.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from lecrop_torchrl.robot import CONTROL_TIMESTEP, FILTER_NEW, OMEGA_RANGE, V_RANGE


def to_physical(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalised [..., 2] -> (v, omega) in m/s, rad/s (same map as the env's ``scale_action``)."""
    a = a.clamp(-1.0, 1.0)
    v = V_RANGE[0] + (a[..., 0] + 1.0) * 0.5 * (V_RANGE[1] - V_RANGE[0])
    w = OMEGA_RANGE[0] + (a[..., 1] + 1.0) * 0.5 * (OMEGA_RANGE[1] - OMEGA_RANGE[0])
    return v, w


def normalise_v(v: float) -> float:
    return 2.0 * (v - V_RANGE[0]) / (V_RANGE[1] - V_RANGE[0]) - 1.0


def rollout(y0: torch.Tensor, psi0: torch.Tensor, af0: torch.Tensor, actions: torch.Tensor,
            dt: float = CONTROL_TIMESTEP, alpha: float = FILTER_NEW) -> dict[str, torch.Tensor]:
    """Predict ``H`` steps of the filtered unicycle.

    Args:
        y0, psi0: [...] lateral offset (m) and heading (rad) relative to the row.
        af0: [..., 2] filtered normalised command now (the env's ``prev_action``).
        actions: [..., H, 2] normalised actions to apply.

    Returns ``y``, ``psi``, ``v``, ``w``, ``af`` over the horizon ([..., H] / [..., H, 2]), the state
    *after* each step.
    """
    H = actions.shape[-2]
    y, psi, af = y0, psi0, af0.expand(*actions.shape[:-2], 2)
    ys, psis, vs, ws, afs = [], [], [], [], []
    for k in range(H):
        af = alpha * actions[..., k, :].clamp(-1.0, 1.0) + (1.0 - alpha) * af
        v, w = to_physical(af)
        y = y + v * torch.sin(psi + 0.5 * w * dt) * dt  # midpoint heading over the step
        psi = psi + w * dt
        ys.append(y), psis.append(psi), vs.append(v), ws.append(w), afs.append(af)
    return {"y": torch.stack(ys, -1), "psi": torch.stack(psis, -1), "v": torch.stack(vs, -1),
            "w": torch.stack(ws, -1), "af": torch.stack(afs, -2)}


@dataclasses.dataclass
class CostWeights:
    """Geometric tracking cost per step: q_y y^2 + q_psi psi^2 + r_w omega^2 + r_dw (dw)^2 + q_v (v - v*)^2."""

    q_y: float = 20.0
    q_psi: float = 4.0
    r_w: float = 0.2
    r_dw: float = 2.0  # on the change of the normalised raw action between steps
    q_v: float = 10.0  # only where v is a decision variable (G2)
    terminal: float = 5.0  # multiplies q_y and q_psi at the last step

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> CostWeights:
        return cls(**(d or {}))


def tracking_cost(traj: dict[str, torch.Tensor], actions: torch.Tensor, a_prev: torch.Tensor, w: CostWeights,
                  v_target: float) -> torch.Tensor:
    """Cost [...] of predicted trajectories (sum over the horizon)."""
    H = actions.shape[-2]
    step_w = torch.ones(H, dtype=actions.dtype, device=actions.device)
    step_w[-1] += w.terminal
    track = (w.q_y * traj["y"] ** 2 + w.q_psi * traj["psi"] ** 2) * step_w
    effort = w.r_w * traj["w"] ** 2 + w.q_v * (traj["v"] - v_target) ** 2
    prev = torch.cat([a_prev.expand(*actions.shape[:-2], 1, 2), actions[..., :-1, :]], -2)
    smooth = w.r_dw * ((actions - prev) ** 2).sum(-1)
    return (track + effort + smooth).sum(-1) / H


class TrackingMPC:
    """G1's MPC: fixed ``v = v_target``; yaw-rate sequence by projected Gauss-Newton on the tracking cost.

    The residuals are the square roots of the cost terms. The filter and the heading integration are linear
    in the normalised yaw-rate actions ``u`` (``omega = 0.9 a~``, symmetric range), so the Jacobians of
    ``omega`` and ``psi`` are constant matrices and that of ``y`` follows in closed form through
    ``cos`` of the predicted headings; one Gauss-Newton step then solves the locally linearised
    least-squares problem exactly. Bounds are enforced by clamping (projected GN for box constraints).
    ``iterations`` steps per control step, warm-started from the shifted previous solution. The
    prediction itself is :func:`rollout` (the same model G2 samples).
    """

    def __init__(self, horizon: int = 30, iterations: int = 3, v_target: float = 0.9, damping: float = 1e-3,
                 weights: dict[str, Any] | None = None, dt: float = CONTROL_TIMESTEP, alpha: float = FILTER_NEW):
        self.H, self.iterations, self.v_target, self.damping = int(horizon), int(iterations), float(v_target), float(damping)
        self.dt, self.alpha = float(dt), float(alpha)
        self.w = CostWeights.from_dict(weights)
        self.w.q_v = 0.0  # v is not a decision variable here
        self.a_v = normalise_v(self.v_target)
        H, dt = self.H, self.dt
        k = torch.arange(H)
        lag = (k[:, None] - k[None, :]).clamp_min(0).to(torch.float64)
        # d af_w[k] / d u[j] = alpha (1 - alpha)^(k - j) for j <= k
        filt = torch.where(k[:, None] >= k[None, :], alpha * (1 - alpha) ** lag, torch.zeros(()))
        w_gain = 0.5 * (OMEGA_RANGE[1] - OMEGA_RANGE[0])
        self.dw_du = (w_gain * filt).float()  # omega = w_gain * af_w (centred range)
        tril = torch.tril(torch.ones(H, H))
        self.dpsi_du = dt * tril @ self.dw_du
        self.dmid_du = (dt * torch.tril(torch.ones(H, H), -1) + 0.5 * dt * torch.eye(H)) @ self.dw_du
        self.tril = tril
        step_w = torch.ones(H)
        step_w[-1] += self.w.terminal
        self.sq_y, self.sq_psi = (self.w.q_y * step_w).sqrt(), (self.w.q_psi * step_w).sqrt()
        self.diff = torch.eye(H) - torch.diag(torch.ones(H - 1), -1)  # u[k] - u[k-1]
        self.reset()

    def reset(self):
        self._u: torch.Tensor | None = None  # [H] normalised yaw-rate actions
        self._a_prev = torch.tensor([self.a_v, 0.0])

    def _residuals(self, u, y0, psi0, af0) -> tuple[torch.Tensor, torch.Tensor]:
        """Residual vector [4H] and its Jacobian [4H, H] at ``u``."""
        w, dt, H = self.w, self.dt, self.H
        acts = torch.stack([torch.full_like(u, self.a_v), u], -1)
        traj = rollout(y0, psi0, af0, acts, dt=dt, alpha=self.alpha)
        psi_prev = torch.cat([psi0.reshape(1), traj["psi"][:-1]])
        mid = psi_prev + 0.5 * traj["w"] * dt
        dy_du = self.tril @ ((traj["v"] * dt * torch.cos(mid))[:, None] * self.dmid_du)
        prev = torch.cat([self._a_prev[1:2], u[:-1]])
        scale = 1.0 / H**0.5
        r = torch.cat([self.sq_y * traj["y"], self.sq_psi * traj["psi"], w.r_w**0.5 * traj["w"],
                       w.r_dw**0.5 * (u - prev)]) * scale
        J = torch.cat([self.sq_y[:, None] * dy_du, self.sq_psi[:, None] * self.dpsi_du, w.r_w**0.5 * self.dw_du,
                       w.r_dw**0.5 * self.diff]) * scale
        return r, J

    def __call__(self, offset: float, heading: float, prev_action: torch.Tensor) -> torch.Tensor:
        y0, psi0 = torch.tensor(float(offset)), torch.tensor(float(heading))
        af0 = prev_action.detach().to(torch.float32).reshape(2)
        u = torch.zeros(self.H) if self._u is None else torch.cat([self._u[1:], self._u[-1:]])
        eye = torch.eye(self.H)
        for _ in range(self.iterations):
            r, J = self._residuals(u, y0, psi0, af0)
            step = torch.linalg.solve(J.T @ J + self.damping * eye, -(J.T @ r))
            u = (u + step).clamp(-1.0, 1.0)
        self._u = u
        action = torch.stack([torch.tensor(self.a_v), u[0]])
        self._a_prev = action
        return action


class MPPITracker:
    """G2's controller: MPPI over normalised ``(v, omega)`` sequences with the geometric tracking cost.

    ``iterations`` rounds of ``samples`` Gaussian sequences around the current mean (warm-started by
    shifting the previous mean one step); the ``elites`` lowest-cost sequences are averaged with weights
    ``exp(-(c - c_min) / temperature)`` (costs normalised by their elite range); the std is re-estimated
    from the elites and clamped to ``[std_min, std_max]``. The executed action is the first mean action.
    Sampling uses a seeded ``torch.Generator`` (re-seeded on reset), so runs reproduce.
    """

    def __init__(self, horizon: int = 30, iterations: int = 3, samples: int = 256, elites: int = 48,
                 temperature: float = 0.5, std_init: float = 0.5, std_min: float = 0.05, std_max: float = 2.0,
                 v_target: float = 0.9, seed: int = 0, weights: dict[str, Any] | None = None):
        self.H, self.iterations, self.N, self.K = int(horizon), int(iterations), int(samples), int(elites)
        self.temperature, self.std_init, self.std_min, self.std_max = temperature, std_init, std_min, std_max
        self.v_target, self.seed = float(v_target), int(seed)
        self.w = CostWeights.from_dict(weights)
        self.a_v = normalise_v(self.v_target)
        self.gen = torch.Generator().manual_seed(self.seed)
        self._episodes, self._run = 0, 0
        self.reset()

    def start_run(self, seed: int):
        """A new run from ``seed``: the episode count restarts, so the run's samples depend on its seed alone."""
        self._episodes, self._run = 0, int(seed)
        self.reset()

    def reset(self):
        # one stream per (config seed, run seed, episode of the run; collision resets count as episodes); run 0's
        # streams are the ones this controller drew before runs had seeds
        self.gen.manual_seed(self.seed + 1000003 * self._episodes + 1_000_000_007 * self._run)
        self._episodes += 1
        self._mean = torch.zeros(self.H, 2)
        self._mean[:, 0] = self.a_v
        self._a_prev = torch.tensor([self.a_v, 0.0])

    def __call__(self, offset: float, heading: float, prev_action: torch.Tensor) -> torch.Tensor:
        y0, psi0 = torch.tensor(float(offset)), torch.tensor(float(heading))
        af0 = prev_action.detach().to(torch.float32).reshape(2)
        mean = torch.cat([self._mean[1:], self._mean[-1:]])
        std = torch.full((self.H, 2), self.std_init)
        for _ in range(self.iterations):
            eps = torch.randn(self.N, self.H, 2, generator=self.gen)
            acts = (mean + std * eps).clamp(-1.0, 1.0)
            acts[0] = mean  # keep the current mean among the candidates
            cost = tracking_cost(rollout(y0, psi0, af0, acts), acts, self._a_prev, self.w, self.v_target)
            c_el, idx = torch.topk(cost, self.K, largest=False)
            elite = acts[idx]
            scale = (c_el.max() - c_el.min()).clamp_min(1e-9)
            wts = torch.softmax(-(c_el - c_el.min()) / scale / self.temperature, 0)
            mean = (wts[:, None, None] * elite).sum(0)
            std = ((wts[:, None, None] * (elite - mean) ** 2).sum(0)).sqrt().clamp(self.std_min, self.std_max)
        self._mean = mean
        action = mean[0].clone()
        self._a_prev = action
        return action
