"""Task environments, their transition tables and optimal values.

Importing this package registers ``teachermodel/CatchSphero-v0`` (the paper's §5.1 robot
catching task) with gymnasium; Taxi comes from gymnasium itself (:func:`taxi_id`).
"""

from __future__ import annotations

import gymnasium as gym

from teachermodel.envs.catch_sphero import ACTION_NAMES, CatchSpheroEnv, decode, encode
from teachermodel.envs.tables import TransitionTable, transition_table
from teachermodel.envs.values import (
    TIE_TOL,
    action_ranks,
    annotate,
    optimal_return,
    policy_return,
    q_star,
    taxi_id,
)

__all__ = [
    "ACTION_NAMES",
    "CATCH_SPHERO_ID",
    "TIE_TOL",
    "CatchSpheroEnv",
    "TransitionTable",
    "action_ranks",
    "annotate",
    "decode",
    "encode",
    "optimal_return",
    "policy_return",
    "q_star",
    "taxi_id",
    "transition_table",
]

CATCH_SPHERO_ID = "teachermodel/CatchSphero-v0"

if CATCH_SPHERO_ID not in gym.registry:  # re-registering warns (and warnings are errors)
    gym.register(
        id=CATCH_SPHERO_ID,
        entry_point="teachermodel.envs.catch_sphero:CatchSpheroEnv",
        max_episode_steps=40,
    )
