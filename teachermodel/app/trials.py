"""The recorded robot trajectories the study app replays, and each participant's trial plan.

The robot is the simulated study's (`teachermodel.study.robot`: a partly trained Q-learner on
``teachermodel/CatchSphero-v0``, its epsilon-greedy episodes recorded with
`teachermodel.study.robot.record_trajectories`), so the app replays the same trajectories as
``teachermodel simulate-study --seed S`` with the same seed.  Timing follows the design of the
population file: each move lasts ``action_duration`` seconds (1.2 s), the catch
``catch_duration``, then a pause of ``gap``; ``time_scale`` multiplies all three (1 for a
study; the tests use a small value so a trial takes a second or two).

A participant's plan is a short practice trial (the first `PRACTICE_STEPS` actions of the
shortest trajectory; kept in the database, left out of the exported study, as in the paper)
followed by ``trials`` trials, each trajectory equally often in an order seeded by the
participant id.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PRACTICE",
    "PRACTICE_STEPS",
    "Robot",
    "Step",
    "Task",
    "Trajectory",
    "load_robot",
    "load_task",
]

PRACTICE = "practice"
"""The session name of the practice trial."""

PRACTICE_STEPS = 6
"""Actions in the practice trial."""


@dataclass(frozen=True)
class Step:
    """One recorded action: state, action, nominal start and duration (s), where things are.

    ``arm``/``sphero`` are the cells before the action, ``arm_after`` the arm's cell after it;
    ``rank`` is the action's rank under ``q_star`` (the slider page's simulated teacher needs
    it; the feedback page is never sent it).
    """

    state: int
    action: int
    t_start: float
    duration: float
    arm: tuple[int, int]
    sphero: tuple[int, int]
    arm_after: tuple[int, int]
    rank: float

    def public(self) -> dict:
        """What a participant page may see (no rank)."""
        return {
            "state": self.state,
            "action": self.action,
            "t_start": self.t_start,
            "duration": self.duration,
            "arm": self.arm,
            "sphero": self.sphero,
            "arm_after": self.arm_after,
        }


@dataclass(frozen=True)
class Trajectory:
    """A recorded episode: its index among the recordings and its steps."""

    index: int
    steps: tuple[Step, ...]

    def public(self) -> dict:
        """The JSON a participant page replays."""
        return {"trajectory": self.index, "steps": [s.public() for s in self.steps]}


@dataclass(frozen=True)
class Task:
    """What ``study.toml`` says: the gymnasium id, the action count, the duration of a move in
    seconds (after ``time_scale``)."""

    env_id: str
    n_actions: int
    action_duration: float


@dataclass(frozen=True)
class Robot:
    """The recorded trajectories and the task they were recorded on.

    Attributes
    ----------
    task
        The task (`Task`).
    n_states
        The task's state count.
    trajectories
        The recorded episodes.
    practice
        The practice trial (a prefix of the shortest episode).
    """

    task: Task
    n_states: int
    trajectories: tuple[Trajectory, ...]
    practice: Trajectory

    def plan(self, participant: str, trials: int) -> list[tuple[str, Trajectory]]:
        """``(session, trajectory)`` pairs: the practice, then ``T01`` … ``T<trials>``."""
        digest = hashlib.sha256(participant.encode()).digest()
        rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
        order = rng.permutation(np.resize(np.arange(len(self.trajectories)), trials))
        width = max(2, len(str(trials)))
        return [(PRACTICE, self.practice)] + [
            (f"T{k + 1:0{width}d}", self.trajectories[int(j)]) for k, j in enumerate(order)
        ]


def load_task(time_scale: float = 1.0, population=None) -> Task:
    """The `Task` of a population file's ``[design]`` (default
    `teachermodel.study.population.POPULATION_FILE`) with durations times ``time_scale``."""
    import gymnasium as gym

    import teachermodel.envs  # noqa: F401  (registers the task)
    from teachermodel.study.population import load_population

    design = load_population(population).design
    env = gym.make(design.env_id)
    n_actions = int(env.action_space.n)
    env.close()
    return Task(design.env_id, n_actions, design.action_duration * time_scale)


def load_robot(seed: int = 0, time_scale: float = 1.0, population=None) -> Robot:
    """Record the robot's trajectories as ``simulate-study --seed seed`` does.

    Parameters
    ----------
    seed
        The study seed (its first spawned stream seeds the robot, as in `simulate`).
    time_scale
        Factor on every duration and pause (> 0; 1 in a real study).
    population
        A population file (default `teachermodel.study.population.POPULATION_FILE`): its
        ``[design]`` gives the task, the robot's training and the timing.
    """
    import gymnasium as gym

    from teachermodel.envs import action_ranks, decode, q_star
    from teachermodel.envs.catch_sphero import CATCH, MOVES
    from teachermodel.study.population import load_population
    from teachermodel.study.robot import record_trajectories

    if not time_scale > 0:
        raise ValueError(f"time_scale must be > 0, got {time_scale}")
    design = load_population(population).design
    recorded = record_trajectories(design, np.random.SeedSequence(seed).spawn(5)[0])
    q = q_star(design.env_id)
    ranks, _ = action_ranks(q)
    env = gym.make(design.env_id)
    size = int(env.unwrapped.size)
    env.close()

    def clip(v: int) -> int:
        return min(max(v, 0), size - 1)

    trajectories = []
    for index, frame in enumerate(recorded):
        steps, t = [], 0.0
        for state, action in zip(frame["state"], frame["action"], strict=True):
            p_x, p_y, d_x, d_y = decode(int(state), size)
            move = MOVES[int(action)]
            duration = design.catch_duration if action == CATCH else design.action_duration
            steps.append(
                Step(
                    int(state),
                    int(action),
                    round(t * time_scale, 6),
                    round(duration * time_scale, 6),
                    (p_x, p_y),
                    (p_x + d_x, p_y + d_y),
                    (clip(p_x + move[0]), clip(p_y + move[1])),
                    float(ranks[int(state), int(action)]),
                )
            )
            t += duration + design.gap
        trajectories.append(Trajectory(index, tuple(steps)))
    shortest = min(trajectories, key=lambda tr: len(tr.steps))
    practice = Trajectory(shortest.index, shortest.steps[:PRACTICE_STEPS])
    return Robot(load_task(time_scale, population), int(q.shape[0]), tuple(trajectories), practice)
