"""Tiny studies with known attributes for the model, fit and posterior tests.

Presses come from `teachermodel.feedback.sample_presses` (the one §4b process); the study is
written with `teachermodel.study.logs.write` and read back with `teachermodel.study.logs.load`, so
the tests fit exactly what a user's study directory would give.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES

N_ACTIONS = 5

#: true attributes of up to five tiny participants
TRUTH = pd.DataFrame(
    {
        "participant": ["a", "b", "c", "d", "e"],
        "frequency": [0.9, 0.6, 0.95, 0.8, 0.7],
        "delay": [0.5, 0.8, 0.4, 0.6, 0.7],
        "strictness": [0.6, 0.5, 0.8, 0.55, 0.65],
        "bias": [0.55, 0.5, 0.6, 0.45, 0.55],
        "accuracy": [0.9, 0.8, 0.95, 0.85, 0.75],
        "kappa": [10.0, 5.0, 20.0, 8.0, 12.0],
    }
)


def tables(
    n_participants=4,
    n_sessions=2,
    n_steps=15,
    seed=0,
    reports=True,
    delay_shape=0.4,
    delay_scale=1.0,
):
    """(actions, presses, self_reports or None) of a tiny study; ``delay_scale`` multiplies
    the true delays (2.5: most presses arrive after the next action has started)."""
    import jax

    from teachermodel import feedback

    rng = np.random.default_rng(seed)
    truth = TRUTH.iloc[:n_participants].assign(delay=TRUTH["delay"] * delay_scale)
    actions, presses = [], []
    key = jax.random.key(seed)
    for p, row in enumerate(truth.itertuples(index=False)):
        gaps = 1.2 + 0.1 + rng.uniform(0.0, 0.3, (n_sessions, n_steps))
        t_start = np.cumsum(gaps, axis=1) - gaps[:, :1]
        level = rng.integers(0, N_ACTIONS, (n_sessions, n_steps))
        rank = level / (N_ACTIONS - 1)
        out = feedback.sample_presses(
            jax.random.fold_in(key, p),
            feedback.Attributes(*(getattr(row, a) for a in ATTRIBUTES)),
            row.kappa,
            delay_shape,
            rank,
            t_start,
            N_ACTIONS,
            duration=1.2,
        )
        for s in range(n_sessions):
            actions.append(
                pd.DataFrame(
                    {
                        "participant": row.participant,
                        "session": f"s{s}",
                        "step": np.arange(n_steps),
                        "state": rng.integers(0, 50, n_steps),
                        "action": rng.integers(0, N_ACTIONS, n_steps),
                        "t_start": t_start[s],
                        "duration": 1.2,
                        "rank": rank[s],
                        "optimal": level[s] == 4,
                    }
                )
            )
            valid = np.asarray(out.mask[s])
            presses.append(
                pd.DataFrame(
                    {
                        "participant": row.participant,
                        "session": f"s{s}",
                        "t": np.asarray(out.time[s])[valid],
                        "value": np.asarray(out.value[s])[valid].astype(np.int64),
                    }
                )
            )
    self_reports = None
    if reports:
        self_reports = truth[["participant", *ATTRIBUTES]].copy()
        self_reports["accuracy"] = 1.0  # at the slider bound: censored in calibrated mode
        self_reports.loc[self_reports.index[-1], "bias"] = np.nan  # a missing report
    actions = pd.concat(actions, ignore_index=True)
    return actions, pd.concat(presses, ignore_index=True), self_reports


def study(path, **kw):
    """Write a tiny study to ``path`` and load it back as a validated `Study`."""
    from teachermodel.study import logs

    actions, presses, self_reports = tables(**kw)
    logs.write(
        path,
        actions,
        presses,
        self_reports,
        logs.StudyConfig(n_actions=N_ACTIONS, action_duration=1.2),
    )
    return logs.load(path)
