"""Hostile studies (tests/hostile.py): each is refused with one line naming the file, the
column and the row, and nothing is written — through `logs.load` for most cases, the CLI
in-process for a sample, and a real subprocess for a handful."""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import hostile
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teachermodel.errors import StudyError
from teachermodel.study import logs

#: generated cases through the library API (the README's reliability section quotes it)
N_LIBRARY = 1000
#: generated cases through the CLI in-process, per command
N_CLI = 40

SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def snapshot(root: Path) -> dict:
    """Every path under ``root`` with a digest of its bytes (None for a directory)."""
    return {
        str(p.relative_to(root)): None if p.is_dir() else _digest(p)
        for p in sorted(root.rglob("*"))
    }


def _digest(path: Path):
    stat = path.stat()
    if stat.st_size > 2**20:  # a big file: its size and modification time
        return stat.st_size, stat.st_mtime_ns
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_line(message: str, case: hostile.Case) -> None:
    """One line that names the case's file, column and row."""
    assert "\n" not in message.rstrip("\n"), message
    assert "Traceback" not in message
    assert len(message) < 600, message
    assert case.file in message, (case, message)
    if case.column is not None:
        assert f"'{case.column}" in message, (case, message)
    if case.row is not None:
        assert (
            f"row {case.row}" in message
            or f" {case.row}," in message
            or f", {case.row}" in message
            or f"rows {case.row}" in message
        ), (case, message)


def test_generated_studies_are_refused_by_the_library():
    seen = []

    @settings(max_examples=N_LIBRARY, **SETTINGS)
    @given(hostile.broken())
    def check(case):
        with tempfile.TemporaryDirectory() as tmp:
            study = case.write(Path(tmp) / "study")
            before = snapshot(Path(tmp))
            with pytest.raises(StudyError) as info:
                logs.load(study)
            check_line(str(info.value), case)
            assert snapshot(Path(tmp)) == before
        seen.append(case.kind)

    check()
    assert len(seen) >= N_LIBRARY
    kinds = {k.split(" ")[0] for k in seen}
    assert {"cell", "drop", "rename", "extra", "time", "empty", "toml"} <= kinds


def test_harmless_variants_load_as_the_same_study():
    original = logs.load(hostile.BASE)

    @settings(max_examples=30, **SETTINGS)
    @given(hostile.harmless())
    def check(variant):
        _, files = variant
        with tempfile.TemporaryDirectory() as tmp:
            study = logs.load(hostile.Case("harmless", files, "").write(Path(tmp) / "s"))
        for table in hostile.TABLES:
            got, want = getattr(study, table), getattr(original, table)
            assert got[list(want.columns)].equals(want), table
        assert study.config == original.config

    check()


def run_cli(args) -> tuple[int, str, str]:
    from teachermodel.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


COMMANDS = {
    "extract": lambda study, out: ["extract", study, "--out", out / "attributes.csv"],
    "fit": lambda study, out: [
        "fit",
        study,
        "--out",
        out / "fit.nc",
        "--chains",
        "1",
        "--warmup",
        "5",
        "--draws",
        "5",
    ],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_generated_studies_are_refused_by_the_cli(command):
    seen = []

    @settings(max_examples=N_CLI, **SETTINGS)
    @given(hostile.broken(), st.sampled_from(["out", "out/nested"]))
    def check(case, where):
        with tempfile.TemporaryDirectory() as tmp:
            study = case.write(Path(tmp) / "study")
            out = Path(tmp) / where
            out.mkdir(parents=True)
            before = snapshot(Path(tmp))
            code, stdout, stderr = run_cli(COMMANDS[command](study, out))
            assert code == 2, (case, stderr)
            assert stderr.startswith("error: ") and stderr.count("\n") == 1, stderr
            check_line(stderr, case)
            assert stdout == ""
            assert snapshot(Path(tmp)) == before
        seen.append(case)

    check()
    assert len(seen) >= N_CLI


SUBPROCESS = [
    (
        "extract",
        hostile.Case(
            "delimiter",
            hostile._study("presses", hostile._csv(hostile.ROWS["presses"]).replace(b",", b";")),
            "presses.csv",
        ),
    ),
    (
        "fit",
        hostile.Case(
            "toml",
            hostile._study("actions", hostile._csv(hostile.ROWS["actions"]), toml=b"\xff\xfe"),
            "study.toml",
        ),
    ),
]


@pytest.mark.slow
@pytest.mark.parametrize(("command", "case"), SUBPROCESS, ids=[c for c, _ in SUBPROCESS])
def test_a_real_process_prints_one_line_and_exits_2(command, case, tmp_path):
    study = case.write(tmp_path / "study")
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    args = COMMANDS[command](study, tmp_path / "out")
    done = subprocess.run(
        [sys.executable, "-m", "teachermodel", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ | {"COLUMNS": "80"},
    )
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1, done.stderr
    check_line(done.stderr, case)
    assert snapshot(tmp_path) == before
