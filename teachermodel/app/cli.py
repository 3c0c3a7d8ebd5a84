"""``teachermodel app``: run the study app, export its study (registered by `teachermodel.cli`).

``teachermodel app STUDY_DIR`` is short for ``teachermodel app serve STUDY_DIR``.  One server
at a time serves a study: it holds ``STUDY_DIR/study.lock`` locked (``flock``, released when
its process ends, however it ends) and writes its address to ``STUDY_DIR/server.json``, which
a second server names in its refusal.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup

from teachermodel.errors import StudyError

__all__ = ["LOCK_NAME", "SERVER_NAME", "app", "claim", "settings"]

LOCK_NAME = "study.lock"
"""The file a running server holds locked inside the study directory."""

SERVER_NAME = "server.json"
"""Where the running server writes its address and process id."""

DEFAULTS = {"seed": 0, "trials": 10, "time_scale": 1.0}
"""A study's settings unless given when its first server starts."""


class _ServeByDefault(TyperGroup):
    """``app STUDY_DIR …`` runs ``app serve STUDY_DIR …``."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["serve", *args]
        return super().parse_args(ctx, args)


app = typer.Typer(
    cls=_ServeByDefault,
    no_args_is_help=True,
    add_completion=False,
    help="The study app: collect feedback and self-reports in a browser. "
    "`app STUDY_DIR [OPTIONS]` is `app serve STUDY_DIR [OPTIONS]` (serve "
    "the study; `app serve --help` lists the options and their defaults); "
    "`app export STUDY_DIR` writes its study tables.",
)


def _setting(name: str, help: str, **limits):
    """The option of setting ``name``: unset by default, so that `settings` keeps the study's
    value (or `DEFAULTS`' in a new study)."""
    return typer.Option(
        None,
        f"--{name.replace('_', '-')}",
        show_default=f"{DEFAULTS[name]:g}, or the study's",
        help=f"{help}; fixed by the study's first run.",
        **limits,
    )


def settings(study_dir: str, **given) -> dict:
    """The study's settings: fixed by its first server run; a different value is an error."""
    from teachermodel.app.database import Database

    store = Database(study_dir)
    chosen = {k: (DEFAULTS[k] if v is None else v) for k, v in given.items()}
    stored = store.settings(chosen)
    for name, value in given.items():
        if value is not None and stored[name] != value:
            raise StudyError(
                f"this study runs with --{name.replace('_', '-')} "
                f"{stored[name]}, not {value} (fixed by its first run)",
                file=store.path,
            )
    return stored


def claim(study_dir: str) -> int:
    """Lock ``study_dir`` for this process's server; the lock's file descriptor (kept open
    for as long as the server runs).

    Raises
    ------
    StudyError
        Another process serves the study: names its address and process id.
    """
    import fcntl
    import json
    import os
    from pathlib import Path

    folder = Path(study_dir)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        try:
            running = json.loads((folder / SERVER_NAME).read_text(encoding="utf-8"))
            who = f"at {running['url']} (process {running['pid']})"
        except (OSError, ValueError, KeyError, TypeError):
            who = "(still starting)"
        raise StudyError(
            f"another server already serves this study {who}; stop it first", file=folder
        ) from None
    return fd


@app.command("serve")
def serve_command(
    study_dir: str = typer.Argument(
        ..., metavar="STUDY_DIR", help="Study directory (created; holds study.sqlite)."
    ),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind."),
    port: int = typer.Option(8000, "--port", min=0, max=65535, help="Port (0: any free one)."),
    trials: int = _setting("trials", "Trials per participant after the practice", min=1),
    seed: int = _setting("seed", "Seed of the robot's recordings", min=0),
    time_scale: float = _setting(
        "time_scale",
        "Factor on the 1.2 s action time (tests and demos; a study uses 1)",
        min=0.001,
        max=1.0,
    ),
    token: str = typer.Option(
        None,
        "--token",
        show_default="the study's, else a new one",
        help="Researcher token (16 to 128 letters, digits, - or _); "
        "stored with the study, so a restart keeps it.",
    ),
    posterior: str = typer.Option(
        None,
        "--posterior",
        metavar="FILE.nc",
        show_default="STUDY_DIR/posterior.nc",
        help="Posterior file for the researcher page.",
    ),
) -> None:
    """Serve the study app; prints the researcher page's address with its token."""
    import os
    import re

    if token is not None and not re.fullmatch(r"[A-Za-z0-9_-]{16,128}", token):
        raise StudyError("--token must be 16 to 128 letters, digits, - or _")
    lock = claim(study_dir)
    try:
        _serve(
            study_dir,
            host,
            port,
            settings(study_dir, trials=trials, seed=seed, time_scale=time_scale),
            token,
            posterior,
        )
    finally:
        os.close(lock)  # (the end of the process releases it too, however it ends)


def _serve(
    study_dir: str, host: str, port: int, chosen: dict, token: str | None, posterior: str | None
) -> None:
    """Bind, announce the address in `SERVER_NAME` and serve until stopped."""
    import json
    import os
    import socket
    from pathlib import Path

    import uvicorn

    from teachermodel import outputs, runtime
    from teachermodel.app.server import create_app
    from teachermodel.app.store import Store
    from teachermodel.app.trials import load_robot

    runtime.configure()
    robot = load_robot(chosen["seed"], chosen["time_scale"])
    store = Store(study_dir)
    token = store.token(token)
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a restart may reuse the port
    try:
        sock.bind((host, port))
        sock.listen(128)  # connections wait in the backlog until uvicorn runs
    except OSError as err:
        raise StudyError(f"cannot listen on {host}:{port}: {err.strerror}") from None
    shown = f"[{host}]" if ":" in host else host
    base = f"http://{shown}:{sock.getsockname()[1]}"
    web = create_app(
        store,
        robot,
        chosen,
        token,
        Path(posterior) if posterior else Path(study_dir) / "posterior.nc",
    )
    announced = outputs.write_text(
        Path(study_dir) / SERVER_NAME, json.dumps({"url": base, "pid": os.getpid()}) + "\n"
    )
    print(f"researcher page: {base}/researcher?token={token}", flush=True)
    print(f"token: {token}", flush=True)
    try:
        uvicorn.Server(uvicorn.Config(web, log_level="warning")).run(sockets=[sock])
    finally:
        announced.unlink(missing_ok=True)  # before the lock goes: a next server writes its own


@app.command("export")
def export_command(
    study_dir: str = typer.Argument(..., metavar="STUDY_DIR", help="The app's study directory."),
    with_reset: bool = typer.Option(
        False,
        "--with-reset",
        help="Also export the trials the researcher reset (as "
        "sessions <participant>-<session>-reset<k>).",
    ),
) -> None:
    """Write the study tables into STUDY_DIR from its database; prints the directory.

    The tables: actions.csv, presses.csv, self_reports.csv, study.toml (what fit reads), and
    trials.csv, slider_events.csv, self_report_saves.csv.
    """
    from pathlib import Path

    from teachermodel.app import export
    from teachermodel.app.database import DB_NAME, Database
    from teachermodel.app.trials import load_task

    if not (Path(study_dir) / DB_NAME).is_file():
        raise StudyError(f"no {DB_NAME} here: not a study app directory", file=study_dir)
    database = Database(study_dir)
    task = load_task(database.settings(DEFAULTS)["time_scale"])
    result = export.write(study_dir, database, task, with_reset)
    incomplete = int((~result.trials["complete"]).sum())
    reset = int(result.trials["reset"].sum())
    print(
        f"{len(result.actions)} actions, {len(result.presses)} presses, "
        f"{len(result.trials)} trials ({incomplete} incomplete, {reset} reset"
        f"{'' if with_reset else ': not exported'})",
        flush=True,
    )
    print(study_dir)
