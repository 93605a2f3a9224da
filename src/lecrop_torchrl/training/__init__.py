"""Training the agent: the loop (on TorchRL's collector and replay buffer), its envs, seed actions and shipping."""

from lecrop_torchrl.training.loop import (
    AgentTraining,
    TrainingDiverged,
    episode_returns,
    episode_stats,
    train_agent,
)

__all__ = ["AgentTraining", "TrainingDiverged", "episode_returns", "episode_stats", "train_agent"]
