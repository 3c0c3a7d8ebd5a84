"""The teacher process (docs/model.md §2): attributes, outcome probabilities and the sampler.

Per action ``i`` (rank ``r_i``) a teacher with attributes (F, D, S, B, A), decision sharpness
``kappa`` and delay shape ``delay_shape`` (σ_δ):

1. responds with probability F (frequency);
2. intends ``+1`` with probability ``q_i = sigmoid(kappa * (r_i - S + c/2))``, ``c = 1/(|A|-1)``
   (``kappa = inf`` gives the exact step "approve iff r_i >= S" on the rank grid);
3. emits the intended sign with probability A (accuracy), the other sign otherwise;
4. keeps a ``+1`` with probability ``k+ = min(1, 2B)``, a ``-1`` with ``k- = min(1, 2(1-B))``
   (bias); a sign not kept means no press;
5. presses at ``tau = t_i + delta``, ``log delta = log D - σ_δ²/2 + σ_δ z``, z ~ N(0, 1), so the
   delay has mean D seconds; ``D = 0`` gives ``delta = 0`` exactly.

Written once, generic over the array namespace ``xp`` (NumPy or ``jax.numpy``), so the
Python-loop teacher, the JAX training engine, the study simulator and the NumPyro likelihood all
run this code. Importing it changes no JAX setting: its JAX paths compute in 64 bits once
`teachermodel.configure` has turned them on (the library's entry points apply that default
through `teachermodel.runtime.ensure_configured`).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel.attributes import Attributes

__all__ = [
    "Noise",
    "Presses",
    "approval_probability",
    "frequency_bias",
    "outcome_probabilities",
    "sign_rates",
    "draw_noise",
    "respond",
    "sample_feedback",
    "sample_presses",
]

Array = Any


def _sigmoid(x, xp):
    # tanh form: no overflow (and so no NumPy warnings) for any finite x
    return 0.5 + 0.5 * xp.tanh(0.5 * x)


def _threshold_argument(rank, strictness, n_actions, xp):
    c = 1.0 / (n_actions - 1)
    return xp.asarray(rank) - strictness + 0.5 * c


def approval_probability(rank, strictness, kappa, n_actions, xp=jnp):
    """q = P(intends +1) = sigmoid(kappa * (rank - strictness + c/2)), c = 1/(n_actions - 1).

    ``kappa`` may be ``inf`` (exact step: 1 above the threshold, 0 below, 1/2 exactly on it).
    """
    x = _threshold_argument(rank, strictness, n_actions, xp)
    sharp = xp.isinf(kappa)
    kappa_safe = xp.where(sharp, 1.0, kappa)
    step = xp.where(x > 0, 1.0, xp.where(x < 0, 0.0, 0.5))
    return xp.where(sharp, step, _sigmoid(kappa_safe * x, xp))


def _keep_probabilities(bias, xp):
    return xp.minimum(1.0, 2.0 * bias), xp.minimum(1.0, 2.0 * (1.0 - bias))


def sign_rates(frequency, bias, xp=jnp):
    """The per-sign response rates (ρ₊, ρ₋) = (F·k₊, F·k₋) of steps 1 and 4: the probability
    that an emitted +1 (−1) becomes a press.  A bijection of the unit square, inverted by
    `frequency_bias`."""
    k_plus, k_minus = _keep_probabilities(bias, xp)
    return frequency * k_plus, frequency * k_minus


def frequency_bias(rho_plus, rho_minus, xp=jnp):
    """(F, B) of per-sign response rates: F = max(ρ₊, ρ₋), B = ½ + ½(ρ₊ − ρ₋)/F (B = ½ at
    F = 0)."""
    f = xp.maximum(rho_plus, rho_minus)
    safe = xp.where(f > 0, f, 1.0)
    return f, xp.where(f > 0, 0.5 + 0.5 * (rho_plus - rho_minus) / safe, 0.5)


def outcome_probabilities(attributes, rank, kappa, n_actions, xp=jnp):
    """(p_plus, p_minus, p_none) per action, broadcasting ``attributes`` against ``rank``.

    P(+1) = F [A q + (1-A)(1-q)] k+,  P(-1) = F [A (1-q) + (1-A) q] k-,  P(0) = the rest.
    """
    f, _, s, b, a = attributes
    q = approval_probability(rank, s, kappa, n_actions, xp)
    k_plus, k_minus = _keep_probabilities(b, xp)
    u = a * q + (1.0 - a) * (1.0 - q)  # P(emitted sign is +1)
    p_plus = f * u * k_plus
    p_minus = f * (1.0 - u) * k_minus
    # P(0) written as a sum of non-negative terms (no cancellation): silent, or emitted-not-kept
    p_none = (1.0 - f) + f * xp.abs(1.0 - 2.0 * b) * xp.where(b < 0.5, u, 1.0 - u)
    return p_plus, p_minus, p_none


class Noise(NamedTuple):
    """All the randomness of one teacher response per action: uniforms in [0, 1) for respond /
    approve / accurate / keep, and a standard normal ``delay_z``."""

    respond: Array
    approve: Array
    accurate: Array
    keep: Array
    delay_z: Array


def draw_noise(key, shape=()) -> Noise:
    """Draw ``Noise`` of ``shape``.

    ``key`` is a JAX PRNG key (JAX arrays), or a ``numpy.random.Generator`` (NumPy arrays, for
    the Python-loop teacher, which then never touches JAX).
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    if isinstance(key, np.random.Generator):
        u = key.random((4, *shape))
        z = key.standard_normal(shape)
    else:  # (this stream is relied on by the bundled study: change it only together)
        k_u, k_z = jax.random.split(key)
        u = jax.random.uniform(k_u, (4, *shape))
        z = jax.random.normal(k_z, shape)
    return Noise(u[0], u[1], u[2], u[3], z)


def respond(noise, attributes, rank, kappa, delay_shape, n_actions, xp=jnp):
    """The teacher's response to actions of ``rank``, deterministic given ``noise``.

    Returns ``(sign, delay)``: sign in {-1, 0, +1} (integer), delay in seconds (0 where sign is
    0, and where the delay attribute is 0). Everything broadcasts elementwise. ``xp`` is the
    array namespace (``numpy`` or ``jax.numpy``); works inside ``jit``/``scan``.
    """
    f, d, s, b, a = attributes
    q = approval_probability(rank, s, kappa, n_actions, xp)
    k_plus, k_minus = _keep_probabilities(b, xp)
    responds = noise.respond < f
    intends_plus = noise.approve < q
    accurate = noise.accurate < a
    emits_plus = intends_plus == accurate
    kept = noise.keep < xp.where(emits_plus, k_plus, k_minus)
    pressed = responds & kept
    sign = xp.where(pressed, xp.where(emits_plus, 1, -1), 0)
    positive = d > 0
    log_d = xp.log(xp.where(positive, d, 1.0))
    delay = xp.exp(log_d - 0.5 * delay_shape**2 + delay_shape * noise.delay_z)
    delay = xp.where(pressed & positive, delay, 0.0)
    return sign, delay


@partial(jax.jit, static_argnames=("n_actions",))
def sample_feedback(key, attributes, rank, kappa, delay_shape, n_actions):
    """Sample ``(sign, delay)`` per action; the shape is the broadcast of all arguments."""
    shape = jnp.broadcast_shapes(
        jnp.shape(rank), jnp.shape(kappa), jnp.shape(delay_shape), *map(jnp.shape, attributes)
    )
    return respond(draw_noise(key, shape), attributes, rank, kappa, delay_shape, n_actions)


class Presses(NamedTuple):
    """A padded batch of presses, sorted by time within each row, valid entries first.

    time: [..., M] seconds (``inf`` where not valid); value: [..., M] in {-1, +1} (0 where not
    valid); mask: [..., M] bool; action: [..., M] index of the answered action (-1: a stray
    press, or not valid).
    """

    time: Array
    value: Array
    mask: Array
    action: Array


def _expand(x):
    return jnp.asarray(x)[..., None]


def sample_presses(
    key,
    attributes,
    kappa,
    delay_shape,
    rank,
    t_start,
    n_actions,
    stray_rate=0.0,
    *,
    mask=None,
    duration=0.0,
    stray_plus=0.5,
    max_strays=None,
) -> Presses:
    """Sample the presses of a padded batch of actions ``[..., N]`` (one row per session).

    ``attributes``, ``kappa``, ``delay_shape`` broadcast against the batch shape ``[...]`` (one
    teacher per session). ``mask`` [..., N] marks valid actions (a prefix of each row); the
    session span is ``[t_start[first], t_start[last] + duration[last]]``. Stray presses are a
    Poisson process of ``stray_rate`` per second over the span, sign +1 with probability
    ``stray_plus``; at most ``max_strays`` per session are kept (static; default: 0 when
    ``stray_rate`` is 0, else about the 1e-9 upper quantile of the count; must be given under
    ``jit`` when ``stray_rate > 0``). Returns ``Presses`` of width ``N + max_strays``, sorted by
    time. With ``delay = 0`` presses fall exactly on their action's start (the perfect teacher);
    the likelihoods, where a press answers only an earlier-started action, need ``delay > 0``.
    """
    teacher = (attributes, kappa, delay_shape, stray_rate, stray_plus)
    sessions = (rank, t_start, mask, duration)
    if max_strays is None:
        max_strays = _default_max_strays(stray_rate, sessions)
    return _sample_presses(key, teacher, sessions, n_actions=n_actions, max_strays=max_strays)


def _span(t_start, duration, mask, xp):
    """Per session: t_start[last valid] + duration[last valid] - t_start[0] (0 if none)."""
    n_valid = mask.sum(-1)
    last = xp.maximum(n_valid - 1, 0)[..., None]
    t_last = xp.take_along_axis(t_start, last, -1)[..., 0]
    d_last = xp.take_along_axis(duration, last, -1)[..., 0]
    return xp.where(n_valid > 0, t_last + d_last - t_start[..., 0], 0.0)


def _session_arrays(rank, t_start, mask, duration, xp):
    rank = xp.asarray(rank, dtype=float)
    mask = xp.ones(rank.shape, dtype=bool) if mask is None else xp.asarray(mask, dtype=bool)
    mask = xp.broadcast_to(mask, rank.shape)
    t_start = xp.broadcast_to(xp.asarray(t_start, dtype=float), rank.shape)
    duration = xp.broadcast_to(xp.asarray(duration, dtype=float), rank.shape)
    return rank, t_start, mask, _span(t_start, duration, mask, xp)


@partial(jax.jit, static_argnames=("n_actions", "max_strays"))
def _sample_presses(key, teacher, sessions, *, n_actions, max_strays):
    """`sample_presses` under ``jit``: ``teacher`` is ``(attributes, kappa, delay_shape,
    stray_rate, stray_plus)``, ``sessions`` ``(rank, t_start, mask, duration)``."""
    attributes, kappa, delay_shape, stray_rate, stray_plus = teacher
    rank, t_start, mask, span = _session_arrays(*sessions, jnp)
    n = rank.shape[-1]
    attributes = Attributes(*map(_expand, attributes))
    k_answer, k_count, k_time, k_sign = jax.random.split(key, 4)
    noise = draw_noise(k_answer, rank.shape)
    sign, delay = respond(noise, attributes, rank, _expand(kappa), _expand(delay_shape), n_actions)
    answered = mask & (sign != 0)
    times = [jnp.where(answered, t_start + delay, jnp.inf)]
    values = [jnp.where(answered, sign, 0)]
    sources = [jnp.where(answered, jnp.arange(n), -1)]
    valids = [answered]
    t_first = t_start[..., 0]
    if max_strays > 0:
        shape = (*rank.shape[:-1], max_strays)
        count = jax.random.poisson(k_count, stray_rate * span)  # truncated at max_strays
        is_stray = jnp.arange(max_strays) < count[..., None]
        times.append(
            jnp.where(
                is_stray,
                t_first[..., None] + span[..., None] * jax.random.uniform(k_time, shape),
                jnp.inf,
            )
        )
        plus = jax.random.uniform(k_sign, shape) < stray_plus
        values.append(jnp.where(is_stray, jnp.where(plus, 1, -1), 0))
        sources.append(jnp.full(shape, -1))
        valids.append(is_stray)
    time, value, source, valid = (jnp.concatenate(x, -1) for x in (times, values, sources, valids))
    order = jnp.argsort(time, axis=-1, stable=True)
    pick = lambda x: jnp.take_along_axis(x, order, -1)  # noqa: E731
    return Presses(pick(time), pick(value), pick(valid), pick(source))


def _default_max_strays(stray_rate, sessions) -> int:
    """About the 1 - 1e-9 quantile of the stray count of the longest session (host NumPy)."""
    try:
        rate = float(stray_rate)
        if rate <= 0.0:
            return 0
        span = _session_arrays(*(None if x is None else np.asarray(x) for x in sessions), np)[3]
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError) as err:
        raise ValueError("sample_presses under jit needs an explicit max_strays") from err
    mean = rate * (float(span.max()) if span.size else 0.0)
    if mean <= 0.0:
        return 0
    return int(math.ceil(mean + 6.0 * math.sqrt(mean) + 12.0))
