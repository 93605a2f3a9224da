"""The ``crop_row`` dm_control domain, its scenarios, and its TorchRL wrapping."""

from lecrop_torchrl.envs.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from lecrop_torchrl.envs.torchrl_env import CropRowEnv, make_env, scenario_of

__all__ = ["CropRowEnv", "Scenario", "ScenarioError", "load_scenario", "make_env", "scenario_from_dict", "scenario_of"]
