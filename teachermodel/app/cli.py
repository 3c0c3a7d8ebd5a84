"""``teachermodel app``: run the study app, export its study (registered by `teachermodel.cli`).

``teachermodel app STUDY_DIR`` is short for ``teachermodel app serve STUDY_DIR``.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup

from teachermodel.errors import StudyError

__all__ = ["app", "settings"]

DEFAULTS = {"seed": 0, "trials": 10, "time_scale": 1.0}
"""A study's settings unless given when its first server starts."""


class _ServeByDefault(TyperGroup):
    """``app STUDY_DIR …`` runs ``app serve STUDY_DIR …``."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["serve", *args]
        return super().parse_args(ctx, args)


app = typer.Typer(cls=_ServeByDefault, no_args_is_help=True, add_completion=False,
                  help="The study app: collect feedback and self-reports in a "
                       "browser; `app STUDY_DIR` serves, `app export STUDY_DIR` exports.")


def settings(study_dir: str, **given) -> dict:
    """The study's settings: fixed by its first server run; a different value is an error."""
    from teachermodel.app.store import Store

    store = Store(study_dir)
    chosen = {k: (DEFAULTS[k] if v is None else v) for k, v in given.items()}
    stored = store.settings(chosen)
    for name, value in given.items():
        if value is not None and stored[name] != value:
            raise StudyError(f"this study runs with --{name.replace('_', '-')} "
                             f"{stored[name]}, not {value} (fixed by its first run)",
                             file=store.path)
    return stored


@app.command("serve")
def serve_command(
    study_dir: str = typer.Argument(..., metavar="STUDY_DIR",
                                    help="Study directory (created; holds study.sqlite)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind."),
    port: int = typer.Option(8000, "--port", min=0, max=65535, help="Port (0: any free one)."),
    trials: int = typer.Option(None, "--trials", min=1,
                               help="Trials per participant after the practice [default: 10]."),
    seed: int = typer.Option(None, "--seed", min=0,
                             help="Seed of the robot's recordings [default: 0]."),
    time_scale: float = typer.Option(
        None, "--time-scale", min=0.001, max=1.0,
        help="Factor on the 1.2 s action time (tests and demos; a study uses 1) [default: 1]."),
    posterior: str = typer.Option(None, "--posterior", metavar="FILE.nc",
                                  help="Posterior file for the researcher page "
                                       "[default: STUDY_DIR/posterior.nc]."),
) -> None:
    """Serve the study app; prints the researcher page's address with its token."""
    import socket
    from pathlib import Path

    import uvicorn

    from teachermodel import runtime
    from teachermodel.app.server import create_app, new_token
    from teachermodel.app.store import Store
    from teachermodel.app.trials import load_robot

    runtime.configure()

    chosen = settings(study_dir, trials=trials, seed=seed, time_scale=time_scale)
    robot = load_robot(chosen["seed"], chosen["time_scale"])
    token = new_token()
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a restart may reuse the port
    try:
        sock.bind((host, port))
        sock.listen(128)  # connections wait in the backlog until uvicorn runs
    except OSError as err:
        raise StudyError(f"cannot listen on {host}:{port}: {err.strerror}") from None
    shown = f"[{host}]" if ":" in host else host
    base = f"http://{shown}:{sock.getsockname()[1]}"
    web = create_app(Store(study_dir), robot, chosen, token,
                     Path(posterior) if posterior else Path(study_dir) / "posterior.nc")
    print(f"researcher page: {base}/researcher?token={token}", flush=True)
    print(f"token: {token}", flush=True)
    uvicorn.Server(uvicorn.Config(web, log_level="warning")).run(sockets=[sock])


@app.command("export")
def export_command(
    study_dir: str = typer.Argument(..., metavar="STUDY_DIR", help="The app's study directory."),
) -> None:
    """Write actions.csv, presses.csv, self_reports.csv, study.toml (and trials.csv,
    slider_events.csv) into STUDY_DIR from its database; prints the directory."""
    from pathlib import Path

    from teachermodel.app import export
    from teachermodel.app.store import DB_NAME, Store
    from teachermodel.app.trials import load_task

    if not (Path(study_dir) / DB_NAME).is_file():
        raise StudyError(f"no {DB_NAME} here: not a study app directory", file=study_dir)
    stored = Store(study_dir).settings(DEFAULTS)
    result = export.write(study_dir, Store(study_dir), load_task(stored["time_scale"]))
    incomplete = int((~result.trials["complete"]).sum())
    print(f"{len(result.actions)} actions, {len(result.presses)} presses, "
          f"{len(result.trials)} trials ({incomplete} incomplete)", flush=True)
    print(study_dir)
