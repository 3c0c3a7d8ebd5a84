"""Export the study app's database as a study directory that ``fit`` reads.

`tables` turns the database into the §3 tables: the trials (the practice trial left out),
their actions annotated with ``rank``/``optimal`` from ``q_star`` of the task
(`teachermodel.envs.annotate`), the presses, and each participant's saved self-report.
Sessions are named ``<participant>-<session>`` (``P01-T01``).  A trial the participant did not
finish (a closed tab, a killed server) is kept with the actions and presses it has, and
marked ``complete = False`` in ``trials.csv``; a started trial without any action yet is
listed there only (a session without actions is no session of the §3 tables).  A trial the
researcher reset is listed there as ``<participant>-<session>-reset<k>`` with ``reset =
True`` and left out of the §3 tables unless ``with_reset`` (``app export --with-reset``).
Self-reports of participants with no exported action wait in the database.

`write` validates the tables with `teachermodel.study.logs.write` in a hidden staging directory,
then moves each file into the study directory with `os.replace` (each file is replaced
atomically, after all of them were written and validated).  Besides the §3 files it writes
``trials.csv`` and ``slider_events.csv`` (every slider move, with its time on the slider
page's clock) and ``self_report_saves.csv`` (every save of the slider page, in order: the
last one of each participant is their self-report), which `teachermodel.study.logs.load`
ignores.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from teachermodel.app.database import Database
from teachermodel.app.trials import PRACTICE, Task
from teachermodel.attributes import ATTRIBUTES

__all__ = ["ExportTables", "tables", "write"]

_FILES = (
    "actions.csv",
    "presses.csv",
    "self_reports.csv",
    "study.toml",
    "trials.csv",
    "slider_events.csv",
    "self_report_saves.csv",
)


class ExportTables(NamedTuple):
    """The exported tables: §3 ``actions``, ``presses``, ``self_reports`` (None when nobody
    has saved one), ``trials`` (one row per started trial), ``slider_events`` and
    ``self_report_saves``."""

    actions: pd.DataFrame
    presses: pd.DataFrame
    self_reports: pd.DataFrame | None
    trials: pd.DataFrame
    slider_events: pd.DataFrame
    self_report_saves: pd.DataFrame


def tables(store: Database, env_id: str, with_reset: bool = False) -> ExportTables:
    """The study tables of the database ``store`` of a study run on task ``env_id``, sorted
    as `teachermodel.study.logs.load` returns them; reset trials are in the §3 tables only
    ``with_reset``."""
    from teachermodel.envs import annotate, q_star

    dump = store.dump()
    trials = pd.DataFrame(
        dump["trials"],
        columns=["id", "participant", "session", "trajectory", "started", "finished"],
    )
    planned = {r["trial"]: r["session"] for r in dump["resets"]}  # a reset trial's session
    trials = trials[
        pd.Series(
            [
                planned.get(t, s) != PRACTICE
                for t, s in zip(trials["id"], trials["session"], strict=True)
            ],
            index=trials.index,
            dtype=bool,
        )
    ]
    trials = trials.assign(
        session=trials["participant"] + "-" + trials["session"],
        complete=trials["finished"].notna(),
        reset=trials["id"].isin(list(planned)),
    )
    by_id = trials[with_reset | ~trials["reset"]].set_index("id")[["participant", "session"]]

    actions = pd.DataFrame(
        dump["actions"],
        columns=["trial", "step", "state", "action", "t_start", "duration", "received"],
    )
    actions = actions[actions["trial"].isin(by_id.index)]
    actions = (
        by_id.loc[actions["trial"]]
        .reset_index(drop=True)
        .join(actions[["step", "state", "action", "t_start", "duration"]].reset_index(drop=True))
    )
    actions = annotate(actions, q_star(env_id)).sort_values(
        ["participant", "session", "step"], ignore_index=True
    )

    presses = pd.DataFrame(dump["presses"], columns=["id", "trial", "t", "value", "received"])
    exported = {a["trial"] for a in dump["actions"]} & set(by_id.index)
    presses = presses[presses["trial"].isin(exported)]
    presses = (
        by_id.loc[presses["trial"]]
        .reset_index(drop=True)
        .join(presses[["t", "value"]].reset_index(drop=True))
        .sort_values(["participant", "session", "t"], kind="stable", ignore_index=True)
    )

    counts = pd.DataFrame(
        {
            "actions": pd.Series(
                [a["trial"] for a in dump["actions"]], dtype=object
            ).value_counts(),
            "presses": pd.Series(
                [p["trial"] for p in dump["presses"]], dtype=object
            ).value_counts(),
        }
    )
    trials = trials.join(counts, on="id").fillna({"actions": 0, "presses": 0})
    trials = trials.assign(exported=trials["id"].isin(exported))
    trials = trials[
        [
            "participant",
            "session",
            "trajectory",
            "complete",
            "reset",
            "exported",
            "actions",
            "presses",
        ]
    ].astype({"actions": int, "presses": int})

    reports = pd.DataFrame(dump["self_reports"], columns=["participant", *ATTRIBUTES])
    reports = reports[reports["participant"].isin(actions["participant"])]
    sliders = pd.DataFrame(
        dump["slider_events"], columns=["participant", "t", "attribute", "value"]
    )
    saves = pd.DataFrame(dump["self_report_saves"], columns=["participant", *ATTRIBUTES, "saved"])
    return ExportTables(
        actions,
        presses,
        None if reports.empty else reports.reset_index(drop=True),
        trials.sort_values(["participant", "session"], ignore_index=True),
        sliders.sort_values(["participant", "t"], kind="stable", ignore_index=True),
        saves.sort_values(["participant", "saved"], kind="stable", ignore_index=True),
    )


def write(study_dir, store: Database, task: Task, with_reset: bool = False) -> ExportTables:
    """Export the database into ``study_dir`` (see the module docstring); return the tables.

    Raises
    ------
    teachermodel.errors.StudyError
        Nothing to export yet (no trial with an action), or tables that would not load.
    """
    from teachermodel.errors import StudyError
    from teachermodel.study import logs

    out = Path(study_dir)
    result = tables(store, task.env_id, with_reset)
    if result.actions.empty:
        raise StudyError("nothing to export yet: no trial has an action", file=store.path)
    config = logs.StudyConfig(
        env_id=task.env_id, n_actions=task.n_actions, action_duration=float(task.action_duration)
    )
    stage = out / f".export.{uuid.uuid4().hex[:8]}.stage"
    try:
        logs.write(stage, result.actions, result.presses, result.self_reports, config)
        result.trials.to_csv(stage / "trials.csv", index=False)
        result.slider_events.to_csv(stage / "slider_events.csv", index=False)
        result.self_report_saves.to_csv(stage / "self_report_saves.csv", index=False)
        for name in _FILES:
            if (stage / name).exists():
                os.replace(stage / name, out / name)
            else:
                (out / name).unlink(missing_ok=True)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return result
