"""The researcher API: participants and their page keys, progress, resetting a trial, §4a
statistics so far, the Figure-5 view (posterior next to self-report) and the export button.
Every route needs the researcher token (``Authorization: Bearer TOKEN``).

Participant ids are letters, digits and ``._-`` (`PARTICIPANT_ID`, which the researcher page's
form also checks) and compared case-insensitively: adding ``p01`` when ``P01`` exists opens
``P01``.  A reset trial keeps its actions and presses, marked as reset and left out of the
export (``app export --with-reset`` keeps them); a running trial cannot be reset.

The posterior is read thinly: the ``posterior`` group's ``attributes`` variable (dims
``chain, draw, participant, attribute``) of a file ``teachermodel fit`` wrote, summarised as
the mean and the 5%/95% quantiles (a 90% interval, as ``teachermodel summary`` reports).
"""

from __future__ import annotations

import secrets
import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import pandas as pd
from fastapi import Depends, FastAPI, Header
from pydantic import BaseModel, ConfigDict, Field

from teachermodel.app import export
from teachermodel.app.store import Rejected, Store
from teachermodel.app.trials import PRACTICE, Robot
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError

__all__ = ["PARTICIPANT_ID", "add_routes", "overview", "posterior_view"]

PARTICIPANT_ID = r"[A-Za-z0-9._\-]{1,40}"
"""A participant id: 1 to 40 letters, digits, ``.``, ``_``, ``-`` (a regular expression that
is valid in Python and as an HTML ``pattern``, which browsers compile with the ``v`` flag)."""

Participant = Annotated[str, Field(pattern=f"^{PARTICIPANT_ID}$")]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class NewParticipant(_Body):
    """A participant id to register (`PARTICIPANT_ID`)."""

    participant: Participant


class TrialReset(_Body):
    """A trial to reset: the participant and the plan's session name."""

    participant: Participant
    session: Annotated[str, Field(max_length=40)]


def add_routes(
    app: FastAPI,
    store: Store,
    robot: Robot,
    token: str,
    posterior: Path | None,
    *,
    ranges: dict,
    idle: float,
) -> None:
    """Add the ``/api/researcher/*`` routes to ``app`` (``ranges``: the sliders' ranges;
    ``idle``: seconds of silence after which an unfinished trial is interrupted)."""

    def authorised(authorization: Annotated[str | None, Header()] = None) -> None:
        given = (authorization or "").removeprefix("Bearer ").strip()
        if not secrets.compare_digest(given.encode(), token.encode()):
            raise Rejected(401, "the researcher token is missing or wrong")

    guard = [Depends(authorised)]

    @app.post("/api/researcher/participants", dependencies=guard)
    def add_participant(body: NewParticipant) -> dict:
        """Register a participant (or find them, whatever the case): their id and page key."""
        who, key = store.add_participant(body.participant)
        return {"participant": who, "key": key}

    @app.post("/api/researcher/trials/reset", dependencies=guard)
    def reset_trial(body: TrialReset) -> dict:
        """Reset a participant's finished or interrupted trial so that they can do it again."""
        return store.reset_trial(body.participant, body.session, idle)

    @app.get("/api/researcher/overview", dependencies=guard)
    def get_overview() -> dict:
        """Every participant's progress and trials, §4a statistics, self-report and
        posterior; the sliders' ranges and the participant id pattern."""
        return {
            **overview(store, robot, posterior, idle),
            "ranges": ranges,
            "participant_pattern": PARTICIPANT_ID,
        }

    @app.post("/api/researcher/export", dependencies=guard)
    def export_study() -> dict:
        """Write the study tables into the study directory (as ``teachermodel app export``);
        refused (409) while there is nothing to export."""
        try:
            result = export.write(store.path.parent, store, robot.task)
        except StudyError as exc:
            raise Rejected(409, str(exc)) from None
        return {
            "directory": str(store.path.parent),
            "actions": len(result.actions),
            "presses": len(result.presses),
            "trials": len(result.trials),
            "incomplete": int((~result.trials["complete"]).sum()),
            "reset": int(result.trials["reset"].sum()),
        }


def overview(store: Store, robot: Robot, posterior: Path | None, idle: float) -> dict:
    """The researcher page's data (see `add_routes`); NaN becomes None.

    Each participant's ``trials`` are their started trials, ``{"session", "status"}`` in
    plan order (see `teachermodel.app.store.Store.sessions`), and ``resets`` counts their
    reset trials.
    """
    from teachermodel.study import logs
    from teachermodel.study.extract import extract

    dump = store.dump()
    tables = export.tables(store, robot.task.env_id)
    stats = pd.DataFrame(columns=["participant", *ATTRIBUTES])
    if not tables.actions.empty:
        study = logs.Study(
            tables.actions, tables.presses, None, logs.StudyConfig(), store.path.parent, ""
        )
        with warnings.catch_warnings():  # undefined statistics are shown as blanks
            warnings.simplefilter("ignore")
            stats = extract(study)
    stats = stats.set_index("participant")
    reports = {r["participant"]: r for r in dump["self_reports"]}
    reset_ids = {r["trial"] for r in dump["resets"]}
    fitted = posterior_view(posterior) if posterior is not None and posterior.is_file() else {}
    rows = []
    for p in dump["participants"]:
        who = p["participant"]
        mine = tables.trials[(tables.trials["participant"] == who) & ~tables.trials["reset"]]
        status = store.sessions(who, idle)
        rows.append(
            {
                "participant": who,
                "key": p["key"],
                "trials_started": len(mine),
                "trials_finished": int(mine["complete"].sum()),
                "presses": int(mine["presses"].sum()),
                "trials": [
                    {"session": s, "status": status[s]["status"]}
                    for s in sorted(status, key=lambda s: (s != PRACTICE, s))
                ],
                "resets": sum(
                    r["id"] in reset_ids for r in dump["trials"] if r["participant"] == who
                ),
                "slider_moves": sum(e["participant"] == who for e in dump["slider_events"]),
                "extracted": _clean(stats.loc[who].to_dict()) if who in stats.index else None,
                "self_report": (
                    {a: reports[who][a] for a in ATTRIBUTES} if who in reports else None
                ),
                "posterior": fitted.get(who),
            }
        )
    return {
        "participants": rows,
        "attributes": list(ATTRIBUTES),
        "posterior_file": str(posterior) if fitted else None,
    }


def posterior_view(path: Path) -> dict[str, dict[str, list[float]]]:
    """``{participant: {attribute: [mean, q05, q95]}}`` from a posterior file."""
    import xarray as xr

    with xr.open_datatree(path) as tree:
        attrs = tree["posterior"]["attributes"].load()
    attrs = attrs.sel(attribute=list(ATTRIBUTES))
    mean = attrs.mean(("chain", "draw")).transpose("participant", "attribute")
    q = attrs.quantile([0.05, 0.95], dim=("chain", "draw")).transpose(
        "quantile", "participant", "attribute"
    )
    out = {}
    for k, who in enumerate(attrs["participant"].values):
        out[str(who)] = {
            a: [float(mean.values[k, j]), float(q.values[0, k, j]), float(q.values[1, k, j])]
            for j, a in enumerate(ATTRIBUTES)
        }
    return out


def _clean(values: dict) -> dict:
    return {k: (None if v is None or not np.isfinite(v) else float(v)) for k, v in values.items()}
