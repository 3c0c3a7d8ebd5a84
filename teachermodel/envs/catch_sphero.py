"""The robot-catching task of the paper's user study (§5.1) as a tabular gymnasium env."""

from __future__ import annotations

from io import StringIO

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.utils import categorical_sample

__all__ = [
    "ACTION_NAMES",
    "BACKWARD",
    "CATCH",
    "CATCH_REWARD",
    "FORWARD",
    "LEFT",
    "MISS_REWARD",
    "RIGHT",
    "STEP_REWARD",
    "CatchSpheroEnv",
    "decode",
    "encode",
]

CATCH, FORWARD, BACKWARD, LEFT, RIGHT = range(5)
ACTION_NAMES = ("catch", "forward", "backward", "left", "right")
#: (dx, dy) of the end effector for each action; catching does not move it.
MOVES = ((0, 0), (0, 1), (0, -1), (-1, 0), (1, 0))
CATCH_REWARD, MISS_REWARD, STEP_REWARD = 100.0, -100.0, -1.0


def encode(p_x: int, p_y: int, d_x: int, d_y: int, size: int = 5) -> int:
    """The state index of end effector ``(p_x, p_y)`` at offset ``(d_x, d_y)`` from the Sphero.

    ``d = sphero - end effector``; the index is ``((p_x * size + p_y) * size + s_x) * size + s_y``
    with ``(s_x, s_y) = p + d`` the Sphero's cell, so each of the ``size**4`` indices is valid.
    """
    s_x, s_y = p_x + d_x, p_y + d_y
    if not all(0 <= c < size for c in (p_x, p_y, s_x, s_y)):
        raise ValueError(f"({p_x}, {p_y}, {d_x}, {d_y}) is outside a {size}x{size} workspace")
    return ((p_x * size + p_y) * size + s_x) * size + s_y


def decode(state: int, size: int = 5) -> tuple[int, int, int, int]:
    """``(p_x, p_y, d_x, d_y)`` of a state index (the inverse of :func:`encode`)."""
    if not 0 <= state < size**4:
        raise ValueError(f"state {state} is outside [0, {size**4 - 1}]")
    rest, s_y = divmod(int(state), size)
    rest, s_x = divmod(rest, size)
    p_x, p_y = divmod(rest, size)
    return p_x, p_y, s_x - p_x, s_y - p_y


class CatchSpheroEnv(gym.Env):
    """A robot arm holding a cup learns to put it down over a Sphero robot (paper §5.1).

    ## Description
    The end effector of a Kinova arm moves over a ``size x size`` grid workspace (default 5x5);
    a Sphero BOLT sits still on one cell for the whole episode. The arm starts at its home
    cell, the middle of the edge nearest its base, ``(size // 2, 0)``, and must move over the
    Sphero and catch it (put the cup down). Coordinates: ``x`` grows to the right, ``y`` grows
    forward (away from the base).

    ## Action Space
    ``Discrete(5)``:
    - 0: catch (put the cup down where the arm is; it does not move)
    - 1: forward (``y + 1``)
    - 2: backward (``y - 1``)
    - 3: left (``x - 1``)
    - 4: right (``x + 1``)

    A move against the workspace edge leaves the arm where it is (and costs a step).

    ## Observation Space
    ``Discrete(size**4)`` (625 for 5x5): the state ``(p_x, p_y, d_x, d_y)``, end-effector
    position ``p`` and offset ``d = sphero - p``, encoded as
    ``((p_x * size + p_y) * size + s_x) * size + s_y`` with ``s = p + d`` the Sphero's cell.
    Use ``env.unwrapped.encode(p_x, p_y, d_x, d_y)`` and ``env.unwrapped.decode(state)``.

    ## Starting State
    The arm at home ``(size // 2, 0)``; the Sphero on a cell drawn uniformly from all
    ``size**2`` cells with ``self.np_random`` (so ``reset(seed=...)`` reproduces it). In
    1/``size**2`` of the episodes the Sphero is under the home cell and one catch ends it.

    ## Rewards
    Each step yields exactly one of:
    - +100: catch with the arm over the Sphero (``d = (0, 0)``); the episode ends;
    - -100: catch anywhere else (a missed catch); the episode goes on, nothing moves;
    - -1: any move (including a blocked one).

    A successful catch gives +100, not 99: the -1 step cost applies to moves only.

    ## Episode End
    - Termination: a successful catch.
    - Truncation: ``gymnasium.make("teachermodel/CatchSphero-v0")`` wraps the env in
      ``TimeLimit(max_episode_steps=40)`` (the study's 40 steps), like toy-text envs; the env
      itself (``env.unwrapped``, and its ``P``) has no clock, so ``P`` is a stationary model.

    ## Information
    ``info = {"prob": 1.0}`` (the transition's probability, as in toy-text envs).

    ## Transition table
    ``P[s][a] = [(1.0, next_state, reward, terminated)]``: the task is deterministic given
    the Sphero's cell; ``initial_state_distrib`` is the distribution ``reset`` samples from.
    ``step`` samples from ``P``, so the two cannot disagree.

    ## Arguments
    ``gymnasium.make("teachermodel/CatchSphero-v0", size=5, render_mode=None)``
    - ``size``: side of the square workspace in cells (>= 2).
    - ``render_mode``: ``None`` or ``"ansi"`` (a text grid: ``A`` arm, ``S`` Sphero, ``@`` arm
      over the Sphero; the far edge on top).

    ## Version History
    - v0: initial version (5x5 workspace, home at the near edge's middle, 40 steps).
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, size: int = 5, render_mode: str | None = None):
        if size < 2:
            raise ValueError(f"size must be >= 2, got {size}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.size = size
        self.render_mode = render_mode
        self.home = (size // 2, 0)
        n_states = size**4
        self.observation_space = spaces.Discrete(n_states)
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.P = {s: {a: self._outcomes(s, a) for a in range(len(MOVES))} for s in range(n_states)}
        self.initial_state_distrib = np.zeros(n_states)
        for s_x in range(size):
            for s_y in range(size):
                d = (s_x - self.home[0], s_y - self.home[1])
                self.initial_state_distrib[self.encode(*self.home, *d)] = 1.0
        self.initial_state_distrib /= self.initial_state_distrib.sum()
        self.s: int | None = None
        self.lastaction: int | None = None

    def encode(self, p_x: int, p_y: int, d_x: int, d_y: int) -> int:
        """State index of ``(p_x, p_y, d_x, d_y)`` (see :func:`encode`)."""
        return encode(p_x, p_y, d_x, d_y, self.size)

    def decode(self, state: int) -> tuple[int, int, int, int]:
        """``(p_x, p_y, d_x, d_y)`` of a state index (see :func:`decode`)."""
        return decode(state, self.size)

    def _outcomes(self, state: int, action: int) -> list[tuple[float, int, float, bool]]:
        p_x, p_y, d_x, d_y = self.decode(state)
        if action == CATCH:
            if d_x == 0 and d_y == 0:
                return [(1.0, state, CATCH_REWARD, True)]
            return [(1.0, state, MISS_REWARD, False)]
        m_x, m_y = MOVES[action]
        s_x, s_y = p_x + d_x, p_y + d_y
        q_x = min(max(p_x + m_x, 0), self.size - 1)
        q_y = min(max(p_y + m_y, 0), self.size - 1)
        return [(1.0, self.encode(q_x, q_y, s_x - q_x, s_y - q_y), STEP_REWARD, False)]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode from the initial-state distribution (gymnasium API)."""
        super().reset(seed=seed)
        self.s = int(categorical_sample(self.initial_state_distrib, self.np_random))
        self.lastaction = None
        return self.s, {"prob": 1.0}

    def step(self, action):
        """Move by the transition table (gymnasium API); ``info["prob"]`` is the outcome's."""
        if self.s is None:
            raise RuntimeError("call reset() before step()")
        outcomes = self.P[self.s][int(action)]
        i = categorical_sample([p for p, *_ in outcomes], self.np_random)
        prob, s, reward, terminated = outcomes[i]
        self.s, self.lastaction = int(s), int(action)
        return self.s, reward, terminated, False, {"prob": prob}

    def render(self):
        """The state as text (``render_mode="ansi"``)."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; "
                'use gymnasium.make("teachermodel/CatchSphero-v0", render_mode="ansi")'
            )
            return None
        return self._render_text()

    def _render_text(self) -> str:
        out = StringIO()
        if self.s is None:
            return "(not reset)\n"
        p_x, p_y, d_x, d_y = self.decode(self.s)
        sphero = (p_x + d_x, p_y + d_y)
        for y in reversed(range(self.size)):
            cells = []
            for x in range(self.size):
                arm, ball = (x, y) == (p_x, p_y), (x, y) == sphero
                cells.append("@" if arm and ball else "A" if arm else "S" if ball else ".")
            out.write(" ".join(cells) + "\n")
        if self.lastaction is not None:
            out.write(f"  ({ACTION_NAMES[self.lastaction].capitalize()})\n")
        return out.getvalue()
