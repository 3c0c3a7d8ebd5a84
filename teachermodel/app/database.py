"""The study app's database file: ``STUDY_DIR/study.sqlite``, its tables, transactions and
settings.

The file is SQLite in WAL mode, its tables created on first use (a database of an earlier app
gains the tables it lacks).  Every transaction runs on a fresh connection with
``synchronous=FULL`` and foreign keys on; a write takes the write lock at once (``BEGIN
IMMEDIATE``), so whatever is committed survives a killed server.  The settings table holds
the study's design, fixed by its first server run, and the researcher token.  What the rows
mean and which writes are allowed is `teachermodel.app.store`'s.
"""

from __future__ import annotations

import json
import secrets
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from teachermodel.errors import StudyError

__all__ = ["DB_NAME", "TABLES", "Database"]

DB_NAME = "study.sqlite"
"""The database's file name inside the study directory."""

TABLES = (
    "participants",
    "trials",
    "actions",
    "presses",
    "slider_events",
    "self_reports",
    "self_report_saves",
    "resets",
)
"""The tables of the study's records, in the order `Database.dump` lists them."""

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


class Database:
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

    def dump(self) -> dict[str, list[dict]]:
        """Every table of `TABLES` as a list of row dicts (one consistent snapshot)."""
        with self.transaction(write=False) as conn:
            return {
                table: [dict(r) for r in conn.execute(f"SELECT * FROM {table}")] for table in TABLES
            }
