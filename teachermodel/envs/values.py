"""Optimal action values, action ranks and the oracle's annotations of an actions table.

``q_star`` is value iteration on the env's own model (``env.unwrapped.P``); ``action_ranks``
turns it into the normalised rank (docs/model.md §1) that ``annotate`` writes into actions.

Discounting. ``q_star`` defaults to ``gamma=1``: ``q[s, a]`` is then the expected *undiscounted*
return-to-go, the objective the tasks are scored on. That is well defined and value iteration
converges whenever every policy that never ends pays a cost per step (Taxi, CatchSphero,
CliffWalking: -1 per step; the optimal policies are proper). Without a step cost (FrozenLake:
reward 0 except 1 at the goal) undiscounted values tie "stall against a wall" with "make
progress", so the greedy policy may never arrive: pass ``gamma<1`` (e.g. 0.99) there.
"""

from __future__ import annotations

from typing import Literal

import gymnasium as gym
import numpy as np
import pandas as pd

from teachermodel.envs.tables import transition_table

__all__ = [
    "TIE_TOL",
    "action_ranks",
    "annotate",
    "optimal_return",
    "policy_return",
    "q_star",
    "taxi_id",
]

TIE_TOL = 1e-9
"""Two action values closer than this are tied (docs/model.md §1)."""


def taxi_id() -> str:
    """The id of gymnasium's Taxi env, highest version registered (``Taxi-v4`` in gymnasium 1.4)."""
    versions = [
        spec for spec in gym.registry.values() if spec.namespace is None and spec.name == "Taxi"
    ]
    if not versions:
        raise LookupError("gymnasium registers no Taxi environment")
    return max(versions, key=lambda spec: spec.version or 0).id


def q_star(
    env: gym.Env | str, gamma: float = 1.0, tol: float = 1e-10, max_iter: int = 100_000
) -> np.ndarray:
    """Optimal action values ``[n_states, n_actions]`` by value iteration on ``env.unwrapped.P``.

    Terminal outcomes do not bootstrap. Iteration stops when the values are within ``tol`` of
    the fixed point: for ``gamma < 1`` when a sweep changes them by at most
    ``tol * (1 - gamma) / gamma``; for ``gamma = 1`` (see the module docstring) when a sweep
    changes them by at most ``tol``, exact for deterministic tasks with a step cost.

    Raises
    ------
    RuntimeError
        No convergence within ``max_iter`` sweeps (undiscounted task whose policies can loop
        forever at no cost or for a profit: use ``gamma < 1``).
    """
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    table = transition_table(env)
    stop = tol * (1.0 - gamma) / gamma if gamma < 1.0 else tol
    v = np.zeros(table.n_states)
    for _ in range(max_iter):
        v_new = table.backup(v, gamma).max(axis=1)
        delta = np.max(np.abs(v_new - v))
        v = v_new
        # A few ulps of the largest value is as converged as float64 can get.
        if delta <= max(stop, 4 * np.finfo(float).eps * np.max(np.abs(v))):
            return table.backup(v, gamma)
    raise RuntimeError(
        f"value iteration did not converge in {max_iter} sweeps (gamma={gamma}); "
        "an undiscounted task needs a cost per step, else use gamma < 1"
    )


def policy_return(
    env: gym.Env | str,
    policy: np.ndarray,
    horizon: int | None | Literal["registered"] = "registered",
    tol: float = 1e-12,
    max_iter: int = 1_000_000,
) -> float:
    """Exact expected undiscounted return of a deterministic ``policy`` ``[S]`` from reset.

    ``horizon`` is the step limit: ``"registered"`` (default) uses the env's registered
    ``max_episode_steps`` (Taxi 200, CatchSphero 40, FrozenLake 100), ``None`` means none.
    Without a limit, evaluation iterates to convergence and raises ``RuntimeError`` for a
    policy that collects costs forever.
    """
    table = transition_table(env)
    if horizon == "registered":
        horizon = table.max_episode_steps
    policy = np.asarray(policy, dtype=np.int64)
    rows = np.arange(table.n_states)
    prob, nxt = table.prob[rows, policy], table.next_state[rows, policy]
    reward, term = table.reward[rows, policy], table.terminated[rows, policy]
    expected = np.sum(prob * reward, axis=-1)
    v = np.zeros(table.n_states)
    for _ in range(max_iter if horizon is None else horizon):
        v_new = expected + np.sum(prob * np.where(term, 0.0, v[nxt]), axis=-1)
        delta = np.max(np.abs(v_new - v))
        v = v_new
        if horizon is None and delta <= tol:
            break
    else:
        if horizon is None:
            raise RuntimeError(
                f"policy evaluation did not converge in {max_iter} steps "
                "(a policy that never ends: pass a horizon)"
            )
    return float(table.initial @ v)


def optimal_return(
    env: gym.Env | str,
    q: np.ndarray,
    horizon: int | None | Literal["registered"] = "registered",
) -> float:
    """Exact expected undiscounted return of the greedy policy of ``q`` (first maximum wins).

    With ``q = q_star(env)`` this is the task's optimum (Taxi: 7.93 over its 300 start states).
    See :func:`policy_return` for ``horizon``.
    """
    return policy_return(env, np.argmax(q, axis=1), horizon=horizon)


def action_ranks(q: np.ndarray, tol: float = TIE_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Normalised rank of every action among the actions of its state (docs/model.md §1).

    ``rank[s, a] = k / (|A| - 1)`` for the k-th action from the worst (worst 0, best 1); ties
    (values within ``tol``) share the higher rank, so every action tied with the best has
    rank 1 and is ``optimal``.

    Returns
    -------
    rank, optimal
        ``[S, A]`` float in [0, 1] and ``[S, A]`` bool.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] < 1:
        raise ValueError(f"q must be [n_states, n_actions], got shape {q.shape}")
    n_actions = q.shape[1]
    # How many actions of the state are worth no more than this one (itself included).
    at_most = np.sum(q[:, None, :] <= q[:, :, None] + tol, axis=-1)
    rank = (at_most - 1) / (n_actions - 1) if n_actions > 1 else np.ones(q.shape)
    optimal = q >= q.max(axis=1, keepdims=True) - tol
    return rank.astype(float), optimal


def annotate(actions: pd.DataFrame, q: np.ndarray, tol: float = TIE_TOL) -> pd.DataFrame:
    """A copy of an actions table with ``rank`` (float) and ``optimal`` (bool) from ``q``.

    Raises
    ------
    StudyError
        A ``state`` or ``action`` outside ``q``'s table (rows are 1-based).
    """
    from teachermodel.errors import StudyError

    rank, optimal = action_ranks(q, tol)
    out = actions.copy()
    for column, size in (("state", rank.shape[0]), ("action", rank.shape[1])):
        if column not in out.columns:
            raise StudyError("missing column", column=column)
        values = out[column].to_numpy()
        bad = np.flatnonzero((values < 0) | (values >= size))
        if bad.size:
            raise StudyError(f"values must be in [0, {size - 1}]", column=column, rows=bad + 1)
    s, a = out["state"].to_numpy(dtype=np.int64), out["action"].to_numpy(dtype=np.int64)
    out["rank"] = rank[s, a]
    out["optimal"] = optimal[s, a]
    return out
