"""A traced replay of one run: the engine's step on given random numbers, one step at a time.

:func:`replay` feeds the engine's per-step function the random numbers of the reference loop
(:class:`StepNoise`) instead of its own Philox stream, and returns the run with a per-step
trace, so the tests can hold the engine against
:func:`teachermodel.training.reference.train` bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from teachermodel import feedback, runtime
from teachermodel.training.engine import inputs, loop
from teachermodel.training.engine.batch import Runs
from teachermodel.training.engine.parameters import credit, run_parameters, uses_aware
from teachermodel.training.engine.tables import Task, device_tables
from teachermodel.training.qtamer import QTamerConfig
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import STEP_SECONDS

__all__ = ["StepNoise", "replay"]


class StepNoise(NamedTuple):
    """The random numbers of a run, per step ``[G, ...]`` (see :func:`replay`).

    agent [G, 4]: explore, random action, tie, sharing uniforms (as ``QTamer.act``);
    env [G, 2]: the step's outcome uniform and the uniform of the reset that follows an
    episode's end; teacher: :class:`teachermodel.feedback.Noise` of shape [G];
    initial: the uniform of the first reset (a scalar).
    """

    agent: np.ndarray
    env: np.ndarray
    teacher: feedback.Noise
    initial: float


def replay(
    t: Task,
    teacher: SimulatedTeacher | None,
    noise: StepNoise,
    episodes: int,
    config: QTamerConfig | None = None,
    *,
    step_seconds: float = STEP_SECONDS,
):
    """Run one Q-TAMER run on the given random numbers, step by step (for tests).

    Exactly ``len(noise.agent)`` steps are taken (feed the reference's numbers, see
    :class:`StepNoise`). Returns ``(Runs of one run, trace)`` with ``trace`` a tuple of
    per-step arrays ``(state, action, reward, sign, arrivals)``.
    """
    runtime.ensure_configured()
    config = QTamerConfig() if config is None else config
    width = credit(teacher, config, step_seconds).size
    params, delayed = run_parameters(teacher, config, width, step_seconds, t.n_actions)
    params = jax.tree.map(jnp.asarray, params)
    tables = device_tables(t)
    aware = uses_aware(teacher, config)
    static = dict(
        n_states=t.n_states,
        n_actions=t.n_actions,
        limit=t.limit,
        width=width,
        delayed=delayed,
        capacity=int(episodes),
        aware=aware,
    )
    xs = (
        jnp.asarray(noise.agent).T,
        jnp.asarray(noise.env).T,
        feedback.Noise(*(jnp.asarray(x) for x in noise.teacher)),
    )

    @jax.jit  # the tables and parameters are arguments: constants would be folded
    def run(tables, params, initial, xs):
        s0 = inputs.first_above(tables[4], initial)
        carry = loop.initial_carry(tables, params, s0, **static)
        step = loop.make_step(
            tables,
            params,
            trace=True,
            n_actions=t.n_actions,
            limit=t.limit,
            width=width,
            delayed=delayed,
            episodes=int(episodes),
            aware=aware,
        )
        agent, env, teacher = xs
        signs = inputs.responded_signs(teacher, params, t.n_actions)
        xs = inputs.prepare(
            tables,
            params,
            agent,
            env,
            signs,
            teacher.delay_z,
            n_actions=t.n_actions,
            limit=t.limit,
            step_seconds=float(step_seconds),
            delayed=delayed,
        )
        return lax.scan(step, carry, xs)

    carry, trace = run(tables, params, jnp.asarray(noise.initial), xs)
    out = np.asarray(carry["out"])[None, :episodes]
    shape = (1, t.n_states, t.n_actions)
    runs = Runs(
        out[..., 0],
        out[..., 1].astype(np.int64),
        out[..., 2].astype(np.int64),
        np.asarray(carry["q"]).reshape(shape),
        np.asarray(carry["h"]).reshape(shape),
    )
    return runs, tuple(np.asarray(x) for x in trace)
