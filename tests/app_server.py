"""Helpers of the study app's tests: a server on 127.0.0.1 in a thread or as ``teachermodel
app`` in a subprocess, and JSON requests."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

TOKEN = "researcher-token-of-the-tests"
FAST = 0.05  # time scale of the browser tests: a 1.2 s action lasts 60 ms


class Served(NamedTuple):
    """A running app: its base URL, its store, its robot."""

    url: str
    store: object
    robot: object


@contextmanager
def serve(study_dir, trials: int = 2, time_scale: float = FAST, idle: float | None = None):
    """Run the app of ``study_dir`` on a free port of 127.0.0.1 until the block ends (the
    researcher page reads ``study_dir/posterior.nc`` when it exists; ``idle``: seconds after
    which a silent trial is interrupted, default the app's)."""
    import uvicorn

    from teachermodel.app.cli import settings
    from teachermodel.app.server import create_app
    from teachermodel.app.store import Store
    from teachermodel.app.trials import load_robot

    chosen = settings(str(study_dir), trials=trials, seed=0, time_scale=time_scale)
    robot = load_robot(0, time_scale)
    store = Store(study_dir)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    web = create_app(store, robot, chosen, TOKEN, Path(study_dir) / "posterior.nc", idle=idle)
    server = uvicorn.Server(uvicorn.Config(web, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        thread.join(0.02)
    try:
        yield Served(f"http://127.0.0.1:{sock.getsockname()[1]}", store, robot)
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()


def call(
    url: str,
    path: str,
    body=None,
    *,
    key: str | None = None,
    token: str | None = None,
    raw: bytes | None = None,
    method: str | None = None,
) -> tuple[int, dict]:
    """``(status, JSON answer)`` of a request; ``body`` is sent as JSON, ``raw`` as is."""
    headers = {"Content-Type": "application/json"}
    if key is not None:
        headers["X-Participant-Key"] = key
    if token is not None:
        headers["Authorization"] = f"Bearer {token}"
    data = raw if raw is not None else None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(
        url + path, data=data, headers=headers, method=method or ("GET" if data is None else "POST")
    )
    try:
        with urllib.request.urlopen(request, timeout=30) as answer:
            return answer.status, json.loads(answer.read() or b"{}")
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read() or b"{}")


def participant(served: Served, who: str) -> str:
    """Register ``who`` through the researcher API; their page key."""
    status, answer = call(
        served.url, "/api/researcher/participants", {"participant": who}, token=TOKEN
    )
    assert status == 200, answer
    return answer["key"]


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start(study_dir: Path, port: int, *options: str) -> tuple[subprocess.Popen, str]:
    """``teachermodel app study_dir --port port *options`` in a subprocess (output to a log
    file in ``study_dir``) once it listens, and the token it printed."""
    log = study_dir / f"server-{time.monotonic_ns()}.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "teachermodel",
                "app",
                str(study_dir),
                "--port",
                str(port),
                *options,
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
        )
    deadline = time.monotonic() + 120
    while "token: " not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    return proc, log.read_text().split("token: ", 1)[1].split()[0]
