"""The study app's records and the rules of every write, kept in the study's database
(`teachermodel.app.database`).

Every write is one transaction, done before the server answers, so whatever was acknowledged
survives a closed tab, a crashed browser or a killed server.  Rows that a client creates
carry a client-generated id (presses, trials, slider events, self-reports) or a natural key
(an action is its trial and step); a retried request with the same id and the same content
is acknowledged again and stored once, the same id with other content is a conflict.  A
problem with a request raises `Rejected` (an HTTP status and a one-line reason) and changes
nothing.

Participant ids are compared case-insensitively (``p01`` finds ``P01``, stored as first
typed).  A trial is *finished* once its page says so, *running* while its page keeps
writing (`Store.sessions`), else *interrupted*; a reset trial keeps its rows, is renamed
``<session>-reset<k>`` and listed in the ``resets`` table, and its session can start again.
Every self-report save is kept (``self_report_saves``); the latest is the self-report.
"""

from __future__ import annotations

import secrets
import sqlite3
import time

from teachermodel.app.database import Database
from teachermodel.attributes import ATTRIBUTES

__all__ = ["Rejected", "Store"]

_SEEN = """SELECT t.id, t.session, max(t.started,
    coalesce((SELECT max(received) FROM actions WHERE trial = t.id), 0),
    coalesce((SELECT max(received) FROM presses WHERE trial = t.id), 0)) AS seen
  FROM trials t WHERE t.participant = ? AND t.finished IS NULL
  AND t.id NOT IN (SELECT trial FROM resets)"""
"""The participant's unfinished trials that were not reset, each with its last write."""


class Rejected(Exception):
    """A request the store refuses: ``status`` (HTTP) and a one-line ``reason``."""

    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status
        self.reason = reason


class Store(Database):
    """The study's records in its database: who takes part, their trials, actions, presses,
    slider moves and self-reports, and the rules every write keeps (see the module
    docstring).  Opened as `teachermodel.app.database.Database` is: ``Store(study_dir)``."""

    # ---- participants -------------------------------------------------------------------

    def add_participant(self, participant: str) -> tuple[str, str]:
        """Register ``participant`` (or find them, whatever the case); ``(id, page key)``, the
        id as first registered."""
        with self.transaction() as conn:
            row = conn.execute(
                "SELECT participant, key FROM participants WHERE participant = ? COLLATE NOCASE",
                (participant,),
            ).fetchone()
            if row is not None:
                return row["participant"], row["key"]
            key = secrets.token_urlsafe(18)
            conn.execute(
                "INSERT INTO participants VALUES (?, ?, ?)", (participant, key, time.time())
            )
            return participant, key

    def participant(self, key: str) -> str:
        """The participant whose page key is ``key``; `Rejected` (404) if none."""
        with self.transaction(write=False) as conn:
            row = conn.execute(
                "SELECT participant FROM participants WHERE key = ?", (key,)
            ).fetchone()
        if row is None:
            raise Rejected(404, "unknown participant key")
        return row["participant"]

    def sessions(self, participant: str, idle: float) -> dict[str, dict]:
        """The participant's trials that were not reset, by session: ``{"id", "status"}``.

        ``status`` is ``"finished"``, ``"running"`` (unfinished, and its page wrote less than
        ``idle`` seconds ago) or ``"interrupted"`` (unfinished and silent longer).
        """
        with self.transaction(write=False) as conn:
            rows = conn.execute(
                "SELECT id, session, finished FROM trials WHERE participant = ?"
                " AND id NOT IN (SELECT trial FROM resets)",
                (participant,),
            ).fetchall()
            seen = {r["id"]: r["seen"] for r in conn.execute(_SEEN, (participant,))}
        now = time.time()
        return {
            r["session"]: {
                "id": r["id"],
                "status": (
                    "finished"
                    if r["finished"] is not None
                    else "running"
                    if now - seen[r["id"]] < idle
                    else "interrupted"
                ),
            }
            for r in rows
        }

    def trial(self, participant: str, trial: str) -> dict:
        """Trial ``trial`` of ``participant``: its row, ``session`` as in the plan, ``reset``
        (when it was reset, or None); `Rejected` (404) if there is none."""
        with self.transaction(write=False) as conn:
            row = _trial(conn, participant, trial)
            reset = conn.execute("SELECT * FROM resets WHERE trial = ?", (trial,)).fetchone()
        return {
            **dict(row),
            "session": reset["session"] if reset else row["session"],
            "reset": reset["reset"] if reset else None,
        }

    # ---- feedback collection ------------------------------------------------------------

    def start_trial(
        self, participant: str, trial: str, session: str, trajectory: int, idle: float
    ) -> bool:
        """Record that ``session`` started as trial ``trial``; False if already recorded.

        Refused (409) when the session was started before and not reset, or while another
        trial of the participant is running (see `sessions`; e.g. in a second tab).
        """
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM trials WHERE id = ?", (trial,)).fetchone()
            if old is not None:
                _same(old, participant=participant, session=session, trajectory=trajectory)
                return False
            now = time.time()
            for other in conn.execute(_SEEN, (participant,)):
                if now - other["seen"] < idle:
                    raise Rejected(
                        409,
                        f"trial {other['session']} is running in another page of this participant",
                    )
            if conn.execute(
                "SELECT 1 FROM trials WHERE participant = ? AND session = ?", (participant, session)
            ).fetchone():
                raise Rejected(
                    409, f"session {session} was already started (the researcher can reset it)"
                )
            conn.execute(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, NULL)",
                (trial, participant, session, trajectory, now),
            )
            return True

    def finish_trial(self, participant: str, trial: str) -> None:
        """Mark trial ``trial`` finished (again: no change)."""
        with self.transaction() as conn:
            _trial(conn, participant, trial)
            conn.execute(
                "UPDATE trials SET finished = ? WHERE id = ? AND finished IS NULL",
                (time.time(), trial),
            )

    def reset_trial(self, participant: str, session: str, idle: float) -> dict:
        """Reset the participant's trial of ``session`` so that it can be done again.

        Its actions and presses are kept; the trial is renamed ``<session>-reset<k>`` and
        listed in ``resets`` (left out of the export unless asked).  Refused while it is
        running (409) and when the participant (found whatever the case) or their trial of
        the session does not exist (404).

        Returns
        -------
        dict
            ``{"participant", "session", "renamed", "presses"}``.
        """
        with self.transaction() as conn:
            found = conn.execute(
                "SELECT participant FROM participants WHERE participant = ? COLLATE NOCASE",
                (participant,),
            ).fetchone()
            if found is None:
                raise Rejected(404, f"no participant {participant}")
            participant = found["participant"]
            row = conn.execute(
                "SELECT * FROM trials WHERE participant = ? AND session = ?", (participant, session)
            ).fetchone()
            if row is None:
                raise Rejected(404, f"{participant} has no trial {session} to reset")
            seen = {r["id"]: r["seen"] for r in conn.execute(_SEEN, (participant,))}
            if row["id"] in seen and time.time() - seen[row["id"]] < idle:
                raise Rejected(409, f"trial {session} of {participant} is still running")
            k = (
                1
                + conn.execute(
                    "SELECT count(*) FROM resets r JOIN trials t ON t.id = r.trial"
                    " WHERE t.participant = ? AND r.session = ?",
                    (participant, session),
                ).fetchone()[0]
            )
            renamed = f"{session}-reset{k}"
            conn.execute("UPDATE trials SET session = ? WHERE id = ?", (renamed, row["id"]))
            conn.execute("INSERT INTO resets VALUES (?, ?, ?)", (row["id"], session, time.time()))
            presses = conn.execute(
                "SELECT count(*) FROM presses WHERE trial = ?", (row["id"],)
            ).fetchone()[0]
            return {
                "participant": participant,
                "session": session,
                "renamed": renamed,
                "presses": presses,
            }

    def add_action(
        self,
        participant: str,
        trial: str,
        step: int,
        state: int,
        action: int,
        t_start: float,
        duration: float,
    ) -> bool:
        """Store one action of a trial; False if this step was already stored alike."""
        with self.transaction() as conn:
            old = conn.execute(
                "SELECT * FROM actions WHERE trial = ? AND step = ?", (trial, step)
            ).fetchone()
            _trial(conn, participant, trial, writing=old is None)
            if old is not None:
                _same(old, state=state, action=action, t_start=t_start, duration=duration)
                return False
            before = conn.execute(
                "SELECT max(t_start) FROM actions WHERE trial = ? AND step < ?", (trial, step)
            ).fetchone()[0]
            after = conn.execute(
                "SELECT min(t_start) FROM actions WHERE trial = ? AND step > ?", (trial, step)
            ).fetchone()[0]
            if (before is not None and t_start <= before) or (
                after is not None and t_start >= after
            ):
                raise Rejected(409, f"action {step}: t_start must increase with the step")
            conn.execute(
                "INSERT INTO actions VALUES (?, ?, ?, ?, ?, ?, ?)",
                (trial, step, state, action, t_start, duration, time.time()),
            )
            return True

    def add_press(self, participant: str, press: str, trial: str, t: float, value: int) -> bool:
        """Store one press; False if press ``press`` was already stored alike."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM presses WHERE id = ?", (press,)).fetchone()
            row = _trial(conn, participant, trial, writing=old is None)
            if old is not None:
                _same(old, trial=trial, t=t, value=value)
                return False
            if row["finished"] is not None:
                raise Rejected(409, "the trial is finished")
            conn.execute(
                "INSERT INTO presses VALUES (?, ?, ?, ?, ?)", (press, trial, t, value, time.time())
            )
            return True

    # ---- the slider page (self-report) --------------------------------------------------

    def add_slider_event(
        self, participant: str, event: str, t: float, attribute: str, value: float
    ) -> bool:
        """Log one slider change; False if already logged alike."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM slider_events WHERE id = ?", (event,)).fetchone()
            if old is not None:
                _same(old, participant=participant, t=t, attribute=attribute, value=value)
                return False
            conn.execute(
                "INSERT INTO slider_events VALUES (?, ?, ?, ?, ?, ?)",
                (event, participant, t, attribute, value, time.time()),
            )
            return True

    def save_self_report(self, participant: str, report: str, values: dict) -> bool:
        """Save the participant's self-report; False on a retry.

        A later save becomes the self-report (``self_reports``); every save stays in
        ``self_report_saves``, so a replaced self-report keeps its history.
        """
        with self.transaction() as conn:
            for table in ("self_report_saves", "self_reports"):
                old = conn.execute(f"SELECT * FROM {table} WHERE id = ?", (report,)).fetchone()
                if old is not None:
                    _same(old, participant=participant, **values)
                    return False
            reported, now = [values[a] for a in ATTRIBUTES], time.time()
            conn.execute(
                "INSERT INTO self_report_saves VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (report, participant, *reported, now),
            )
            conn.execute(
                "INSERT OR REPLACE INTO self_reports VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (participant, report, *reported, now),
            )
            return True

    def self_report(self, participant: str) -> dict | None:
        """The participant's saved self-report (the five values), or None."""
        with self.transaction(write=False) as conn:
            row = conn.execute(
                "SELECT * FROM self_reports WHERE participant = ?", (participant,)
            ).fetchone()
        return None if row is None else {a: row[a] for a in ATTRIBUTES}


def _trial(
    conn: sqlite3.Connection, participant: str, trial: str, writing: bool = False
) -> sqlite3.Row:
    row = conn.execute(
        "SELECT * FROM trials WHERE id = ? AND participant = ?", (trial, participant)
    ).fetchone()
    if row is None:
        raise Rejected(404, f"trial {trial} has not started")
    if writing and conn.execute("SELECT 1 FROM resets WHERE trial = ?", (trial,)).fetchone():
        raise Rejected(409, "the trial was reset by the researcher")
    return row


def _same(row: sqlite3.Row, **values) -> None:
    for name, value in values.items():
        if row[name] != value:
            raise Rejected(409, f"id reused with a different {name}")
