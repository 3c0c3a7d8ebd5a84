"""Predictive checks: the §4a statistics of presses simulated from parameter draws.

`statistics` simulates, for every (chain, draw) of prior or posterior draws, one study's
presses with the one §4b sampler (`teachermodel.feedback.sample_presses`) on the study's own
action sequences and returns their §4a statistics (`teachermodel.study.arrays.
section4a_statistics`) per participant; `prior` draws them from a fit spec's prior alone
(the prior predictive a fit file stores, without fitting); `coverage` says how often the
observed statistics of a posterior file fall inside their predictive intervals.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from numpyro.infer import Predictive

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.config import FitConfig
from teachermodel.model.teacher_v2 import STRAY_PLUS, for_drawing, teacher_v2
from teachermodel.study import arrays

__all__ = ["coverage", "max_strays", "prior", "prior_draws", "prior_sampler", "statistics"]

_CHUNK = 64  # draws simulated per call of the compiled simulator (one compile per study)


@partial(jax.jit, static_argnames=("max_strays",))
def _simulate_chunk(keys, attributes, kappa, delay_shape, stray_rate, actions, max_strays):
    """§4a statistics of presses simulated for a chunk of draws ([B] leading axis)."""
    sp = actions.session_participant

    def one(key, attributes, kappa, delay_shape, stray_rate):
        a = feedback.Attributes(*(attributes[sp, k] for k in range(len(ATTRIBUTES))))
        presses = feedback.sample_presses(
            key,
            a,
            kappa[sp],
            delay_shape[sp],
            actions.rank,
            actions.t_start,
            actions.n_actions,
            stray_rate,
            mask=actions.action_mask,
            duration=actions.duration,
            stray_plus=STRAY_PLUS,
            max_strays=max_strays,
        )
        return arrays.section4a_statistics(actions, presses.time, presses.value, presses.mask)

    # lax.map, not vmap: the batched sampler takes 2–3× longer to compile, and compile
    # time, not run time, dominates here
    return jax.lax.map(lambda x: one(*x), (keys, attributes, kappa, delay_shape, stray_rate))


def max_strays(actions, *stray_rates) -> int:
    """Static room for stray presses per session: the 1e-9 upper quantile of the Poisson
    count at the largest rate drawn (as `feedback.sample_presses` does by default)."""
    amask = np.asarray(actions.action_mask)
    t = np.asarray(actions.t_start)
    last = np.maximum(amask.sum(-1) - 1, 0)
    rows = np.arange(t.shape[0])
    span = t[rows, last] + np.asarray(actions.duration)[rows, last] - t[:, 0]
    mean = float(max(np.max(r) for r in stray_rates) * np.max(span))
    bound = int(math.ceil(mean + 6.0 * math.sqrt(mean) + 12.0))
    return 16 * math.ceil(bound / 16)  # round up: fewer distinct compiles


def statistics(key, actions, draws: dict, draw_index, max_strays: int):
    """Posterior/prior predictive §4a statistics for every (chain, draw) in ``draws``.

    Presses are simulated with `feedback.sample_presses` on the study's own action
    sequences, one independent key per draw, in fixed-size chunks so that the simulator
    compiles once per study (prior and posterior share it).
    """
    import xarray as xr

    shape = np.shape(draws["attributes"])[:2]
    names = ("attributes", "kappa", "delay_shape", "stray_rate")
    flat = [np.asarray(draws[k]).reshape(-1, *np.shape(draws[k])[2:]) for k in names]
    n = flat[0].shape[0]
    keys = jax.random.split(key, n)
    pad = -n % _CHUNK
    flat = [np.concatenate([x, np.repeat(x[-1:], pad, 0)]) for x in flat]
    keys = jnp.concatenate([keys, jnp.repeat(keys[-1:], pad, 0)])
    parts = [
        _simulate_chunk(
            keys[i : i + _CHUNK], *(x[i : i + _CHUNK] for x in flat), actions, max_strays=max_strays
        )
        for i in range(0, n + pad, _CHUNK)
    ]
    stats = {name: np.concatenate([np.asarray(p[name]) for p in parts])[:n] for name in parts[0]}
    data_vars = {
        name: (("chain", "draw", "participant"), v.reshape(*shape, -1)) for name, v in stats.items()
    }
    return xr.Dataset(
        data_vars,
        coords={
            "chain": np.arange(shape[0]),
            "draw": np.asarray(draw_index),
            "participant": list(actions.participants),
        },
    )


def prior_draws(model, key, actions, n: int, names=None) -> dict:
    """``n`` prior draws of ``model``'s sites ``names`` (default: every latent and
    deterministic site), shaped [1, n, ...]: ``prior_sampler(model, key, actions, n)(names)``."""
    return prior_sampler(model, key, actions, n)(names)


def prior_sampler(model, key, actions, n: int):
    """Trace the prior sampler now; returns ``draw(names=None)``, which compiles and runs it.

    One jitted, vectorised program (``Predictive(parallel=True)`` under `jax.jit`): half the
    time of running it op by op (mostly compiling NumPyro's LKJ sampler), and a compiled
    program that JAX's persistent cache keeps for the next fit of the same shapes.  The
    actions are an argument of the program, not a constant in it, so the program serves every
    study of those shapes (and prior mode), whatever its actions.  Tracing runs NumPyro's
    effect handlers, whose stack is global to the process, so it must not overlap another
    trace of a NumPyro model; ``draw`` runs none and may run in another thread.
    """
    sampler = Predictive(model, num_samples=n, parallel=True)
    lowered = jax.jit(lambda k, d: sampler(k, d)).lower(key, actions)

    def draw(names=None) -> dict:
        draws = lowered.compile()(key, actions)
        return {name: np.asarray(draws[name])[None] for name in (draws if names is None else names)}

    return draw


def prior(study, config=None, seed: int = 0, draws: int = 500):
    """Prior draws of the attributes and their prior predictive §4a statistics.

    Parameters
    ----------
    study
        A validated `teachermodel.study.logs.Study` (its actions are the ones simulated).
    config
        `teachermodel.model.config.FitConfig` (its fit spec and prior mode; default population).
    seed
        Seed of the prior draws and of the simulated presses.
    draws
        Number of prior draws.

    Returns
    -------
    (dict, xarray.Dataset)
        ``attributes`` [1, draws, P, 5], ``kappa``, ``delay_shape`` [1, draws, P] and
        ``stray_rate`` [1, draws]; the §4a statistics [chain, draw, participant].
    """
    from teachermodel import runtime

    runtime.ensure_configured()
    config = FitConfig() if config is None else config
    actions = arrays.from_study(study).actions
    k_prior, k_sim = jax.random.split(jax.random.key(seed))
    model = partial(teacher_v2, config=for_drawing(config.model), prior=config.prior)
    out = prior_draws(
        model, k_prior, actions, draws, ("attributes", "kappa", "delay_shape", "stray_rate")
    )
    return out, statistics(
        k_sim, actions, out, np.arange(draws), max_strays(actions, out["stray_rate"])
    )


def coverage(tree, *, level: float = 0.9, group: str = "posterior_predictive"):
    """Share of participants whose observed §4a statistic lies inside the equal-tailed
    ``level`` interval of its predictive draws (``group`` of a posterior file vs
    ``observed_data``), per statistic and over all of them (row ``"all"``).

    A participant counts for a statistic where the observed value and at least one
    predictive draw are defined (a §4a statistic can be NaN, e.g. strictness without a −1).
    Returns a `pandas.DataFrame` with columns ``statistic``, ``inside``, ``defined`` and
    ``share``.
    """
    import pandas as pd

    predictive = tree[group].to_dataset()
    observed = tree["observed_data"].to_dataset()
    tail = (1.0 - level) / 2.0
    rows = []
    for name in [a for a in ATTRIBUTES if a in predictive.data_vars]:
        draws = predictive[name].transpose("chain", "draw", "participant").values
        draws = draws.reshape(-1, draws.shape[-1])
        seen = observed[name].sel(participant=predictive["participant"]).values
        defined = np.isfinite(seen) & np.isfinite(draws).any(0)
        lo, hi = (np.full(seen.shape, np.nan) for _ in range(2))
        if defined.any():
            lo[defined], hi[defined] = np.nanquantile(draws[:, defined], [tail, 1.0 - tail], 0)
        inside = defined & (seen >= lo) & (seen <= hi)
        rows.append((name, int(inside.sum()), int(defined.sum())))
    rows.append(("all", sum(r[1] for r in rows), sum(r[2] for r in rows)))
    table = pd.DataFrame(rows, columns=["statistic", "inside", "defined"])
    table["share"] = table["inside"] / table["defined"].where(table["defined"] > 0)
    return table
