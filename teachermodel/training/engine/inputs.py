"""The inputs of the engine's per-run loop (:mod:`teachermodel.training.engine.loop`): all
that a run's steps read and that does not depend on what its agent does, computed in bulk.

:func:`draw` gives a chunk's uniforms and normals from the run's Philox stream
(:func:`initial_uniform` the first reset's), :func:`drawn_signs` the teacher's answer to every
rank from them (:func:`responded_signs`: the answer of ``feedback.respond`` on replayed
numbers), :func:`prepare` the scan's rows; :func:`first_above` is ``categorical_sample``'s
choice.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

from teachermodel import feedback
from teachermodel.training.engine import philox

__all__ = ["draw", "drawn_signs", "first_above", "initial_uniform", "prepare", "responded_signs"]


def first_above(cum, u):
    """``numpy.argmax(cum > u)``: first index whose cumulative probability exceeds ``u``
    (0 when none does, as ``categorical_sample``)."""
    i = jnp.searchsorted(cum, u, side="right")
    return jnp.where(i >= cum.shape[0], 0, i)


def draw(key, n, start):
    """The agent-independent noise of steps ``start … start + n - 1`` (``n`` even) of the run
    of ``key`` (``uint32 [2]``), in bulk: per step two Philox blocks (counter ``(step, block,
    0, 0)``), eight uniforms. Returns ``u [7, n]`` (explore, random action, tie, sharing: the
    agent's; the env outcome and the reset; the teacher's answer) and ``z [n]``, standard
    normals by Box-Muller from the eighth uniforms of steps ``2m`` and ``2m + 1``."""
    step = jnp.asarray(start, dtype=jnp.uint32) + jnp.arange(n, dtype=jnp.uint32)
    blocks = jnp.arange(2, dtype=jnp.uint32)[:, None]
    # the barrier keeps the four words of a block one computation (else each user redoes it)
    words = lax.optimization_barrier(philox.philox4x32((step, blocks, 0, 0), key))
    u = philox.to_unit(jnp.concatenate(words))
    radius = jnp.sqrt(-2.0 * jnp.log1p(-u[7, 0::2]))
    angle = (2.0 * jnp.pi) * u[7, 1::2]
    z = jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle)], axis=1).reshape(n)
    return u[:7], z


def initial_uniform(key):
    """The uniform of a run's first reset (counter ``(0, 0, 1, 0)``, apart from the steps)."""
    return philox.to_unit(philox.philox4x32((0, 0, 1, 0), key)[0])


def _pack(code):
    """Per step the signs + 1 of all ranks ``[n, |A|]`` as one integer, two bits a rank."""
    return (code.astype(jnp.int64) << (2 * jnp.arange(code.shape[1]))).sum(axis=1)


def drawn_signs(u, params, n_actions):
    """The teacher's sign for each rank ``k / (|A| - 1)`` of the acted action, from one
    uniform a step (``[n]``), packed (:func:`_pack`): +1 if ``u < P(+1)``, -1 if
    ``u < P(+1) + P(-1)``, else 0, with the probabilities of
    :func:`teachermodel.feedback.outcome_probabilities`. The step uses one rank's sign, whose
    law is that of :func:`teachermodel.feedback.respond` (the ranks of one step are coupled
    otherwise, which no step sees)."""
    grid = jnp.arange(n_actions) / (n_actions - 1)
    p_plus, p_minus, _ = feedback.outcome_probabilities(
        params.attributes, grid, params.kappa, n_actions
    )
    plus = u[:, None] < p_plus
    minus = ~plus & (u[:, None] < p_plus + p_minus)
    return _pack(1 + plus.astype(jnp.int64) - minus)


def responded_signs(noise, params, n_actions):
    """The signs of :func:`teachermodel.feedback.respond` on ``noise`` (``[n]`` each) for
    every rank, packed as :func:`drawn_signs` (the replay of the reference's numbers)."""
    grid = jnp.arange(n_actions) / (n_actions - 1)
    wide = feedback.Noise(*(x[:, None] for x in noise))
    sign, _ = feedback.respond(
        wide, params.attributes, grid[None, :], params.kappa, params.delay_shape, n_actions
    )
    return _pack(sign + 1)


def prepare(tables, params, agent, env, signs, z, *, n_actions, limit, step_seconds, delayed):
    """The scan inputs of ``n`` steps, computed in bulk: everything that does not depend on
    what the agent does, one row ``[7]`` (float64, integers exact) a step.

    From the agent's uniforms ``agent [4, n]`` and the env's ``env [2, n]`` (outcome, reset):
    the random action if the step explores (``floor(u_a |A|)`` where ``u_e < epsilon``, else
    -1), the tie and sharing uniforms, the env outcome uniform, the state a reset after this
    step would draw (as ``categorical_sample``); the packed signs (:func:`drawn_signs`); with
    ``delayed`` the lag of a press from the normals ``z`` (``floor(delay / step_seconds)``
    clipped to ``limit``: any lag past the episode's end means "at the end"), else 0. A
    press's delay does not depend on its sign or rank: it comes from one ``respond`` a step
    whose teacher always presses (frequency 1, bias 1/2).
    """
    explore = jnp.where(agent[0] < params.epsilon, jnp.floor(agent[1] * n_actions), -1.0)
    lag = jnp.zeros_like(z)
    if delayed:
        always = params.attributes._replace(frequency=1.0, bias=0.5)
        silent = jnp.zeros_like(z)
        noise = feedback.Noise(silent, silent, silent, silent, z)
        _, delay = feedback.respond(noise, always, 1.0, params.kappa, params.delay_shape, n_actions)
        lag = jnp.floor(jnp.minimum(delay / step_seconds, limit))
    reset = first_above(tables[4], env[1])
    return jnp.stack(
        [
            explore,
            agent[2],
            agent[3],
            env[0],
            reset.astype(jnp.float64),
            signs.astype(jnp.float64),
            lag,
        ],
        axis=1,
    )
