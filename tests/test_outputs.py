"""Atomic outputs: a file or folder appears whole or not at all, and a failed write leaves
the old one and no temporary behind."""

from __future__ import annotations

import os

import pandas as pd
import pytest

from teachermodel.outputs import atomic_directory, atomic_file, write_table


def test_a_file_is_replaced_only_when_the_block_succeeds(tmp_path):
    path = tmp_path / "table.csv"
    path.write_text("old")
    with atomic_file(path) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".table.csv.")
        assert tmp.suffix == ".tmp"  # a leftover never matches *.csv
        assert tmp.exists() and path.read_text() == "old"  # not visible before the end
        tmp.write_text("new")
    assert path.read_text() == "new" and sorted(tmp_path.iterdir()) == [path]

    with pytest.raises(RuntimeError), atomic_file(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert path.read_text() == "new" and sorted(tmp_path.iterdir()) == [path]


def test_a_new_file_has_the_permissions_the_umask_allows(tmp_path):
    old = os.umask(0o027)
    try:
        with atomic_file(tmp_path / "f.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o640


def test_a_folder_is_replaced_whole_or_left_as_it_was(tmp_path):
    out = tmp_path / "deep" / "study"
    with atomic_directory(out) as stage:  # a missing parent is created
        assert stage.is_dir() and not any(stage.iterdir()) and not out.exists()
        (stage / "a.csv").write_text("1")
    assert [p.name for p in out.iterdir()] == ["a.csv"]

    with pytest.raises(RuntimeError), atomic_directory(out) as stage:
        (stage / "b.csv").write_text("2")
        raise RuntimeError("killed")
    assert [p.name for p in out.iterdir()] == ["a.csv"]
    assert [p.name for p in out.parent.iterdir()] == ["study"]  # no stage, no old copy

    with atomic_directory(out) as stage:  # a non-empty folder is replaced as a whole
        (stage / "b.csv").write_text("2")
    assert [p.name for p in out.iterdir()] == ["b.csv"]
    assert [p.name for p in out.parent.iterdir()] == ["study"]


def test_write_table_is_atomic_and_by_suffix(tmp_path):
    frame = pd.DataFrame({"participant": ["01"], "frequency": [0.5]})
    assert write_table(frame, tmp_path / "a.csv") == tmp_path / "a.csv"
    write_table(frame, tmp_path / "a.parquet")
    assert pd.read_parquet(tmp_path / "a.parquet").equals(frame)
    assert (tmp_path / "a.csv").read_text() == "participant,frequency\n01,0.5\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.parquet"]
