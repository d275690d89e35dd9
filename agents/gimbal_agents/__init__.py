"""gimbal_agents: training front ends and agent recipes for gimbal-gym.

This package holds the learning side of the project (the MLP compensator's training front end,
Stable-Baselines3 recipes and their configurations); the simulator itself is ``gimbal_gym``.
"""

from gimbal_gym import __version__

__all__ = ["__version__"]
