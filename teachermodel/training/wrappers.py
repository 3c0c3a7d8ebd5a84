"""Gymnasium wrappers: a simulated teacher's (delayed) feedback delivered in ``info``."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from teachermodel.training.teacher import SimulatedTeacher

__all__ = ["STEP_SECONDS", "FeedbackEvent", "FeedbackWrapper", "delay_steps", "teacher_rng"]

STEP_SECONDS = 1.2
"""The duration of one env step in seconds: the study's action time (1.2 s), the default of
every training entry point (the wrapper, both engines, the credit kernel, sweeps and
robustness plans)."""


class FeedbackEvent(NamedTuple):
    """One press delivered to the agent.

    value: +1 or -1. step: episode step index (0-based) of the action it answers.
    delay: seconds from that action's start to the press. late: delivered at episode end
    before its time (the episode ended while it was pending).
    """

    value: int
    step: int
    delay: float
    late: bool = False


def delay_steps(delay, step_seconds: float):
    """Steps after its action at which a press of ``delay`` seconds arrives:
    ``floor(delay / step_seconds)`` (0: in the same step's info). Works on arrays."""
    return np.floor(np.asarray(delay, dtype=float) / step_seconds).astype(np.int64)


def teacher_rng(seed: int | None) -> np.random.Generator:
    """The teacher's generator for ``reset(seed=seed)``: the first child of
    ``SeedSequence(seed)``, so it never replays the env's own ``np_random`` stream (gymnasium
    seeds that from ``SeedSequence(seed)`` itself)."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])


class FeedbackWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds a simulated teacher's feedback, with its delays, to ``info["feedback"]``.

    ## Description
    On each ``step(action)`` the teacher reacts to (the state before the step, ``action``)
    with :meth:`SimulatedTeacher.feedback` on the action's rank ``rank[state, action]``
    (``rank, optimal = teachermodel.envs.action_ranks(q)``). A press of sign ``value`` made
    ``delay`` seconds after the action's start arrives ``floor(delay / step_seconds)`` steps
    later (:func:`delay_steps`): a delay below ``step_seconds`` is delivered in the info of
    the same step. The wrapper changes nothing else (observation, reward, termination).

    ## Info
    ``info["feedback"]``: a new list on every ``reset`` and ``step`` (empty after ``reset``)
    of the :class:`FeedbackEvent` ``(value, step, delay, late)`` delivered now, ordered by
    press time ``step * step_seconds + delay``.

    ## Episode End
    Feedback still pending when the episode ends (termination or truncation) is delivered
    with the final step's info, flagged ``late=True``, so no press is silently lost; nothing
    carries over into the next episode (``reset`` clears the queue as well).

    ## Arguments
    - ``env``: a gymnasium env with ``Discrete`` observations (the state index) and actions.
    - ``teacher``: a :class:`SimulatedTeacher` with ``n_actions == env.action_space.n``.
    - ``q``: optimal action values ``[n_states, n_actions]``; default
      ``teachermodel.envs.q_star(env)`` (value iteration on ``env.unwrapped.P``).
    - ``step_seconds``: duration of one step in seconds (default :data:`STEP_SECONDS`).
    - ``seed``: seeds the teacher's generator until the first ``reset(seed=...)``.

    ## Randomness
    The teacher draws from its own ``numpy.random.Generator``; ``reset(seed=s)`` reseeds it
    with :func:`teacher_rng` ``(s)`` (and passes ``s`` on to the env), so the same seed and
    actions give the same feedback stream. ``reset()`` without a seed keeps the stream going.

    ## Version History
    - v1: initial version.
    """

    def __init__(
        self,
        env: gym.Env,
        teacher: SimulatedTeacher,
        q: np.ndarray | None = None,
        step_seconds: float = STEP_SECONDS,
        seed: int | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, teacher=teacher, q=q, step_seconds=step_seconds, seed=seed
        )
        gym.Wrapper.__init__(self, env)
        if not isinstance(env.observation_space, gym.spaces.Discrete) or not isinstance(
            env.action_space, gym.spaces.Discrete
        ):
            raise TypeError("FeedbackWrapper needs Discrete observation and action spaces")
        n_states, n_actions = int(env.observation_space.n), int(env.action_space.n)
        if not isinstance(teacher, SimulatedTeacher):
            raise TypeError(f"teacher must be a SimulatedTeacher, got {type(teacher).__name__}")
        if teacher.n_actions != n_actions:
            raise ValueError(
                f"the teacher is for {teacher.n_actions} actions, the env has {n_actions}"
            )
        if not (math.isfinite(step_seconds) and step_seconds > 0):
            raise ValueError(f"step_seconds must be a positive number, got {step_seconds}")
        from teachermodel import envs

        q = envs.q_star(env) if q is None else np.asarray(q, dtype=float)
        if q.shape != (n_states, n_actions):
            raise ValueError(f"q must have shape {(n_states, n_actions)}, got {q.shape}")
        rank, optimal = envs.action_ranks(q)
        rank.setflags(write=False)
        optimal.setflags(write=False)
        self.teacher = teacher
        self.step_seconds = float(step_seconds)
        self.rank = rank
        self.optimal = optimal
        self._rng = teacher_rng(seed)
        self._state: int | None = None
        self._step = 0
        self._pending: list[tuple[int, float, FeedbackEvent]] = []  # (arrival, press time, ev)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the env (and, with ``seed``, the teacher's generator); no feedback yet."""
        if seed is not None:
            self._rng = teacher_rng(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._state, self._step, self._pending = int(obs), 0, []
        info = dict(info)
        info["feedback"] = []
        return obs, info

    def step(self, action):
        """Step the env; ``info["feedback"]`` lists the presses arriving at this step."""
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        state, step, action_index = self._state, self._step, int(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        value, delay = self.teacher.feedback(self.rank[state, action_index], self._rng)
        if value != 0:
            arrival = step + int(delay_steps(delay, self.step_seconds))
            event = FeedbackEvent(value=value, step=step, delay=delay)
            self._pending.append((arrival, step * self.step_seconds + delay, event))
        done = terminated or truncated
        due = [p for p in self._pending if done or p[0] <= step]
        self._pending = [p for p in self._pending if not (done or p[0] <= step)]
        due.sort(key=lambda p: p[1])
        info = dict(info)
        info["feedback"] = [ev._replace(late=arrival > step) for arrival, _, ev in due]
        self._state, self._step = int(obs), step + 1
        return obs, reward, terminated, truncated, info
