"""One batch of a robustness run: a Ray task's unit of work, and the tables it returns.

A :class:`Batch` is teachers ``start …`` of a `teachermodel.training.robustness.Plan` under
one rule (or a baseline: the perfect teacher, no teacher); :func:`train_batch` trains it with
the JAX engine and returns its rows of :data:`OUTCOME_COLUMNS` (a baseline batch:
:data:`BASELINE_COLUMNS`) and its :data:`POPULATION_CURVE_COLUMNS` curves.  Pure: the same
batch gives the same tables in any process, local or on a Ray worker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES
from teachermodel.training import outcomes

__all__ = [
    "BASELINE_COLUMNS",
    "OUTCOME_COLUMNS",
    "POPULATION_CURVE_COLUMNS",
    "Batch",
    "train_batch",
]

OUTCOME_COLUMNS = (
    "rule",
    "teacher",
    "name",
    "participant",
    *ATTRIBUTES,
    "kappa",
    "delay_shape",
    "seed",
    "auc",
    "final",
    "episodes_to_level",
    "failed",
    "agent_steps",
)
"""One row per teacher and rule: ``teacher`` its index, ``name`` its draw (``"new@1.27"``),
``participant`` ``"new"`` or the fitted id, ``seed`` the run seed, ``agent_steps`` the
run's steps over all episodes."""

BASELINE_COLUMNS = ("rule", "condition", "seed", "auc", "final", "episodes_to_level", "agent_steps")
"""One row per baseline run (``condition`` ``"perfect"`` or ``"none"``)."""

POPULATION_CURVE_COLUMNS = (
    "rule",
    "condition",
    "teacher",
    "seed",
    "episode",
    "return",
    "steps",
    "presses",
)
"""Learning curves of the baselines and the first ``Plan.curves`` teachers (``condition``
``"teacher"``, ``"perfect"`` or ``"none"``; ``teacher`` the index, -1 for baselines); not the
sweep's curves (`teachermodel.training.sweep.CURVE_COLUMNS`, per condition and attribute)."""


@dataclass(frozen=True)
class Batch:
    """One unit of work (a Ray task): teachers ``start …`` of ``plan`` under ``rule``;
    ``teachers`` and ``seeds`` are theirs (``None`` teachers: a baseline batch)."""

    plan: object  # a `teachermodel.training.robustness.Plan` (which imports this module)
    rule: str
    start: int
    teachers: tuple
    seeds: tuple[int, ...]
    level: float
    condition: str = "teacher"
    belief: object = "teacher"  # `QTamerConfig.belief`


def train_batch(task, batch: Batch) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """Train ``batch`` on the engine's ``task``; returns ``(outcomes, curves, agent_steps)``.

    ``outcomes`` has :data:`OUTCOME_COLUMNS` (a baseline batch: :data:`BASELINE_COLUMNS`),
    ``curves`` the curves of its sampled runs.  Pure: the same batch gives the same tables
    in any process.
    """
    from teachermodel.training.engine.batch import train_by_width
    from teachermodel.training.qtamer import QTamerConfig

    plan = batch.plan
    config = QTamerConfig(rule=batch.rule, belief=batch.belief)
    runs = train_by_width(
        task, batch.teachers, batch.seeds, plan.episodes, config, step_seconds=plan.step_seconds
    )
    auc, final, to_level = outcomes.measure(runs.returns, batch.level, plan.window)
    n = len(batch.seeds)
    index = np.arange(batch.start, batch.start + n)
    common = {"rule": pd.Series([batch.rule] * n, dtype="string")}
    stats = {
        "seed": np.asarray(batch.seeds, dtype=np.int64),
        "auc": auc,
        "final": final,
        "episodes_to_level": to_level,
        "agent_steps": runs.steps.sum(axis=1).astype(np.int64),
    }
    if batch.condition != "teacher":
        table = pd.DataFrame(
            common | {"condition": pd.Series([batch.condition] * n, dtype="string")} | stats
        )
        keep = np.arange(n)
    else:
        ts = batch.teachers
        table = pd.DataFrame(
            common
            | {
                "teacher": index.astype(np.int64),
                "name": pd.Series([t.name for t in ts], dtype="string"),
                "participant": pd.Series([t.name.split("@")[0] for t in ts], dtype="string"),
                **{a: np.asarray([getattr(t.attributes, a) for t in ts]) for a in ATTRIBUTES},
                "kappa": np.asarray([t.kappa for t in ts]),
                "delay_shape": np.asarray([t.delay_shape for t in ts]),
            }
            | stats
            | {"failed": final < batch.level, "agent_steps": stats["agent_steps"]}
        )
        keep = np.flatnonzero(index < plan.curves)
    e = plan.episodes
    curves = pd.DataFrame(
        {
            "rule": pd.Series([batch.rule] * (len(keep) * e), dtype="string"),
            "condition": pd.Series([batch.condition] * (len(keep) * e), dtype="string"),
            "teacher": np.repeat(
                index[keep] if batch.condition == "teacher" else np.full(len(keep), -1), e
            ).astype(np.int64),
            "seed": np.repeat(np.asarray(batch.seeds, dtype=np.int64)[keep], e),
            "episode": np.tile(np.arange(e, dtype=np.int64), len(keep)),
            "return": runs.returns[keep].ravel().astype(float),
            "steps": runs.steps[keep].ravel().astype(np.int64),
            "presses": runs.presses[keep].ravel().astype(np.int64),
        }
    )
    return table, curves, int(runs.steps.sum())
