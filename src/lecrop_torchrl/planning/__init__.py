"""Latent-space MPPI planning over the TD-MPC2 world model."""

from .mppi import PLAN_KEYS, BatchedTdMpc2Planner

__all__ = ["PLAN_KEYS", "BatchedTdMpc2Planner"]
