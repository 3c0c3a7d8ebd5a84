"""The study app's HTTP server (FastAPI): static pages, the participant API, the researcher API.

Participant pages (``/feedback``, ``/oracle``) authenticate with the participant's page key
(header ``X-Participant-Key``), which the researcher page hands out; a key reaches only its own
participant's plan and writes, never anybody's stored data.  The researcher API needs the
token that ``teachermodel app`` prints at start (header ``Authorization: Bearer TOKEN``).
Every write is one `teachermodel.app.store.Store` transaction, answered after its commit.

Bad requests get a 4xx and ``{"error": "<one line>"}`` and change nothing: an unknown key
(404), malformed JSON or a missing, extra or out-of-range field (422), a press in a trial
that has not started (404), a reused id with other content (409), a body over
`MAX_BODY_BYTES` (413).  The API is described at ``/openapi.json``.
"""


import math
import secrets
import zlib
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from fastapi import Depends, FastAPI, Header, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException

from teachermodel.app import researcher
from teachermodel.app.store import Rejected, Store
from teachermodel.app.trials import Robot

__all__ = ["MAX_BODY_BYTES", "create_app", "new_token", "oracle_labels"]

MAX_BODY_BYTES = 16_384
"""Largest request body accepted (a press is under 200 bytes)."""

STATIC = Path(str(resources.files("teachermodel.app").joinpath("static")))

ClientId = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{8,64}$")]
Seconds = Annotated[float, Field(ge=0.0, le=86_400.0, allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TrialStart(_Body):
    """A trial starts: client id and the plan's session name."""

    id: ClientId
    session: Annotated[str, Field(max_length=40)]


class Action(_Body):
    """One robot action as it started on the trial's clock (seconds since the trial start)."""

    trial: ClientId
    step: Annotated[int, Field(ge=0, le=10_000)]
    state: Annotated[int, Field(ge=0)]
    action: Annotated[int, Field(ge=0)]
    t_start: Seconds
    duration: Annotated[float, Field(gt=0.0, le=600.0, allow_inf_nan=False)]


class Press(_Body):
    """One +1/−1 press at ``t`` seconds on the trial's clock."""

    id: ClientId
    trial: ClientId
    t: Seconds
    value: Literal[-1, 1]


class SelfReport(_Body):
    """Slider values: the five attributes (delay in seconds)."""

    frequency: Unit
    delay: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)]
    strictness: Unit
    bias: Unit
    accuracy: Unit


class SliderEvent(_Body):
    """One slider move at ``t`` seconds on the oracle page's clock."""

    id: ClientId
    t: Seconds
    attribute: Literal["frequency", "delay", "strictness", "bias", "accuracy"]
    value: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)]


class SavedReport(SelfReport):
    """The self-report the participant saves, with a client id."""

    id: ClientId


class Replay(_Body):
    """A replay request of the oracle page: the slider values and the replay's number."""

    attributes: SelfReport
    replay: Annotated[int, Field(ge=0, le=1_000_000)]


def oracle_labels(robot: Robot, attributes: SelfReport, participant: str,
                  replay: int) -> dict:
    """The simulated teacher's labels on one replayed trajectory (the oracle page's robot).

    The teacher is `teachermodel.training.teacher.SimulatedTeacher` with the slider values, the
    paper's hard threshold (κ = ∞) and a fixed delay (σ_δ = 0); the trajectory is number
    ``replay`` modulo the recordings; the generator is seeded by ``(participant, replay)``.

    Returns
    -------
    dict
        The trajectory (as the participant page replays it) and ``labels``: one
        ``{"step", "value", "t"}`` per press, ``t`` in seconds since the trajectory's start.
    """
    from teachermodel import feedback
    from teachermodel.training.teacher import SimulatedTeacher

    trajectory = robot.trajectories[replay % len(robot.trajectories)]
    teacher = SimulatedTeacher(feedback.Attributes(**attributes.model_dump()),
                               n_actions=robot.task.n_actions, kappa=math.inf, delay_shape=0.0)
    rng = np.random.default_rng([zlib.crc32(participant.encode()), replay])
    sign, delay = teacher.feedback(np.array([s.rank for s in trajectory.steps]), rng)
    labels = [{"step": k, "value": int(sign[k]), "t": step.t_start + float(delay[k])}
              for k, step in enumerate(trajectory.steps) if sign[k] != 0]
    return {**trajectory.public(), "labels": labels}


def create_app(store: Store, robot: Robot, settings: dict, token: str,
               posterior: Path | None = None) -> FastAPI:
    """The ASGI app of one study.

    Parameters
    ----------
    store
        The study's database.
    robot
        The recorded trajectories (`teachermodel.app.trials.load_robot`).
    settings
        The study's settings (``trials``, ``seed``, ``time_scale``; `Store.settings`).
    token
        The researcher token.
    posterior
        A posterior file for the researcher page's self-report vs. posterior view (read when
        it exists).
    """
    app = FastAPI(title="teachermodel study app", version="1", docs_url=None, redoc_url=None,
                  description="Collect binary feedback and self-reports.")
    # (FastAPI's /docs pages load their scripts from a CDN; the app works offline)
    trials = int(settings["trials"])

    @app.middleware("http")
    async def limit_body(request: Request, call_next):
        length = request.headers.get("content-length")
        if request.method in ("POST", "PUT", "PATCH"):
            if length is None or not length.isdigit():
                return _error(411, "a Content-Length header is required")
            if int(length) > MAX_BODY_BYTES:
                return _error(413, f"request body over {MAX_BODY_BYTES} bytes")
        return await call_next(request)

    @app.exception_handler(RequestValidationError)
    async def invalid(_request, exc: RequestValidationError):
        first = exc.errors()[0]
        if first.get("type") == "json_invalid":
            return _error(422, "body: malformed JSON")
        where = ".".join(str(p) for p in first.get("loc", ()) if p != "body") or "body"
        return _error(422, f"{where}: {first.get('msg', 'invalid')}")

    @app.exception_handler(Rejected)
    async def rejected(_request, exc: Rejected):
        return _error(exc.status, exc.reason)

    @app.exception_handler(HTTPException)  # Starlette's: unknown paths and methods too
    async def http_error(_request, exc: HTTPException):
        return _error(exc.status_code, str(exc.detail))

    def participant(x_participant_key: Annotated[str, Header()]) -> str:
        return store.participant(x_participant_key)

    Who = Annotated[str, Depends(participant)]

    for page in ("feedback", "oracle", "researcher"):
        app.add_api_route(f"/{page}", _page(page), include_in_schema=False)
    app.add_api_route("/", _page("index"), include_in_schema=False)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/plan")
    def get_plan(who: Who) -> dict:
        """The participant's trials in order (practice first), and which are started/done."""
        done = store.sessions(who)
        return {"participant": who, "sessions": [
            {"session": s, **t.public(), "started": s in done,
             "finished": done.get(s, {}).get("finished", False)}
            for s, t in robot.plan(who, trials)]}

    @app.post("/api/trials")
    def start_trial(body: TrialStart, who: Who) -> dict:
        """Start a trial of the plan (its clock starts at 0 now, on the client)."""
        trajectory = dict(robot.plan(who, trials)).get(body.session)
        if trajectory is None:
            raise Rejected(404, f"session {body.session!r} is not in the plan")
        return {"stored": store.start_trial(who, body.id, body.session, trajectory.index)}

    @app.post("/api/trials/{trial}/finish")
    def finish_trial(trial: ClientId, who: Who) -> dict:
        """Mark a trial finished (its last action has ended)."""
        store.finish_trial(who, trial)
        return {"finished": True}

    @app.post("/api/actions")
    def add_action(body: Action, who: Who) -> dict:
        """Record one action of a started trial (``rank``/``optimal`` come at export)."""
        if body.state >= robot.n_states or body.action >= robot.task.n_actions:
            raise Rejected(422, "state or action outside the task")
        return {"stored": store.add_action(who, body.trial, body.step, body.state, body.action,
                                           body.t_start, body.duration)}

    @app.post("/api/presses")
    def add_press(body: Press, who: Who) -> dict:
        """Record one press of a started trial."""
        return {"stored": store.add_press(who, body.id, body.trial, body.t, body.value)}

    @app.post("/api/oracle/replay")
    def replay(body: Replay, who: Who) -> dict:
        """One trajectory with the simulated teacher's labels for the slider values."""
        return oracle_labels(robot, body.attributes, who, body.replay)

    @app.post("/api/slider-events")
    def slider_event(body: SliderEvent, who: Who) -> dict:
        """Log one slider move."""
        return {"stored": store.add_slider_event(who, body.id, body.t, body.attribute,
                                                 body.value)}

    @app.post("/api/self-report")
    def save_report(body: SavedReport, who: Who) -> dict:
        """Save the slider values as the participant's self-report."""
        values = body.model_dump(exclude={"id"})
        return {"stored": store.save_self_report(who, body.id, values)}

    researcher.add_routes(app, store, robot, token, posterior)
    return app


def new_token() -> str:
    """A fresh researcher token."""
    return secrets.token_urlsafe(24)


def _page(name: str):
    path = STATIC / f"{name}.html"

    def page() -> FileResponse:
        return FileResponse(path)

    return page


def _error(status: int, reason: str) -> JSONResponse:
    return JSONResponse({"error": " ".join(reason.split())}, status_code=status)
