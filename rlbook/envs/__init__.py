"""Environments of the course, all with Gymnasium's API.

Importing :mod:`rlbook.envs` registers them with Gymnasium:

* ``gymnasium.make("rlbook/GridWorld-v0", rows=…, cols=…, …)`` -- :class:`GridWorldEnv`;
* ``"rlbook/GridWorldExample3.5-v0"`` and ``"rlbook/GridWorldExample4.1-v0"`` --
  Sutton & Barto's Examples 3.5 and 4.1;
* ``"rlbook/WalkingRobot-v0"`` -- :class:`WalkingRobotEnv` (chapters 1-2);
* ``"rlbook/CS229CartPole-v0"`` -- :class:`rlbook.envs.cartpole.CS229CartPoleEnv`
  (chapter 8).

:class:`TwoStepMDP` (chapter 6) is not a Gymnasium environment: it samples whole
episodes in arrays and knows its exact policy gradient.
"""

import gymnasium as gym

from rlbook.envs.gridworld import GridWorldEnv, example_3_5, example_4_1
from rlbook.envs.lqr import LinearQuadraticEnv
from rlbook.envs.robot import WalkingRobotEnv
from rlbook.envs.two_step import TwoStepMDP

__all__ = [
    "GridWorldEnv",
    "LinearQuadraticEnv",
    "TwoStepMDP",
    "WalkingRobotEnv",
    "example_3_5",
    "example_4_1",
]

_REGISTERED = {
    "rlbook/GridWorld-v0": "rlbook.envs.gridworld:GridWorldEnv",
    "rlbook/GridWorldExample3.5-v0": "rlbook.envs.gridworld:example_3_5",
    "rlbook/GridWorldExample4.1-v0": "rlbook.envs.gridworld:example_4_1",
    "rlbook/WalkingRobot-v0": "rlbook.envs.robot:WalkingRobotEnv",
    "rlbook/CS229CartPole-v0": "rlbook.envs.cartpole:CS229CartPoleEnv",
}
for _id, _entry in _REGISTERED.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry)
