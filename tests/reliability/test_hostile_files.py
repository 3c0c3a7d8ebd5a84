"""Corrupt posterior files, foreign run files and bad options: every command that reads them
exits 2 with one ``error:`` line naming the file, and writes nothing."""

from __future__ import annotations

import shutil
from pathlib import Path

import fitted
import numpy as np
import pandas as pd
import pytest
from test_hostile_input import run_cli, snapshot

from teachermodel import envs
from teachermodel.model import posterior

CATCH = envs.CATCH_SPHERO_ID


def _rewrite(good: Path, path: Path, change) -> None:
    tree = posterior.load(good)
    change(tree)
    tree.to_netcdf(path, engine="h5netcdf")


def _drop_group(name):
    def change(tree):
        del tree[name]

    return change


def _set_attr(**attrs):
    def change(tree):
        tree.attrs.update(attrs)

    return change


def _foreign_netcdf(good: Path, path: Path) -> None:
    import xarray as xr

    xr.Dataset({"t": ("x", np.arange(3.0))}, attrs={"source": "another tool"}).to_netcdf(
        path, engine="h5netcdf"
    )


def _plain_hdf5(good: Path, path: Path) -> None:
    import h5py

    with h5py.File(path, "w") as f:
        f["data"] = np.arange(4)


CORRUPT = {
    "zero-byte": lambda good, p: p.write_bytes(b""),
    "truncated": lambda good, p: p.write_bytes(good.read_bytes()[: good.stat().st_size // 2]),
    "tail cut": lambda good, p: p.write_bytes(good.read_bytes()[:-64]),
    "header only": lambda good, p: p.write_bytes(good.read_bytes()[:512]),
    "text": lambda good, p: p.write_text("participant,frequency\np01,0.5\n"),
    "random bytes": lambda good, p: p.write_bytes(np.random.default_rng(0).bytes(4096)),
    "another tool": _foreign_netcdf,
    "plain HDF5": _plain_hdf5,
    "directory": lambda good, p: p.mkdir(),
    "missing": lambda good, p: None,
    "model version 99": lambda good, p: _rewrite(good, p, _set_attr(model_version=99)),
    "model version text": lambda good, p: _rewrite(good, p, _set_attr(model_version="v1")),
    "another model": lambda good, p: _rewrite(good, p, _set_attr(model_name="teacher_v9")),
    "no posterior group": lambda good, p: _rewrite(good, p, _drop_group("posterior")),
    "no prior group": lambda good, p: _rewrite(good, p, _drop_group("prior")),
}


def _commands(bad: Path, good: Path, out: Path) -> dict:
    return {
        "summary": ["summary", bad, "--out", out / "summary.csv"],
        "diagnose": ["diagnose", bad],
        "compare": ["compare", good, bad, "--out-dir", out],
        "train": [
            "train",
            "--env",
            CATCH,
            "--teacher",
            bad,
            "--episodes",
            1,
            "--seeds",
            1,
            "--out",
            out / "train",
        ],
        "train participant": [
            "train",
            "--env",
            CATCH,
            "--teacher",
            f"{bad}:P1",
            "--episodes",
            1,
            "--seeds",
            1,
            "--out",
            out / "train",
        ],
        "sweep": [
            "sweep",
            "--env",
            CATCH,
            "--attribute",
            "delay",
            "--values",
            "1",
            "--teacher",
            bad,
            "--episodes",
            1,
            "--seeds",
            1,
            "--out",
            out / "sweep",
        ],
    }


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return fitted.fit(tmp_path_factory).path


def assert_refused(args, root: Path, name: str) -> str:
    before = snapshot(root)
    code, stdout, stderr = run_cli(args)
    assert code == 2, (args, stderr)
    assert stderr.startswith("error: ") and stderr.count("\n") == 1, stderr
    assert "Traceback" not in stderr and name in stderr, stderr
    assert snapshot(root) == before
    return stderr


#: every command reads posterior files through `posterior.load`: all of them get these
#: kinds, `summary` gets every kind
EVERY_COMMAND = ("zero-byte", "truncated", "model version 99")
XFAIL: dict[str, str] = {}  # kinds known to fail, with the reason (none now)


@pytest.mark.parametrize(
    "kind",
    [
        pytest.param(k, marks=pytest.mark.xfail(strict=True, reason=XFAIL[k])) if k in XFAIL else k
        for k in sorted(CORRUPT)
    ],
)
def test_corrupt_posterior_files_are_refused(kind, good, tmp_path):
    bad = tmp_path / "bad.nc"
    CORRUPT[kind](good, bad)
    (tmp_path / "out").mkdir()
    commands = _commands(bad, good, tmp_path / "out")
    for command in commands if kind in EVERY_COMMAND else ["summary"]:
        message = assert_refused(commands[command], tmp_path, "bad.nc")
        assert len(message) < 400, message


def _chunk(out: Path) -> Path:
    return sorted((out / "runs").glob("*.parquet"))[0]


SWEEP = [
    "sweep",
    "--env",
    CATCH,
    "--attribute",
    "delay",
    "--values",
    "1",
    "--episodes",
    2,
    "--seeds",
    2,
]

FOREIGN_RUNS = {
    "truncated": lambda p, other: p.write_bytes(p.read_bytes()[:100]),
    "zero-byte": lambda p, other: p.write_bytes(b""),
    "another seed": lambda p, other: shutil.copy(other, p),
    "fewer episodes": lambda p, other: pd.read_parquet(p).iloc[:1].to_parquet(p),
    "another table": lambda p, other: pd.DataFrame({"x": [1]}).to_parquet(p),
    "curves of the run": lambda p, other: shutil.copy(p.parent.parent / "curves.parquet", p),
    "directory": lambda p, other: (p.unlink(), p.mkdir()),
}


@pytest.mark.slow
def test_resume_refuses_runs_from_another_run(tmp_path):
    out = tmp_path / "sweep"
    code, _, err = run_cli([*SWEEP, "--out", out])
    assert code == 0, err
    chunks = sorted((out / "runs").glob("*.parquet"))
    saved = {p: p.read_bytes() for p in chunks}
    for kind, corrupt in FOREIGN_RUNS.items():
        target, other = chunks[0], chunks[1]
        if target.is_dir():
            target.rmdir()
        for p, data in saved.items():
            p.write_bytes(data)
        corrupt(target, other)
        message = assert_refused([*SWEEP, "--out", out, "--resume"], tmp_path, target.name)
        assert "delete it" in message, kind


BAD_OPTIONS = [
    ["simulate-study", "{out}/study", "--seed", "-1"],
    ["simulate-study", "{out}/study", "--seed", "0", "--participants", "0"],
    ["simulate-study", "{out}/study", "--seed", "0", "--population", "{out}/nope.toml"],
    ["simulate-study", "{out}/study", "--seed", "0", "--population", "{bad_toml}"],
    ["simulate-study", "{out}/study", "--seed", "0", "--population", "{unknown_key}"],
    ["simulate-study", "{file}", "--seed", "0"],
    ["simulate-study", "{full}", "--seed", "0"],
    ["train", "--env", "CartPole-v1", "--episodes", 1, "--seeds", 1, "--out", "{out}/t"],
    ["train", "--env", "NoSuchEnv-v0", "--out", "{out}/t"],
    ["train", "--env", CATCH, "--rule", "mixing", "--episodes", 1, "--out", "{out}/t"],
    ["train", "--env", CATCH, "--set", "delay=-1", "--episodes", 1, "--out", "{out}/t"],
    ["train", "--env", CATCH, "--set", "colour=1", "--episodes", 1, "--out", "{out}/t"],
    ["train", "--env", CATCH, "--teacher", "nobody", "--episodes", 1, "--out", "{out}/t"],
    ["train", "--env", CATCH, "--episodes", 0, "--out", "{out}/t"],
    ["train", "--env", CATCH, "--episodes", 1, "--seeds", 1, "--out", "{file}"],
    [
        "sweep",
        "--env",
        "CartPole-v1",
        "--figure3",
        "--episodes",
        1,
        "--seeds",
        1,
        "--out",
        "{out}/s",
    ],
    [
        "sweep",
        "--env",
        CATCH,
        "--attribute",
        "colour",
        "--values",
        "1",
        "--episodes",
        1,
        "--out",
        "{out}/s",
    ],
    ["sweep", "--env", CATCH, "--attribute", "delay", "--values", "1,x", "--out", "{out}/s"],
    ["sweep", "--env", CATCH, "--attribute", "frequency", "--values", "2", "--out", "{out}/s"],
    ["sweep", "--env", CATCH, "--figure3", "--episodes", 1, "--seeds", 1, "--out", "{file}"],
    ["fit", "{study}", "--out", "{out}/f.nc", "--chains", "0"],
    ["fit", "{study}", "--out", "{out}/f.nc", "--prior", "mine"],
    ["fit", "{study}", "--out", "{out}/nope/f.nc"],
    ["fit", "{out}/no-study", "--out", "{out}/f.nc"],
    ["fit", "{study}", "--out", "{out}/f.nc", "--model", "{bad_toml}"],
    ["extract", "{study}", "--out", "{out}/nope/x.csv"],
    ["summary", "{out}/none.nc"],
]


@pytest.mark.parametrize("args", BAD_OPTIONS, ids=[" ".join(map(str, a[:3])) for a in BAD_OPTIONS])
def test_bad_options_exit_2_with_one_line_and_write_nothing(args, tmp_path):
    from teachermodel.study.simulate import bundled_study_path

    out = tmp_path / "out"
    (out / "full").mkdir(parents=True)
    (out / "full" / "mine.txt").write_text("keep")
    (out / "file").write_text("a file")
    (out / "bad.toml").write_text("[[[")
    (out / "unknown.toml").write_text('colour = "red"\n')
    names = dict(
        out=out,
        file=out / "file",
        full=out / "full",
        bad_toml=out / "bad.toml",
        unknown_key=out / "unknown.toml",
        study=bundled_study_path().parent / "tiny_study",
    )
    filled = [str(a).format(**names) for a in args]
    assert_refused(filled, tmp_path, "")


@pytest.mark.slow
def test_a_200_mb_file_is_refused_in_one_short_line(tmp_path):
    import hostile

    study = hostile.Case("big", hostile._study("actions", b""), "actions.csv").write(
        tmp_path / "study"
    )
    header = b",".join(x.encode() for x in hostile.ROWS["actions"][0])
    with open(study / "actions.csv", "wb") as f:  # a 200 MB word in column 'state'
        f.write(header + b"\np01,1,0,")
        for _ in range(200):
            f.write(b"x" * 2**20)
        f.write(b",2,0.5,1.2,0.5,False\n")
    message = assert_refused(["extract", study], tmp_path, "actions.csv")
    assert "'state'" in message and len(message) < 300, message


@pytest.mark.parametrize("name", ["actions.csv", "presses.csv", "self_reports.csv", "study.toml"])
def test_unreadable_files_are_refused(name, tmp_path, monkeypatch):
    import builtins
    import io

    import hostile

    study = hostile.Case(
        "copy", hostile._study("actions", hostile._csv(hostile.ROWS["actions"])), name
    ).write(tmp_path / "study")
    real_open = builtins.open

    def deny(file, *args, **kwargs):  # as chmod 000 would for anyone but root
        if Path(str(file)).name == name:
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    before = snapshot(tmp_path)
    with monkeypatch.context() as patch:
        patch.setattr(builtins, "open", deny)
        patch.setattr(io, "open", deny)
        code, stdout, stderr = run_cli(["extract", study])
    assert code == 2 and stdout == "" and stderr.count("\n") == 1, stderr
    assert stderr.startswith("error: ") and name in stderr and "ermission denied" in stderr
    assert snapshot(tmp_path) == before
