"""The teacher-aware rule's updates in the JAX engine (one run's step, inside ``lax.scan``).

The same arithmetic as :mod:`teachermodel.training.aware` (the reference), term by term in
the same order, each product that enters a sum rounded first
(:func:`teachermodel.training.engine.loop.rounded`), so a replay of the reference's random
numbers gives its posterior, H and Q tables bit for bit. ``post [S*A, K]`` holds each
action's posterior over its rank, ``h [S*A]`` its expected rank less ½, ``table [4, K]`` the
believed ``P(+1 | k)``, ``P(-1 | k)``, ``P(none | k)`` and the ranks
(:func:`teachermodel.training.aware.outcome_table`).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

__all__ = ["press", "presses", "silence"]


def _dot(row, values, zero, rounded):
    total = 0.0
    for k in range(row.shape[0]):
        total = total + rounded(row[k] * values[k], zero)
    return total


def _set_row(post, h, j, new, table, zero, rounded, update):
    """Renormalise ``new`` into row ``j`` and set ``h[j]``, where ``update``."""
    total = 0.0
    for k in range(new.shape[0]):
        total = total + new[k]
    row = new / jnp.where(update, total, 1.0)
    hj = _dot(row, table[3], zero, rounded)
    post = post.at[j].set(jnp.where(update, row, post[j]))
    h = h.at[j].set(jnp.where(update, hj, h[j]))
    return post, h


def silence(post, h, j, answered, table, update, zero, rounded):
    """The silence evidence of row ``j`` with answered mass ``answered``, where
    ``update`` (and the mass is below 1)."""
    m = jnp.minimum(answered, 1.0)
    new = rounded(post[j] * (m + rounded((1.0 - m) * table[2], zero)), zero)
    return _set_row(post, h, j, new, table, zero, rounded, update & (m < 1.0))


def press(post, h, got, hist, credit, valid, plus, table, zero, rounded):
    """One press (``plus``: its sign is +1) over the window ``hist [W]`` (newest first) with
    the kernel ``credit [W]`` where ``valid [W]``; ``got [W]`` the answered masses."""
    like = jnp.where(plus, table[0], table[1])
    width = hist.shape[0]
    share = [jnp.where(valid[d], rounded(credit[d] * _dot(post[hist[d]], like, zero, rounded),
                                         zero), 0.0) for d in range(width)]
    z = 0.0
    for d in range(width):
        z = z + share[d]
    some = z > 0.0
    safe = jnp.where(some, z, 1.0)
    for d in range(width):
        j = hist[d]
        update = some & valid[d] & (credit[d] > 0.0)
        factor = rounded(credit[d] * like, zero) + (z - share[d])
        post, h = _set_row(post, h, j, rounded(post[j] * factor, zero), table, zero, rounded,
                           update)
        got = got.at[d].set(jnp.where(update, got[d] + share[d] / safe, got[d]))
    return post, h, got


def presses(post, h, got, hist, credit, valid, count, n_plus, table, zero, rounded):
    """``count`` presses arriving at one step, one after the other, the ``n_plus`` +1s
    first."""

    def body(k, state):
        return press(*state, hist, credit, valid, k < n_plus, table, zero, rounded)

    return lax.fori_loop(0, count, body, (post, h, got))
