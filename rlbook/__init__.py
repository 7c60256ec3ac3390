"""rlbook: the helper package of the rlbook reinforcement-learning course.

Modules follow the chapters: :mod:`rlbook.mdp` and :mod:`rlbook.dp` (chapters 2-3),
:mod:`rlbook.envs` (gridworlds, the CS229 cart-pole), :mod:`rlbook.tabular` and
:mod:`rlbook.rollout` (chapter 4), :mod:`rlbook.model_based` (chapter 8), and on top
:mod:`rlbook.plots`, :mod:`rlbook.widgets`, :mod:`rlbook.checks`.
"""

__version__ = "0.1.0"
