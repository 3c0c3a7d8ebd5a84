"""The study app's HTTP server (FastAPI): static pages, the participant API, the researcher API.

Participant pages (``/feedback``, and ``/oracle``: the slider page) authenticate with the
participant's page key (header ``X-Participant-Key``), which the researcher page hands out; a
key reaches only its own participant's plan, saved self-report and writes, never anybody
else's data.  The researcher API needs the study's token
(`teachermodel.app.database.Database.token`; header ``Authorization: Bearer TOKEN``).  Every
write is one `teachermodel.app.store.Store` transaction, answered after its commit.

Bodies are strict JSON: a number must be a JSON number (``"1.5"`` and ``true`` are refused),
an integer an integer.  A press, and an action's end, must lie within its trial's span: from
0 to the end of the trial's last action plus the model's ``attribution.max_delay``
(`teachermodel.model.spec`), the longest delay a press may answer an action with.  Slider
values and self-reports must lie within the sliders' ranges (`slider_ranges`, which the
slider page reads from ``/api/oracle``).

Bad requests get a 4xx and ``{"error": "<one line>"}`` and change nothing: an unknown key
(404), malformed JSON or a missing, extra, mistyped or out-of-range field (422), a press in a
trial that has not started (404), a reused id with other content, a second trial while one
runs, a write to a finished or reset trial (409), a body over `MAX_BODY_BYTES` (413).  The API
is described at ``/openapi.json``.
"""

import math
import zlib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from fastapi import Depends, FastAPI, Header, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from pydantic import AfterValidator, BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException

from teachermodel.app import researcher
from teachermodel.app.pages import PAGES, STATIC, render
from teachermodel.app.store import Rejected, Store
from teachermodel.app.trials import Robot
from teachermodel.attributes import ATTRIBUTES, PERFECT_TEACHER

__all__ = ["IDLE_S", "MAX_BODY_BYTES", "SLIDERS", "create_app", "replay_labels", "slider_ranges"]

MAX_BODY_BYTES = 16_384
"""Largest request body accepted (a press is under 200 bytes)."""

SLIDERS = {
    "frequency": (0.0, 1.0, 0.01),
    "delay": (0.0, 3.0, 0.05),
    "strictness": (0.0, 1.0, 0.01),
    "bias": (0.0, 1.0, 0.01),
    "accuracy": (0.0, 1.0, 0.01),
}
"""Each slider's ``(min, max, step)`` at time scale 1: the one definition of the ranges the
slider page shows and the server accepts (the delay in seconds, scaled by `slider_ranges`)."""

IDLE_S = 5.0
"""Seconds of silence, beyond the longest action, after which an unfinished trial counts as
interrupted rather than running (its page writes at every action)."""

ClientId = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{8,64}$")]
Seconds = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Value = Annotated[float, Field(allow_inf_nan=False)]


def _sign(value: int) -> int:
    if value not in (-1, 1):
        raise ValueError("must be -1 or 1")
    return value


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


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
    value: Annotated[int, AfterValidator(_sign)]


class SelfReport(_Body):
    """Slider values: the five attributes (delay in seconds), each within its slider's range
    (`slider_ranges`, checked by the routes)."""

    frequency: Value
    delay: Value
    strictness: Value
    bias: Value
    accuracy: Value


class SliderEvent(_Body):
    """One slider move at ``t`` seconds on the slider page's clock."""

    id: ClientId
    t: Annotated[float, Field(ge=0.0, le=86_400.0, allow_inf_nan=False)]
    attribute: Literal["frequency", "delay", "strictness", "bias", "accuracy"]
    value: Value


class SavedReport(SelfReport):
    """The self-report the participant saves, with a client id."""

    id: ClientId


class Replay(_Body):
    """A replay request of the slider page: the slider values and the replay's number."""

    attributes: SelfReport
    replay: Annotated[int, Field(ge=0, le=1_000_000)]


def slider_ranges(time_scale: float) -> dict[str, dict[str, float]]:
    """The sliders' ranges in a study run at ``time_scale``: ``{name: {"min", "max",
    "step"}}``; the delay's range and step are scaled like the robot's moves, so that a delay
    is in seconds of the trial's clock, as the presses and the fitted delay are."""
    out = {}
    for name, (low, high, step) in SLIDERS.items():
        factor = time_scale if name == "delay" else 1.0
        out[name] = {"min": low, "max": round(high * factor, 9), "step": round(step * factor, 9)}
    return out


def replay_labels(robot: Robot, attributes: SelfReport, participant: str, replay: int) -> dict:
    """The simulated teacher's labels on one replayed trajectory (the slider page's robot).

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
    teacher = SimulatedTeacher(
        feedback.Attributes(**attributes.model_dump()),
        n_actions=robot.task.n_actions,
        kappa=math.inf,
        delay_shape=0.0,
    )
    rng = np.random.default_rng([zlib.crc32(participant.encode()), replay])
    sign, delay = teacher.feedback(np.array([s.rank for s in trajectory.steps]), rng)
    labels = [
        {"step": k, "value": int(sign[k]), "t": step.t_start + float(delay[k])}
        for k, step in enumerate(trajectory.steps)
        if sign[k] != 0
    ]
    return {**trajectory.public(), "labels": labels}


def create_app(
    store: Store,
    robot: Robot,
    settings: dict,
    token: str,
    posterior: Path | None = None,
    max_delay: float | None = None,
    idle: float | None = None,
) -> FastAPI:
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
    max_delay
        Seconds a press may come after its trial's last action ends; default: the
        ``attribution.max_delay`` of the default fit spec (`teachermodel.model.spec.load`).
    idle
        Seconds of silence after which an unfinished trial is interrupted; default: the
        longest action plus `IDLE_S`.
    """
    from teachermodel.model import spec

    app = FastAPI(
        title="teachermodel study app",
        version="1",
        docs_url=None,
        redoc_url=None,
        description="Collect binary feedback and self-reports.",
    )
    # (FastAPI's /docs pages load their scripts from a CDN; the app works offline)
    trials = int(settings["trials"])
    ranges = slider_ranges(float(settings["time_scale"]))
    late = spec.load().attribution.max_delay if max_delay is None else float(max_delay)
    if idle is None:
        idle = max(s.duration for tr in robot.trajectories for s in tr.steps) + IDLE_S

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

    def span(who: str, trial: str) -> tuple[float, int]:
        """The trial's span (s) and action count; `Rejected` (404) if it has not started."""
        row = store.trial(who, trial)
        steps = dict(robot.plan(who, trials))[row["session"]].steps
        return steps[-1].t_start + steps[-1].duration + late, len(steps)

    for page in PAGES:
        app.add_api_route(f"/{page}", _page(page), include_in_schema=False)
    app.add_api_route("/", _page("index"), include_in_schema=False)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/plan")
    def get_plan(who: Who) -> dict:
        """The participant's trials in order (practice first), each with its ``status``:
        ``new``, ``running``, ``interrupted`` (unfinished, its page silent) or ``finished``."""
        done = store.sessions(who, idle)
        return {
            "participant": who,
            "sessions": [
                {"session": s, **t.public(), "status": done.get(s, {}).get("status", "new")}
                for s, t in robot.plan(who, trials)
            ],
        }

    @app.post("/api/trials")
    def start_trial(body: TrialStart, who: Who) -> dict:
        """Start a trial of the plan (its clock starts at 0 now, on the client); refused while
        another trial of the participant runs."""
        trajectory = dict(robot.plan(who, trials)).get(body.session)
        if trajectory is None:
            raise Rejected(404, f"session {body.session!r} is not in the plan")
        return {"stored": store.start_trial(who, body.id, body.session, trajectory.index, idle)}

    @app.post("/api/trials/{trial}/finish")
    def finish_trial(trial: ClientId, who: Who) -> dict:
        """Mark a trial finished (its last action has ended)."""
        store.finish_trial(who, trial)
        return {"finished": True}

    @app.post("/api/actions")
    def add_action(body: Action, who: Who) -> dict:
        """Record one action of a started trial (``rank``/``optimal`` come at export); it
        must end within the trial's span."""
        if body.state >= robot.n_states or body.action >= robot.task.n_actions:
            raise Rejected(422, "state or action outside the task")
        limit, n_steps = span(who, body.trial)
        if body.step >= n_steps:
            raise Rejected(422, f"step: {body.step} is past the trial's {n_steps} actions")
        if body.t_start + body.duration > limit:
            raise Rejected(
                422,
                f"t_start: the action would end at "
                f"{body.t_start + body.duration:g} s, after the trial's span "
                f"({limit:g} s)",
            )
        return {
            "stored": store.add_action(
                who, body.trial, body.step, body.state, body.action, body.t_start, body.duration
            )
        }

    @app.post("/api/presses")
    def add_press(body: Press, who: Who) -> dict:
        """Record one press of a started trial, at most ``max_delay`` after its last action."""
        limit, _ = span(who, body.trial)
        if body.t > limit:
            raise Rejected(
                422,
                f"t: {body.t:g} s is after the trial's span ({limit:g} s: its "
                f"last action's end plus max_delay {late:g} s)",
            )
        return {"stored": store.add_press(who, body.id, body.trial, body.t, body.value)}

    @app.get("/api/oracle")
    def get_oracle(who: Who) -> dict:
        """The slider page's sliders: their ranges, the perfect teacher they start at, and the
        participant's saved self-report (None before the first save)."""
        start = dict(zip(ATTRIBUTES, PERFECT_TEACHER, strict=True))
        return {
            "participant": who,
            "ranges": ranges,
            "start": start,
            "saved": store.self_report(who),
        }

    @app.post("/api/oracle/replay")
    def replay(body: Replay, who: Who) -> dict:
        """One trajectory with the simulated teacher's labels for the slider values."""
        _within(body.attributes.model_dump(), ranges)
        return replay_labels(robot, body.attributes, who, body.replay)

    @app.post("/api/slider-events")
    def slider_event(body: SliderEvent, who: Who) -> dict:
        """Log one slider move."""
        _within({body.attribute: body.value}, ranges)
        return {"stored": store.add_slider_event(who, body.id, body.t, body.attribute, body.value)}

    @app.post("/api/self-report")
    def save_report(body: SavedReport, who: Who) -> dict:
        """Save the slider values as the participant's self-report (a later save replaces
        it; every save is kept)."""
        values = body.model_dump(exclude={"id"})
        _within(values, ranges)
        return {"stored": store.save_self_report(who, body.id, values)}

    researcher.add_routes(app, store, robot, token, posterior, ranges=ranges, idle=idle)
    return app


def _page(name: str):
    if name not in PAGES:  # a page of its own (the index)
        path = STATIC / f"{name}.html"
        return lambda: FileResponse(path)
    html = render(name)
    return lambda: HTMLResponse(html)


def _within(values: dict, ranges: dict) -> None:
    for name in ATTRIBUTES:
        if name in values and not ranges[name]["min"] <= values[name] <= ranges[name]["max"]:
            raise Rejected(
                422,
                f"{name}: {values[name]:g} is outside the slider's range "
                f"{ranges[name]['min']:g} to {ranges[name]['max']:g}",
            )


def _error(status: int, reason: str) -> JSONResponse:
    return JSONResponse({"error": " ".join(reason.split())}, status_code=status)
