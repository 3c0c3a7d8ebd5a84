"""The robot of a simulated study (§5.1): a partly trained tabular Q-learner on the study's
task, its recorded trajectories, and the timed actions each participant watches.

A `teachermodel.envs.qlearning.QLearner` is trained for a few episodes (so it is neither
random nor optimal), then epsilon-greedy episodes of it are recorded (`record_trajectories`;
episodes shorter than ``min_steps`` actions are skipped, as an experimenter would skip a
Sphero placed under the cup).  `actions_table` lays the participants' trials out in time.
The study simulator (`teachermodel.study.simulate`) and the study app
(`teachermodel.app.trials`) replay the same robot for the same seed.
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd

from teachermodel.study.population import Design

__all__ = ["TIME_DECIMALS", "actions_table", "record_trajectories", "robot", "seed_sequence"]

TIME_DECIMALS = 6
"""Action and press times are logged to the microsecond, as a log would record them."""


def record_trajectories(design: Design, seed) -> list[pd.DataFrame]:
    """The robot's recorded trajectories: ``design.trajectories`` frames of ``state, action``.

    ``seed`` is an int or a `numpy.random.SeedSequence`.  A `QLearner` is trained for
    ``design.train_episodes`` episodes with `teachermodel.envs.qlearning.train_q_learning`, then
    epsilon-greedy episodes (``record_epsilon``; ties broken at random) are rolled out on the
    registered env (its time limit applies) and kept when they have at least ``min_steps``
    actions.
    """
    import gymnasium as gym

    import teachermodel.envs  # noqa: F401  (registers teachermodel/CatchSphero-v0)
    from teachermodel.envs.qlearning import train_q_learning

    train_seq, env_seq, agent_seq = seed_sequence(seed).spawn(3)
    env = gym.make(design.env_id)
    try:
        q = train_q_learning(
            env,
            design.train_episodes,
            int(train_seq.generate_state(1)[0]),
            alpha=design.train_alpha,
            epsilon=design.train_epsilon,
        ).q
        rng = np.random.default_rng(agent_seq)
        n_actions = q.shape[1]
        kept: list[pd.DataFrame] = []
        env_seed: int | None = int(env_seq.generate_state(1)[0])
        for _ in range(1000 * design.trajectories):
            state, _ = env.reset(seed=env_seed)
            env_seed, done, rows = None, False, []
            while not done:
                if rng.random() < design.record_epsilon:
                    action = int(rng.integers(n_actions))
                else:
                    best = np.flatnonzero(q[state] == q[state].max())
                    action = int(best[rng.integers(best.size)])
                rows.append((state, action))
                state, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            if len(rows) >= design.min_steps:
                kept.append(pd.DataFrame(rows, columns=["state", "action"]))
                if len(kept) == design.trajectories:
                    return kept
    finally:
        env.close()
    raise RuntimeError(
        f"fewer than {design.trajectories} episodes of at least "
        f"{design.min_steps} steps in {1000 * design.trajectories} tries"
    )


@functools.lru_cache(maxsize=4)
def robot(design: Design, entropy, spawn_key: tuple) -> tuple[tuple[pd.DataFrame, ...], np.ndarray]:
    """The robot of ``design``: `record_trajectories` with the `numpy.random.SeedSequence`
    ``(entropy, spawn_key)``, and the task's optimal action values ``q_star``
    (`teachermodel.envs.q_star`; read-only).  Cached: both depend on the design and the seed
    only, and callers only read them."""
    from teachermodel.envs import q_star

    seq = np.random.SeedSequence(entropy, spawn_key=spawn_key)
    q = q_star(design.env_id)
    q.flags.writeable = False
    return tuple(record_trajectories(design, seq)), q


def seed_sequence(seed) -> np.random.SeedSequence:
    """``seed`` as a `numpy.random.SeedSequence`: a non-negative int (ValueError otherwise) or a
    `numpy.random.SeedSequence`, as is."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def actions_table(ids, orders, trajectories, design: Design) -> pd.DataFrame:
    """The actions of a study: participant ``ids[p]`` watches the trajectories
    ``orders[p]`` (indices into ``trajectories``), as sessions ``<id>-T01``, …; each action
    lasts ``design.action_duration`` (a catch ``design.catch_duration``) and is followed by a
    pause of ``design.gap`` seconds, from 0 at a session's first action, rounded to
    `TIME_DECIMALS`.

    Returns
    -------
    pandas.DataFrame
        ``participant, session, step, state, action, t_start, duration``.
    """
    from teachermodel.envs.catch_sphero import CATCH

    timing = []
    for traj in trajectories:
        duration = np.where(
            traj["action"].to_numpy() == CATCH, design.catch_duration, design.action_duration
        ).astype(float)
        t_start = np.round(
            np.concatenate([[0.0], np.cumsum(duration + design.gap)[:-1]]), TIME_DECIMALS
        )
        timing.append(
            (traj["state"].to_numpy(np.int64), traj["action"].to_numpy(np.int64), t_start, duration)
        )
    width = max(2, len(str(design.trials)))
    columns = {
        c: [] for c in ("participant", "session", "step", "state", "action", "t_start", "duration")
    }
    for who, order in zip(ids, orders, strict=True):
        for k, j in enumerate(order):
            state, action, t_start, duration = timing[int(j)]
            n = len(state)
            columns["participant"].append(np.full(n, who, dtype=object))
            columns["session"].append(np.full(n, f"{who}-T{k + 1:0{width}d}", dtype=object))
            columns["step"].append(np.arange(n, dtype=np.int64))
            for name, values in zip(
                ("state", "action", "t_start", "duration"),
                (state, action, t_start, duration),
                strict=True,
            ):
                columns[name].append(values)
    frame = pd.DataFrame({name: np.concatenate(parts) for name, parts in columns.items()})
    return frame.astype({"participant": str, "session": str})
