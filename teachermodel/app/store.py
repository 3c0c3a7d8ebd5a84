"""The study app's storage: one SQLite file in the study directory, WAL mode.

Every write is one transaction (``BEGIN IMMEDIATE`` … ``COMMIT``, ``synchronous=FULL``), done
before the server answers, so whatever was acknowledged survives a closed tab, a crashed
browser or a killed server.  Rows that a client creates carry a client-generated id (presses,
trials, slider events, self-reports) or a natural key (an action is its trial and step); a
retried request with the same id and the same content is acknowledged again and stored once,
the same id with other content is a conflict.  A problem with a request raises `Rejected`
(an HTTP status and a one-line reason) and changes nothing.
"""

from __future__ import annotations

import json
import secrets
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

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
"""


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
        """The study's settings (JSON values): those stored, else ``defaults``, now stored.

        The first server run of a study fixes its settings (task, seed, trials, time scale),
        so that every participant gets the same design and ``app export`` knows it.
        """
        with self.transaction() as conn:
            stored = {r["name"]: json.loads(r["value"])
                      for r in conn.execute("SELECT name, value FROM settings")}
            for name, value in defaults.items():
                if name not in stored:
                    conn.execute("INSERT INTO settings VALUES (?, ?)", (name, json.dumps(value)))
                    stored[name] = value
            return stored

    # ---- participants -------------------------------------------------------------------

    def add_participant(self, participant: str) -> str:
        """Register ``participant`` (or find them); return their page key."""
        with self.transaction() as conn:
            row = conn.execute("SELECT key FROM participants WHERE participant = ?",
                               (participant,)).fetchone()
            if row is not None:
                return row["key"]
            key = secrets.token_urlsafe(18)
            conn.execute("INSERT INTO participants VALUES (?, ?, ?)",
                         (participant, key, time.time()))
            return key

    def participant(self, key: str) -> str:
        """The participant whose page key is ``key``; `Rejected` (404) if none."""
        with self.transaction(write=False) as conn:
            row = conn.execute("SELECT participant FROM participants WHERE key = ?",
                               (key,)).fetchone()
        if row is None:
            raise Rejected(404, "unknown participant key")
        return row["participant"]

    def sessions(self, participant: str) -> dict[str, dict]:
        """The participant's trials by session: ``{"id", "finished"}``."""
        with self.transaction(write=False) as conn:
            rows = conn.execute("SELECT id, session, finished FROM trials WHERE participant = ?",
                                (participant,)).fetchall()
        return {r["session"]: {"id": r["id"], "finished": r["finished"] is not None}
                for r in rows}

    # ---- feedback collection ------------------------------------------------------------

    def start_trial(self, participant: str, trial: str, session: str, trajectory: int) -> bool:
        """Record that ``session`` started as trial ``trial``; False if already recorded."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM trials WHERE id = ?", (trial,)).fetchone()
            if old is not None:
                _same(old, participant=participant, session=session, trajectory=trajectory)
                return False
            if conn.execute("SELECT 1 FROM trials WHERE participant = ? AND session = ?",
                            (participant, session)).fetchone():
                raise Rejected(409, f"session {session} was already started")
            conn.execute("INSERT INTO trials VALUES (?, ?, ?, ?, ?, NULL)",
                         (trial, participant, session, trajectory, time.time()))
            return True

    def finish_trial(self, participant: str, trial: str) -> None:
        """Mark trial ``trial`` finished (again: no change)."""
        with self.transaction() as conn:
            _trial(conn, participant, trial)
            conn.execute("UPDATE trials SET finished = ? WHERE id = ? AND finished IS NULL",
                         (time.time(), trial))

    def add_action(self, participant: str, trial: str, step: int, state: int, action: int,
                   t_start: float, duration: float) -> bool:
        """Store one action of a trial; False if this step was already stored alike."""
        with self.transaction() as conn:
            _trial(conn, participant, trial)
            old = conn.execute("SELECT * FROM actions WHERE trial = ? AND step = ?",
                               (trial, step)).fetchone()
            if old is not None:
                _same(old, state=state, action=action, t_start=t_start, duration=duration)
                return False
            before = conn.execute("SELECT max(t_start) FROM actions WHERE trial = ? AND step < ?",
                                  (trial, step)).fetchone()[0]
            after = conn.execute("SELECT min(t_start) FROM actions WHERE trial = ? AND step > ?",
                                 (trial, step)).fetchone()[0]
            if (before is not None and t_start <= before) or (after is not None
                                                              and t_start >= after):
                raise Rejected(409, f"action {step}: t_start must increase with the step")
            conn.execute("INSERT INTO actions VALUES (?, ?, ?, ?, ?, ?, ?)",
                         (trial, step, state, action, t_start, duration, time.time()))
            return True

    def add_press(self, participant: str, press: str, trial: str, t: float, value: int) -> bool:
        """Store one press; False if press ``press`` was already stored alike."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM presses WHERE id = ?", (press,)).fetchone()
            row = _trial(conn, participant, trial)
            if old is not None:
                _same(old, trial=trial, t=t, value=value)
                return False
            if row["finished"] is not None:
                raise Rejected(409, "the trial is finished")
            conn.execute("INSERT INTO presses VALUES (?, ?, ?, ?, ?)",
                         (press, trial, t, value, time.time()))
            return True

    # ---- oracle modification (self-report) ----------------------------------------------

    def add_slider_event(self, participant: str, event: str, t: float, attribute: str,
                         value: float) -> bool:
        """Log one slider change; False if already logged alike."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM slider_events WHERE id = ?", (event,)).fetchone()
            if old is not None:
                _same(old, participant=participant, t=t, attribute=attribute, value=value)
                return False
            conn.execute("INSERT INTO slider_events VALUES (?, ?, ?, ?, ?, ?)",
                         (event, participant, t, attribute, value, time.time()))
            return True

    def save_self_report(self, participant: str, report: str, values: dict) -> bool:
        """Save the participant's self-report (a later save replaces it); False on a retry."""
        with self.transaction() as conn:
            old = conn.execute("SELECT * FROM self_reports WHERE id = ?", (report,)).fetchone()
            if old is not None:
                _same(old, participant=participant, **values)
                return False
            conn.execute("INSERT OR REPLACE INTO self_reports VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                         (participant, report, values["frequency"], values["delay"],
                          values["strictness"], values["bias"], values["accuracy"], time.time()))
            return True

    # ---- reading everything (researcher, export) ----------------------------------------

    def dump(self) -> dict[str, list[dict]]:
        """Every table as a list of row dicts (one consistent snapshot)."""
        with self.transaction(write=False) as conn:
            return {table: [dict(r) for r in conn.execute(f"SELECT * FROM {table}")]
                    for table in ("participants", "trials", "actions", "presses",
                                  "slider_events", "self_reports")}


def _trial(conn: sqlite3.Connection, participant: str, trial: str) -> sqlite3.Row:
    row = conn.execute("SELECT * FROM trials WHERE id = ? AND participant = ?",
                       (trial, participant)).fetchone()
    if row is None:
        raise Rejected(404, f"trial {trial} has not started")
    return row


def _same(row: sqlite3.Row, **values) -> None:
    for name, value in values.items():
        if row[name] != value:
            raise Rejected(409, f"id reused with a different {name}")
