"""The study database (`teachermodel.app.database`): SQLite in WAL mode with every table, a
study's settings fixed by its first run, a stored researcher token, a file that is no database
refused in one line, and a database of an earlier app brought up to date."""

from __future__ import annotations

import sqlite3

import pytest

from teachermodel.app.database import DB_NAME, TABLES, Database
from teachermodel.app.store import Store
from teachermodel.attributes import PERFECT_TEACHER
from teachermodel.errors import StudyError

PERFECT = PERFECT_TEACHER._asdict()


def test_a_new_database_is_sqlite_in_wal_mode_with_every_table_empty(tmp_path):
    database = Database(tmp_path / "new")
    assert database.path == tmp_path / "new" / DB_NAME
    assert database.dump() == {table: [] for table in TABLES}
    with sqlite3.connect(database.path) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_the_first_settings_stay_the_studys(tmp_path):
    assert Database(tmp_path).settings({"seed": 3, "trials": 2}) == {"seed": 3, "trials": 2}
    again = Database(tmp_path).settings({"seed": 0, "trials": 10, "time_scale": 1.0})
    assert again == {"seed": 3, "trials": 2, "time_scale": 1.0}


def test_the_researcher_token_is_stored_with_the_study(tmp_path):
    first = Database(tmp_path).token()
    assert Database(tmp_path).token() == first and len(first) >= 16
    assert Database(tmp_path).token("a-token-given-by-the-lab") == "a-token-given-by-the-lab"
    assert Database(tmp_path).token() == "a-token-given-by-the-lab"


def test_a_write_that_fails_changes_nothing(tmp_path):
    database = Database(tmp_path)
    with pytest.raises(sqlite3.IntegrityError), database.transaction() as conn:
        conn.execute("INSERT INTO participants VALUES ('P01', 'k', 1.0)")
        conn.execute("INSERT INTO participants VALUES ('P02', 'k', 2.0)")  # key not unique
    assert database.dump()["participants"] == []


def test_a_file_that_is_no_database_is_refused_in_one_line(tmp_path):
    (tmp_path / DB_NAME).write_bytes(b"garbage")
    with pytest.raises(StudyError, match="not a study app database") as caught:
        Database(tmp_path)
    assert "\n" not in str(caught.value) and DB_NAME in str(caught.value)


def test_a_database_of_an_earlier_app_keeps_its_self_report_as_history(tmp_path):
    with sqlite3.connect(tmp_path / "study.sqlite") as conn:  # the tables as they were
        conn.executescript("""
            CREATE TABLE participants (participant TEXT PRIMARY KEY, key TEXT UNIQUE NOT NULL,
                created REAL NOT NULL);
            CREATE TABLE self_reports (participant TEXT PRIMARY KEY REFERENCES participants,
                id TEXT UNIQUE NOT NULL, frequency REAL NOT NULL, delay REAL NOT NULL,
                strictness REAL NOT NULL, bias REAL NOT NULL, accuracy REAL NOT NULL,
                saved REAL NOT NULL);
            INSERT INTO participants VALUES ('E01', 'key-of-e01', 1.0);
            INSERT INTO self_reports VALUES ('E01', 'report-old-1', 0.5, 1.0, 0.5, 0.5, 0.9, 2.0);
        """)
    conn.close()
    store = Store(tmp_path)
    assert store.self_report("E01")["frequency"] == 0.5
    assert store.save_self_report("E01", "report-new-1", {**PERFECT, "frequency": 0.6})
    saves = store.dump()["self_report_saves"]
    assert [(r["id"], r["frequency"]) for r in saves] == [
        ("report-old-1", 0.5),
        ("report-new-1", 0.6),
    ]
    assert store.self_report("E01")["frequency"] == 0.6
    assert store.add_participant("e01") == ("E01", "key-of-e01")
