"""The actions each press can answer, for the `teachermodel.feedback.attribution` likelihood:
what depends only on the data (JAX, jit-able; once per fit).

A press at ``tau`` can answer an action that started before it (``t_i < tau``) at most
``max_delay`` seconds earlier.  The recursion holds, for each press, a *band* of the ``K``
latest actions that started before it: `attribution_band` is the smallest ``K`` that holds
every action any press can answer (computed from concrete data, before ``jit``), and
`prepare_attribution` computes, once per fit, which of those candidates each press may
answer, the delays, and the indices the recursion moves its states by (`AttributionData`).
Inputs as in `teachermodel.feedback.likelihood` (padded batches of sessions).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel.feedback.likelihood import prepare_batch

__all__ = ["AttributionData", "attribution_band", "prepare_attribution"]

Array = Any


def attribution_band(
    t_start, press_time, *, action_mask=None, press_mask=None, max_delay=math.inf
) -> int:
    """The band the `attribution` recursion needs for these (concrete) sessions: the largest
    number of actions any valid press can answer (started before it, at most ``max_delay``
    seconds before it); at least 1. Pass it as ``band`` when calling under ``jit``."""
    t = np.atleast_2d(np.asarray(t_start, dtype=float))
    tau = np.atleast_2d(np.asarray(press_time, dtype=float))
    amask = np.ones(t.shape, bool) if action_mask is None else np.atleast_2d(action_mask)
    pmask = np.ones(tau.shape, bool) if press_mask is None else np.atleast_2d(press_mask)
    delta = tau[..., None, :] - t[..., :, None]
    ok = amask[..., :, None] & pmask[..., None, :] & (delta > 0) & (delta <= max_delay)
    return max(1, int(ok.sum(-2).max(initial=0)))


@dataclass(frozen=True)
class AttributionData:
    """What the recursion needs from a batch of B sessions (N actions, M presses), computed
    once from the data by `prepare_attribution`; a JAX pytree (``band`` is static).

    Attributes
    ----------
    rank, action_mask : [B, N]
        Action ranks (padding 1) and valid actions.
    value, press_mask : [B, M]
        Press signs (padding +1) and valid presses.
    span : [B]
        Each session's exposure for strays (seconds).
    candidate : [B, M, K] int
        The 0-based actions press j can answer, ``h_j - K + k`` for k = 0..K-1, where h_j
        is the number of actions started before it (clipped into the row).
    allowed : [B, M, K] bool
        Whether press j may answer candidate k (a valid action, ``0 < delay <= max_delay``).
    log_delay : [B, M, K]
        log of the delay of press j after candidate k (0 where not allowed).
    state_index : [B, M, K + 1] int
        Index into the cumulative silent log-weights of the states after press j
        (``b_j + o``, ``b_j = h_j - K``, clipped to [0, N]).
    shift : [B, M] int
        ``b_j - b_{j-1}``: how far the band moves at press j.
    max_delay : float
        The longest delay an answer may have (seconds).
    band : int (static)
        K, the candidates per press.
    """

    rank: Array
    action_mask: Array
    value: Array
    press_mask: Array
    span: Array
    candidate: Array
    allowed: Array
    log_delay: Array
    state_index: Array
    shift: Array
    max_delay: Array
    band: int


jax.tree_util.register_dataclass(
    AttributionData,
    meta_fields=["band"],
    data_fields=[f.name for f in dataclasses.fields(AttributionData) if f.name != "band"],
)


@partial(jax.jit, static_argnames=("band",))
def prepare_attribution(
    rank,
    t_start,
    press_time,
    press_value,
    *,
    action_mask=None,
    press_mask=None,
    span=None,
    max_delay=math.inf,
    band: int,
) -> AttributionData:
    """`AttributionData` of padded sessions [B, N] / [B, M] (1-D: one session), for a
    recursion of ``band`` candidates per press (at least `attribution_band` of the data)."""
    rank, t, amask, tau, phi, pmask, span = prepare_batch(
        rank, t_start, press_time, press_value, action_mask, press_mask, span
    )
    n = t.shape[-1]
    t_key = jnp.where(amask, t, jnp.inf)
    h = jax.vmap(partial(jnp.searchsorted, side="left"))(t_key, jnp.where(pmask, tau, -jnp.inf))
    h = jax.lax.cummax(jnp.where(pmask, h, 0), axis=1)  # padding repeats the last
    c = h[..., None] - band + jnp.arange(band)  # 0-based candidate actions [B, M, K]
    ci = jnp.clip(c, 0, max(n - 1, 0))
    delta = tau[..., None] - jnp.take_along_axis(t[:, None, :], ci, -1)
    allowed = pmask[..., None] & (c >= 0) & (c < h[..., None]) & (delta <= max_delay)
    b = h - band
    b_prev = jnp.concatenate([jnp.full((b.shape[0], 1), -band), b[:, :-1]], -1)
    return AttributionData(
        rank=rank,
        action_mask=amask,
        value=phi,
        press_mask=pmask,
        span=span,
        candidate=ci,
        allowed=allowed,
        log_delay=jnp.log(jnp.where(allowed, delta, 1.0)),
        state_index=jnp.clip(b[..., None] + jnp.arange(band + 1), 0, n),
        shift=b - b_prev,
        max_delay=jnp.asarray(max_delay, dtype=float),
        band=band,
    )
