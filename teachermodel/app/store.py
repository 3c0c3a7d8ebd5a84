"""The study app's storage: one SQLite file in the study directory, WAL mode.

Every write is one transaction (``BEGIN IMMEDIATE`` … ``COMMIT``, ``synchronous=FULL``), done
before the server answers, so whatever was acknowledged survives a closed tab, a crashed
browser or a killed server.  Rows that a client creates carry a client-generated id (presses,
trials, slider events, self-reports) or a natural key (an action is its trial and step); a
retried request with the same id and the same content is acknowledged again and stored once,
the same id with other content is a conflict.  A problem with a request raises `Rejected`
(an HTTP status and a one-line reason) and changes nothing.

Participant ids are compared case-insensitively (``p01`` finds ``P01``, stored as first
typed).  A trial is *finished* once its page says so, *running* while its page keeps
writing (`Store.sessions`), else *interrupted*; a reset trial keeps its rows, is renamed
``<session>-reset<k>`` and listed in the ``resets`` table, and its session can start again.
Every self-report save is kept (``self_report_saves``); the latest is the self-report.
The researcher token is a stored setting (`Store.token`).
"""

from __future__ import annotations

import json
import secrets
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError

__all__ = ["DB_NAME", "Rejected", "Store"]

DB_NAME = "study.sqlite"
"""The database's file name inside the study directory."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS settings (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS participants (
    participant TEXT PRIMARY KEY, key TEXT UNIQUE NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS trials (
    id TEXT PRIMARY KEY, participant TEXT NOT NULL REFERENCES participants,
    session TEXT NOT NULL, trajectory INTEGER NOT NULL, started REAL NOT NULL,
    finished REAL, UNIQUE (participant, session));
CREATE TABLE IF NOT EXISTS actions (
    trial TEXT NOT NULL REFERENCES trials, step INTEGER NOT NULL, state INTEGER NOT NULL,
    action INTEGER NOT NULL, t_start REAL NOT NULL, duration REAL NOT NULL,
    received REAL NOT NULL, PRIMARY KEY (trial, step));
CREATE TABLE IF NOT EXISTS presses (
    id TEXT PRIMARY KEY, trial TEXT NOT NULL REFERENCES trials, t REAL NOT NULL,
    value INTEGER NOT NULL, received REAL NOT NULL);
CREATE TABLE IF NOT EXISTS slider_events (
    id TEXT PRIMARY KEY, participant TEXT NOT NULL REFERENCES participants, t REAL NOT NULL,
    attribute TEXT NOT NULL, value REAL NOT NULL, received REAL NOT NULL);
CREATE TABLE IF NOT EXISTS self_reports (
    participant TEXT PRIMARY KEY REFERENCES participants, id TEXT UNIQUE NOT NULL,
    frequency REAL NOT NULL, delay REAL NOT NULL, strictness REAL NOT NULL, bias REAL NOT NULL,
    accuracy REAL NOT NULL, saved REAL NOT NULL);
CREATE TABLE IF NOT EXISTS self_report_saves (
    id TEXT PRIMARY KEY, participant TEXT NOT NULL REFERENCES participants,
    frequency REAL NOT NULL, delay REAL NOT NULL, strictness REAL NOT NULL, bias REAL NOT NULL,
    accuracy REAL NOT NULL, saved REAL NOT NULL);
CREATE TABLE IF NOT EXISTS resets (
    trial TEXT PRIMARY KEY REFERENCES trials, session TEXT NOT NULL, reset REAL NOT NULL);
CREATE INDEX IF NOT EXISTS presses_by_trial ON presses (trial);
-- a database from before self_report_saves existed: its history so far is its self-reports
INSERT OR IGNORE INTO self_report_saves SELECT id, participant, frequency, delay, strictness,
    bias, accuracy, saved FROM self_reports;
"""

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


class Store:
    """The study database ``STUDY_DIR/study.sqlite`` (created on first use).

    Parameters
    ----------
    study_dir
        The study directory (created if missing).

    Raises
    ------
    StudyError
        ``study.sqlite`` exists but is not a readable SQLite database.
    """

    def __init__(self, study_dir):
        self.path = Path(study_dir) / DB_NAME
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            with sqlite3.connect(self.path) as conn:
                conn.execute("PRAGMA journal_mode=WAL")
                conn.executescript(_SCHEMA)
            conn.close()
        except sqlite3.DatabaseError as exc:
            raise StudyError(f"not a study app database ({exc})", file=self.path) from None

    @contextmanager
    def transaction(self, write: bool = True) -> Iterator[sqlite3.Connection]:
        """One transaction on a fresh connection: committed on success, rolled back on error.

        A write transaction takes the write lock at once (``BEGIN IMMEDIATE``); a read-only
        one (``write=False``) reads one consistent snapshot without blocking writers.
        """
        conn = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        conn.row_factory = sqlite3.Row
        try:
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute("PRAGMA foreign_keys=ON")
            conn.execute("BEGIN IMMEDIATE" if write else "BEGIN")
            try:
                yield conn
            except BaseException:
                conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")
        finally:
            conn.close()

    def settings(self, defaults: dict) -> dict:
        """The study's settings (JSON values) named in ``defaults``: those stored, else the
        default, now stored.

        The first server run of a study fixes its settings (task, seed, trials, time scale),
        so that every participant gets the same design and ``app export`` knows it.
        """
        with self.transaction() as conn:
            stored = {
                r["name"]: json.loads(r["value"])
                for r in conn.execute("SELECT name, value FROM settings")
            }
            for name, value in defaults.items():
                if name not in stored:
                    conn.execute("INSERT INTO settings VALUES (?, ?)", (name, json.dumps(value)))
                    stored[name] = value
            return {name: stored[name] for name in defaults}

    def token(self, given: str | None = None) -> str:
        """The researcher token: ``given`` (now stored), else the stored one, else a new one
        (stored), so that a restarted server keeps its researcher pages working."""
        with self.transaction() as conn:
            row = conn.execute("SELECT value FROM settings WHERE name = 'token'").fetchone()
            token = given or (json.loads(row["value"]) if row else secrets.token_urlsafe(24))
            conn.execute(
                "INSERT OR REPLACE INTO settings VALUES ('token', ?)", (json.dumps(token),)
            )
            return token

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

    # ---- oracle modification (self-report) ----------------------------------------------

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

    # ---- reading everything (researcher, export) ----------------------------------------

    def dump(self) -> dict[str, list[dict]]:
        """Every table as a list of row dicts (one consistent snapshot)."""
        with self.transaction(write=False) as conn:
            return {
                table: [dict(r) for r in conn.execute(f"SELECT * FROM {table}")]
                for table in (
                    "participants",
                    "trials",
                    "actions",
                    "presses",
                    "slider_events",
                    "self_reports",
                    "self_report_saves",
                    "resets",
                )
            }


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
