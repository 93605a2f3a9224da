"""Is the return in what the agent sees? The agent's ``Q`` beside readouts fitted afresh to the realised return.

Item 5 of the agent's goals asks corr(Q(h(o), a), realised discounted return) >= 0.5 on held-out training-world
episodes with failures. A low figure has two readings: the value head failed to learn what the latent holds, or
the return is not predictable from what the agent has at that step (a collision many steps ahead that no frame
shows yet). They are told apart here, as :mod:`~.termination_probe` does for the termination head, on the agent's
own episodes (its deterministic planner, :func:`~.loop.episode_stats` with ``keep_steps``):

- ``q``: the agent's own ``Q`` (nothing fitted);
- ``latent_action``: a ridge readout of ``[h(o), a]``, the value's own input;
- ``pose``: a ridge readout of the ground-truth pose (lateral offset and heading error, with their squares and
  product): what perfect perception of the robot's pose *now* would tell;
- ``latent_pose``: both.

Each readout is fitted on the other episodes' steps whose return is known and scored on the held-out third's, so a
readout's correlation is a lower bound on what its input holds; where no readout reaches 0.5, not even with the
true pose, the goal asks for more than one frame and one action tell.

:func:`state_blind_q` is the level at which a ``Q`` that tells no state from another settles under TD learning,
given how often the loss sees a terminal transition: under uniform weighting of the transitions, and under the
weighting TD-MPC2's slices give them (:func:`slice_weights`: an episode's last transition is only ever the last
of a slice, and ``rho`` weighs that position least). A measured ``Q`` that is flat at the second level has learned
the average of its targets and nothing of the states.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from lecrop_torchrl.training.termination_probe import held_out

__all__ = ["FEATURES", "features", "probe_value", "probe_world", "ridge_readout", "slice_weights", "state_blind_q"]

def probe_world(train_cfg: dict[str, Any], *, perception: str | None = None,
                overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The training config whose evaluation world the probe drives: the checkpoint's own (``train_cfg``, a
    ``crop_row`` config as the training loop records it), on ``perception``'s heatmaps if given, with the scenario
    fields ``overrides`` on top of its ``eval_overrides`` (e.g. perturbed starts, so that every arm of an A/B is
    probed on failure-rich episodes from the same seeds). Raises ``ValueError`` naming what is wrong."""
    if not train_cfg or train_cfg.get("env", {}).get("name") != "crop_row":
        raise ValueError("the checkpoint does not record a crop_row training config (extra.config.env)")
    cfg = {**train_cfg, "env": dict(train_cfg["env"])}
    if perception:
        cfg["env"]["perception"] = str(perception)
    if overrides is not None and not isinstance(overrides, dict):
        raise ValueError(f"overrides={overrides!r}: expected a mapping of scenario fields")
    if overrides:
        cfg["eval_overrides"] = {**(train_cfg.get("eval_overrides") or {}), **overrides}
    return cfg


#: the inputs a readout can be fitted on (see the module's docstring)
FEATURES = ("latent_action", "pose", "latent_pose")
#: the ridge penalties tried (on standardised inputs), the best chosen by cross-validation over episodes
ALPHAS = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, 1e4)


def features(steps: dict[str, torch.Tensor], name: str) -> np.ndarray:
    """The input ``name`` (one of :data:`FEATURES`) of each kept step, [N, d]."""
    if name not in FEATURES:
        raise ValueError(f"feature {name!r}: expected one of {FEATURES}")
    parts = []
    if name in ("latent_action", "latent_pose"):
        parts += [steps["latent"], steps["action"]]
    if name in ("pose", "latent_pose"):
        missing = [k for k in ("offset", "heading_error") if k not in steps]
        if missing:
            raise ValueError(f"feature {name!r} needs the steps' ground truth {missing} (info_keys of episode_stats)")
        off, head = steps["offset"].reshape(-1, 1), steps["heading_error"].reshape(-1, 1)
        parts += [off, head, off**2, head**2, off * head]
    return torch.cat([p.reshape(len(p), -1).float() for p in parts], dim=1).numpy().astype(np.float64)


def _ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, ...]:
    # closed-form ridge on standardised inputs: one linear solve, not worth a scikit-learn dependency
    mu, sd = x.mean(0), x.std(0) + 1e-8
    xs = (x - mu) / sd
    w = np.linalg.solve(xs.T @ xs + alpha * np.eye(x.shape[1]), xs.T @ (y - y.mean()))
    return mu, sd, w, y.mean()


def _ridge_predict(model: tuple[np.ndarray, ...], x: np.ndarray) -> np.ndarray:
    mu, sd, w, b = model
    return ((x - mu) / sd) @ w + b


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 3 or a.std() < 1e-12 or b.std() < 1e-12:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def ridge_readout(x: np.ndarray, y: np.ndarray, episode: np.ndarray, train: np.ndarray, test: np.ndarray,
                  folds: int = 3) -> dict[str, float]:
    """A ridge readout ``x -> y`` fitted on ``train`` (its penalty by ``folds``-fold cross-validation over the
    training episodes), scored on ``test``: ``{"corr", "alpha"}``."""
    eps = np.unique(episode[train])
    if len(eps) < folds:
        raise ValueError(f"a readout needs at least {folds} fitting episodes, got {len(eps)}")
    fold_of = {e: i % folds for i, e in enumerate(eps)}
    fold = np.array([fold_of.get(e, -1) for e in episode])
    best, best_score = ALPHAS[0], -np.inf
    for alpha in ALPHAS:
        preds, truth = [], []
        for k in range(folds):
            fit, val = train & (fold != k), train & (fold == k)
            preds.append(_ridge_predict(_ridge_fit(x[fit], y[fit], alpha), x[val]))
            truth.append(y[val])
        score = _corr(np.concatenate(preds), np.concatenate(truth))
        if np.isfinite(score) and score > best_score:
            best, best_score = alpha, score
    model = _ridge_fit(x[train], y[train], best)
    return {"corr": _corr(_ridge_predict(model, x[test]), y[test]), "alpha": float(best)}


def probe_value(steps: dict[str, torch.Tensor], names: list[str] | tuple[str, ...] = FEATURES) -> dict[str, Any]:
    """The agent's ``Q`` and each readout of ``names`` scored on the held-out episodes' known-return steps.

    ``steps``: :func:`~.loop.episode_stats`'s ``steps`` (with ``episode`` numbering distinct episodes), holding
    ``offset`` and ``heading_error`` for the pose readouts.
    """
    known = steps["known"].numpy()
    episode = steps["episode"].numpy()
    y = steps["ret"].numpy().astype(np.float64)
    test_all = held_out(episode).numpy()
    train, test = known & ~test_all, known & test_all
    n_train, n_test = len(np.unique(episode[train])), len(np.unique(episode[test]))
    if n_train < 3 or n_test < 1:
        raise ValueError(f"{n_train} fitting and {n_test} held-out episodes have steps with a known return (an "
                         "episode ended by a termination, or driven far enough before its cut): drive more "
                         "episodes, or longer ones")
    q = steps["q"].numpy().astype(np.float64)
    out: dict[str, Any] = {
        "steps": {"all": len(y), "known": int(known.sum()), "held_out_known": int(test.sum())},
        "episodes": {"all": int(len(np.unique(episode))), "held_out": int(len(np.unique(episode[test_all])))},
        "q": {"corr": _corr(q[test], y[test]), "corr_all_known": _corr(q[known], y[known]),
              "mean": float(q[known].mean()), "spread_5_95": float(np.subtract(*np.percentile(q[known], [95, 5])))},
        "return": {"mean": float(y[known].mean()), "spread_5_95": float(np.subtract(*np.percentile(y[known], [95, 5])))},
    }
    for name in names:
        out[name] = ridge_readout(features(steps, name), y, episode, train, test)
    return out


def slice_weights(length: int, horizon: int, rho: float) -> np.ndarray:
    """The weight of each transition of an episode of ``length`` transitions in TD-MPC2's value loss, per slice
    drawn from it: slices of ``horizon`` transitions start uniformly at the ``length - horizon + 1`` positions that
    fit (``SliceSampler(strict_length=True)``), and position ``t`` of a slice weighs ``rho ** t``. Zero for an
    episode shorter than a slice (never drawn)."""
    w = np.zeros(length)
    if length < horizon:
        return w
    for t in range(horizon):
        w[t:length - horizon + 1 + t] += rho**t
    return w / (length - horizon + 1)


def state_blind_q(lengths: list[int] | np.ndarray, terminated: list[bool] | np.ndarray, mean_reward: float, *,
                  horizon: int, rho: float, discount: float) -> dict[str, float]:
    """The fixed point ``Q = r̄ + γ (1 - f) Q`` of a ``Q`` that tells no state apart, where ``f`` is the weight of
    the terminal transitions among all in the loss: ``uniform`` (each transition once), ``slices`` (TorchRL's
    ``SliceSampler`` draws an episode uniformly, then a slice in it: :func:`slice_weights` per episode), and
    ``no_termination`` (``r̄ / (1 - γ)``).

    Args:
        lengths: the transitions of each episode.
        terminated: whether each episode ended by a termination (its last transition terminal).
        mean_reward: the mean reward per transition.
    """
    lengths, terminated = np.asarray(lengths, dtype=int), np.asarray(terminated, dtype=bool)
    if lengths.shape != terminated.shape:
        raise ValueError(f"{len(lengths)} episode lengths but {len(terminated)} terminated flags")
    weights = [slice_weights(int(n), horizon, rho) for n in lengths]
    total = float(sum(w.sum() for w in weights))
    f_slices = float(sum(w[-1] for w, end in zip(weights, terminated, strict=True) if end and len(w))) / total \
        if total else 0.0
    f_uniform = float(terminated.sum()) / float(lengths.sum()) if lengths.sum() else 0.0

    def level(f: float) -> float:
        return float(mean_reward / (1.0 - discount * (1.0 - f)))

    return {"uniform": level(f_uniform), "slices": level(f_slices), "no_termination": level(0.0),
            "terminal_share_uniform": f_uniform, "terminal_share_slices": f_slices}
