"""Hostile studies: hypothesis strategies that break the bundled tiny study in one way each.

`broken()` draws a `Case`: the files of a study directory (bytes, or `DIRECTORY` where a
directory stands in for a file) derived from ``teachermodel/data/tiny_study`` by one
mutation — a bad cell (wrong type, NaN, ±inf, empty, out of range), a missing, renamed,
extra or duplicated column, a duplicated key, a non-increasing time, a press in no known
session, a self-report of an unknown person, an empty or header-only file, a foreign
delimiter, non-UTF-8 bytes, a directory for a file, a garbage or ill-typed Parquet file, a
bad ``study.toml`` — with what the one-line error must name: the file, and the column and
row where there is one.  Table mutations are written as CSV or as Parquet (drawn).

`harmless()` draws variants that must load as the very same study: columns reordered, a
UTF-8 BOM, Windows line ends.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from hypothesis import strategies as st

import teachermodel

BASE = Path(teachermodel.__file__).parent / "data" / "tiny_study"
TABLES = ("actions", "presses", "self_reports")
#: a directory stands in for the file
DIRECTORY = object()


def _rows(table: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO((BASE / f"{table}.csv").read_text())))


ROWS = {t: _rows(t) for t in TABLES}
TOML = (BASE / "study.toml").read_bytes()


@dataclass(frozen=True)
class Case:
    """One broken study and what its error must name."""

    kind: str
    files: dict = field(repr=False)
    file: str
    column: str | None = None
    row: int | None = None

    def write(self, study_dir: Path) -> Path:
        """Write the study's files into the new directory ``study_dir``."""
        study_dir.mkdir()
        for name, data in self.files.items():
            if data is DIRECTORY:
                (study_dir / name).mkdir()
                (study_dir / name / "x").write_text("x")
            else:
                (study_dir / name).write_bytes(data)
        return study_dir


def _csv(rows: list[list[str]]) -> bytes:
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(rows)
    return out.getvalue().encode()


def _parquet(data: bytes) -> bytes | None:
    """The CSV ``data`` as Parquet, with the types pandas infers (None: not convertible)."""
    try:
        frame = pd.read_csv(io.BytesIO(data), dtype={"participant": str, "session": str})
        out = io.BytesIO()
        frame.to_parquet(out, index=False)
    except Exception:  # noqa: BLE001 (any failure: this case has no Parquet form)
        return None
    return out.getvalue()


def _study(table: str, data: bytes, parquet: bool = False, toml: bytes = TOML) -> dict:
    files = {f"{t}.csv": _csv(ROWS[t]) for t in TABLES if t != table}
    files[f"{table}.parquet" if parquet else f"{table}.csv"] = data
    files["study.toml"] = toml
    return files


# bad cell values per column: (value, reason); "" is an empty cell (NaN when read)
_NUM = ["nan", "NaN", "", "abc", " ", "1,5"]
_INF = ["inf", "-inf", "Infinity"]
BAD_CELLS = {
    "actions": {
        "participant": [""],
        "session": [""],
        "step": [*_NUM, *_INF, "1.5", "-1", "1e400", "0x1"],
        "state": [*_NUM, *_INF, "2.5", "True"],
        "action": [*_NUM, "-1", "5", "99", "1.5"],
        "t_start": [*_NUM, *_INF],
        "duration": [*_NUM, *_INF, "0", "-1.2", "-0"],
        "rank": [*_NUM, *_INF, "-0.1", "1.5", "2"],
        "optimal": ["", "yes", "2", "nan"],
    },
    "presses": {
        "participant": [""],
        "session": [""],
        "t": [*_NUM, *_INF],
        "value": [*_NUM, *_INF, "0", "2", "-2", "1.5", "0.999"],
    },
    "self_reports": {
        "participant": [""],
        "frequency": ["abc", "-0.1", "1.5", *_INF],
        "delay": ["abc", "-1", *_INF],
        "strictness": ["abc", "-0.1", "1.01", *_INF],
        "bias": ["abc", "-1e-9", "7", *_INF],
        "accuracy": ["abc", "-0.5", "1.5", *_INF],
    },
}
REQUIRED = {t: [c for c in ROWS[t][0] if c != "optimal"] for t in TABLES}


@st.composite
def bad_cell(draw) -> Case:
    """One cell set to a value of the wrong type, NaN, ±inf, empty or out of range."""
    table = draw(st.sampled_from(TABLES))
    column = draw(st.sampled_from(sorted(BAD_CELLS[table])))
    value = draw(st.sampled_from(BAD_CELLS[table][column]))
    rows = [list(r) for r in ROWS[table]]
    row = draw(st.integers(1, len(rows) - 1))
    rows[row][rows[0].index(column)] = value
    data, parquet = _csv(rows), draw(st.booleans())
    if parquet and (converted := _parquet(data)) is not None:
        return Case(
            f"cell {column}={value!r} (parquet)",
            _study(table, converted, True),
            f"{table}.parquet",
            column,
            row,
        )
    return Case(f"cell {column}={value!r}", _study(table, data), f"{table}.csv", column, row)


@st.composite
def bad_columns(draw) -> Case:
    """A required column missing or renamed; an unknown or a duplicated column."""
    table = draw(st.sampled_from(TABLES))
    header = ROWS[table][0]
    how = draw(st.sampled_from(["drop", "rename", "upper", "extra", "duplicate"]))
    column = draw(st.sampled_from(REQUIRED[table]))
    k = header.index(column)
    rows = [list(r) for r in ROWS[table]]
    expect = column
    if how == "drop":
        rows = [r[:k] + r[k + 1 :] for r in rows]
    elif how == "rename":
        rows[0][k] = column + "_x"
    elif how == "upper":
        rows[0][k] = column.upper()
    elif how == "extra":
        expect = draw(st.sampled_from(["notes", "Rank", "optimall", "unnamed"]))
        rows = [r + [expect if i == 0 else "1"] for i, r in enumerate(rows)]
    else:
        rows = [r + [r[k]] for r in rows]
    data, parquet = _csv(rows), draw(st.booleans()) and how != "duplicate"
    if parquet and (converted := _parquet(data)) is not None:
        return Case(
            f"{how} {column} (parquet)", _study(table, converted, True), f"{table}.parquet", expect
        )
    return Case(f"{how} {column}", _study(table, data), f"{table}.csv", expect)


@st.composite
def bad_rows(draw) -> Case:
    """Duplicate keys, non-increasing action times, presses or self-reports of no one."""
    how = draw(
        st.sampled_from(
            [
                "duplicate action",
                "time",
                "press session",
                "press participant",
                "report participant",
                "duplicate report",
            ]
        )
    )
    table = {
        "duplicate action": "actions",
        "time": "actions",
        "duplicate report": "self_reports",
        "report participant": "self_reports",
    }.get(how, "presses")
    rows = [list(r) for r in ROWS[table]]
    header = rows[0]
    row = draw(st.integers(1, len(rows) - 1))
    column = {
        "duplicate action": "step",
        "time": "t_start",
        "press session": "session",
        "press participant": "session",
        "report participant": "participant",
        "duplicate report": "participant",
    }[how]
    if how in ("duplicate action", "duplicate report"):
        rows.insert(row + 1, list(rows[row]))
        if how == "duplicate action":  # same key, later time: only the key is wrong
            t = header.index("t_start")
            rows[row + 1][t] = str(float(rows[-1][t]) + 100.0)
    elif how == "time":
        s = header.index("step")
        row = draw(st.sampled_from([i for i in range(1, len(rows)) if rows[i][s] != "0"]))
        t = header.index("t_start")
        earlier = float(rows[row - 1][t]) - draw(st.sampled_from([0.0, 0.01, 5.0]))
        rows[row][t] = repr(earlier)
    else:
        name = draw(st.sampled_from(["p99", "P01", "p01 ", "x", "0"]))
        rows[row][header.index("participant" if "participant" in how else "session")] = (
            name if "participant" in how else draw(st.sampled_from(["3", "1.0", "01", "s"]))
        )
    data, parquet = _csv(rows), draw(st.booleans())
    if parquet and (converted := _parquet(data)) is not None:
        return Case(
            how + " (parquet)", _study(table, converted, True), f"{table}.parquet", column, row
        )
    return Case(how, _study(table, data), f"{table}.csv", column, row)


@st.composite
def bad_files(draw) -> Case:
    """Empty or header-only files, foreign delimiters, non-UTF-8 bytes, a directory or
    garbage where a file should be, a missing file, both a CSV and a Parquet file."""
    table = draw(st.sampled_from(TABLES))
    how = draw(
        st.sampled_from(
            [
                "empty",
                "header only",
                ";",
                "\t",
                "latin-1",
                "directory",
                "garbage parquet",
                "missing",
                "both",
                "binary",
            ]
        )
    )
    if how == "header only":  # header-only presses or self-reports: a study without any
        table = "actions"
    if how == "missing" and table == "self_reports":
        table = "presses"
    text = _csv(ROWS[table])
    name = f"{table}.csv"
    if how == "empty":
        data = b""
    elif how == "header only":
        data = _csv(ROWS[table][:1])
    elif how in (";", "\t"):
        data = text.replace(b",", how.encode())
    elif how == "latin-1":
        row = draw(st.integers(1, len(ROWS[table]) - 1))
        lines = text.split(b"\n")
        lines[row] = b"\xe9" + lines[row]
        data = b"\n".join(lines)
    elif how == "binary":
        data = draw(st.binary(min_size=1, max_size=64)) + b"\x00\xff"
    elif how == "directory":
        data = DIRECTORY
    elif how == "garbage parquet":
        name, data = f"{table}.parquet", b"PAR1" + draw(st.binary(max_size=64)) + b"PAR1"
    files = _study(table, text)
    del files[f"{table}.csv"]
    if how == "missing":
        return Case(how, files, name)
    if how == "both":
        files[name] = text
        files[f"{table}.parquet"] = _parquet(text)
        return Case(how, files, "")
    files[name] = data
    return Case(f"{how} {table}", files, name)


TOML_CASES = [
    (b'colour = "red"\n', "colour"),
    (b'n_actions = "5"\n', "n_actions"),
    (b"n_actions = 5.0\n", "n_actions"),
    (b"n_actions = true\n", "n_actions"),
    (b"n_actions = 1\n", "n_actions"),
    (b"n_actions = 3\n", "action"),  # the actions use indices up to 4
    (b"action_duration = -1.2\n", "action_duration"),
    (b"action_duration = 0\n", "action_duration"),
    (b"action_duration = nan\n", "action_duration"),
    (b"action_duration = inf\n", "action_duration"),
    (b'action_duration = "1.2"\n', "action_duration"),
    (b"env_id = 3\n", "env_id"),
    (b'env_id = ["a"]\n', "env_id"),
    (b"[env_id]\nx = 1\n", "env_id"),
    (b"n_actions = \n", None),
    (b"n_actions = 5\nn_actions = 5\n", None),
    (b"\xff\xfe n_actions = 5\n", None),
    (b"\x00", None),
    (DIRECTORY, None),
]


@st.composite
def bad_toml(draw) -> Case:
    """A ``study.toml`` with an unknown key, a wrong type or value, broken syntax or bytes."""
    text, key = draw(st.sampled_from(TOML_CASES))
    if text is DIRECTORY:
        return Case(
            "toml directory", _study("actions", _csv(ROWS["actions"]), toml=text), "study.toml"
        )
    if draw(st.booleans()) and key not in (None, "action") and key not in TOML.decode():
        text = TOML + text  # among the valid keys
    file = "actions.csv" if key == "action" else "study.toml"
    return Case(
        f"toml {text[:30]!r}", _study("actions", _csv(ROWS["actions"]), toml=text), file, key
    )


def broken():
    """Any broken study (all the strategies above)."""
    return st.one_of(bad_cell(), bad_columns(), bad_rows(), bad_files(), bad_toml())


@st.composite
def harmless(draw) -> tuple[str, dict]:
    """A study that must load exactly as the tiny study does: reordered columns, a UTF-8
    BOM or Windows line ends in some of its files."""
    files = {}
    for table in TABLES:
        rows = [list(r) for r in ROWS[table]]
        order = draw(st.permutations(range(len(rows[0]))))
        rows = [[r[k] for k in order] for r in rows]
        data = _csv(rows)
        if draw(st.booleans()):
            data = data.replace(b"\n", b"\r\n")
        if draw(st.booleans()):
            data = b"\xef\xbb\xbf" + data
        files[f"{table}.csv"] = data
    files["study.toml"] = TOML.replace(b"\n", b"\r\n") if draw(st.booleans()) else TOML
    return "harmless", files
