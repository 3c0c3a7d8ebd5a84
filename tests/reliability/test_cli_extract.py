"""``teachermodel extract``: the table, the CSV, and one kind of bad input per test."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

GOOD = Path(__file__).parents[1] / "data" / "good_study"


@pytest.fixture
def good(tmp_path):
    """A writable copy of the good study."""
    return Path(shutil.copytree(GOOD, tmp_path / "study"))


def set_cell(path: Path, row: int, column: str, value: str) -> None:
    """Set one cell of a small unquoted CSV; ``row`` is the 1-based data row."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def drop_column(path: Path, column: str) -> None:
    lines = [line.split(",") for line in path.read_text().splitlines()]
    k = lines[0].index(column)
    path.write_text("\n".join(",".join(c[:k] + c[k + 1 :]) for c in lines) + "\n")


def test_prints_a_table(cli, good):
    code, out, err = cli("extract", good)
    assert code == 0
    for name in ["participant", "frequency", "delay", "strictness", "bias", "accuracy"]:
        assert name in out
    assert "007" in out and "0.875" in out and "0.570" in out
    assert (
        err == "warning: participant '12': no action got net feedback -1; strictness is "
        "undefined (NaN)\n"
    )


def test_out_writes_the_csv_and_prints_its_path(cli, good, tmp_path):
    target = tmp_path / "attributes.csv"
    code, out, _ = cli("extract", good, "--out", target)
    assert code == 0
    assert out.strip() == str(target)
    table = pd.read_csv(target, dtype={"participant": str})
    assert list(table.columns) == [
        "participant",
        "frequency",
        "delay",
        "strictness",
        "bias",
        "accuracy",
    ]
    assert table["participant"].tolist() == ["007", "12"]
    assert table["strictness"].tolist()[0] == 0.875
    assert sorted(p.name for p in tmp_path.iterdir()) == ["attributes.csv", "study"]


def test_out_into_a_missing_directory_is_bad_input(cli, good, tmp_path):
    code, _, err = cli("extract", good, "--out", tmp_path / "nope" / "a.csv")
    assert code == 2 and err.startswith("error:") and "does not exist" in err


# Each case: (edit of the good study, file named, then the other parts the message names).
BAD = {
    "missing column": (
        lambda d: drop_column(d / "actions.csv", "duration"),
        "actions.csv",
        ["column 'duration'", "missing"],
    ),
    "missing rank": (
        lambda d: drop_column(d / "actions.csv", "rank"),
        "actions.csv",
        ["column 'rank'", "teachermodel.envs.annotate"],
    ),
    "wrong type": (
        lambda d: set_cell(d / "presses.csv", 2, "t", "soon"),
        "presses.csv",
        ["column 't'", "row 2", "expected a number", "'soon'"],
    ),
    "non-integer step": (
        lambda d: set_cell(d / "actions.csv", 4, "step", "0.5"),
        "actions.csv",
        ["column 'step'", "row 4", "integer"],
    ),
    "NaN": (
        lambda d: set_cell(d / "actions.csv", 3, "rank", ""),
        "actions.csv",
        ["column 'rank'", "row 3", "NaN"],
    ),
    "NaN id": (
        lambda d: set_cell(d / "presses.csv", 5, "participant", ""),
        "presses.csv",
        ["column 'participant'", "row 5", "NaN"],
    ),
    "press value 2": (
        lambda d: set_cell(d / "presses.csv", 4, "value", "2"),
        "presses.csv",
        ["column 'value'", "row 4", "-1 or +1"],
    ),
    "rank 1.5": (
        lambda d: set_cell(d / "actions.csv", 2, "rank", "1.5"),
        "actions.csv",
        ["column 'rank'", "row 2", "[0, 1]", "1.5"],
    ),
    "duration 0": (
        lambda d: set_cell(d / "actions.csv", 6, "duration", "0"),
        "actions.csv",
        ["column 'duration'", "row 6", "> 0"],
    ),
    "self-report out of range": (
        lambda d: set_cell(d / "self_reports.csv", 1, "bias", "1.2"),
        "self_reports.csv",
        ["column 'bias'", "row 1", "[0, 1]"],
    ),
    "optimal not boolean": (
        lambda d: set_cell(d / "actions.csv", 5, "optimal", "yes"),
        "actions.csv",
        ["column 'optimal'", "row 5", "True or False"],
    ),
    "duplicate keys": (
        lambda d: set_cell(d / "actions.csv", 5, "step", "0"),
        "actions.csv",
        ["column 'step'", "rows 4, 5", "duplicate"],
    ),
    "t_start not increasing": (
        lambda d: set_cell(d / "actions.csv", 3, "t_start", "2.5"),
        "actions.csv",
        ["column 't_start'", "row 3", "increase"],
    ),
    "press outside sessions": (
        lambda d: set_cell(d / "presses.csv", 6, "session", "9"),
        "presses.csv",
        ["column 'session'", "row 6", "('12', '9')"],
    ),
    "unknown participant's self-report": (
        lambda d: set_cell(d / "self_reports.csv", 2, "participant", "13"),
        "self_reports.csv",
        ["column 'participant'", "row 2", "'13'"],
    ),
    "duplicate self-report": (
        lambda d: set_cell(d / "self_reports.csv", 2, "participant", "007"),
        "self_reports.csv",
        ["column 'participant'", "rows 1, 2"],
    ),
    "action beyond n_actions": (
        lambda d: set_cell(d / "actions.csv", 3, "action", "5"),
        "actions.csv",
        ["column 'action'", "row 3", "n_actions = 5"],
    ),
    "unknown study.toml key": (
        lambda d: (d / "study.toml").write_text("env_id = 'x'\nn_action = 5\n"),
        "study.toml",
        ["key 'n_action'", "line 2", "unknown key"],
    ),
    "wrong study.toml type": (
        lambda d: (d / "study.toml").write_text("n_actions = '5'\n"),
        "study.toml",
        ["key 'n_actions'", "line 1"],
    ),
    "missing file": (lambda d: (d / "presses.csv").unlink(), "presses.csv", ["missing"]),
    "csv and parquet": (
        lambda d: pd.read_csv(d / "presses.csv").to_parquet(d / "presses.parquet"),
        "study",
        ["presses.csv", "presses.parquet"],
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(cli, good, tmp_path, case):
    edit, file, parts = BAD[case]
    edit(good)
    target = tmp_path / "out.csv"
    code, out, err = cli("extract", good, "--out", target)
    assert code == 2
    assert out == ""
    assert err.startswith("error: ") and err.endswith("\n") and err.count("\n") == 1, err
    for part in [file, *parts]:
        assert part in err, (part, err)
    assert not target.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]
