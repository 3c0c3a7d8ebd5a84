"""Killed processes and reproducibility: ``fit``, ``sweep`` and ``simulate-study`` killed
with SIGKILL at random moments leave nothing partial at their output paths; ``sweep
--resume`` then trains only the missing runs and its curves equal an uninterrupted run's;
the same data and seed give the same posterior file, byte for byte once ``created_at`` and
``sampling_time`` (clock readings) are blanked — on the same host device count: 1 and 2
devices (chains run one after the other or in parallel) give different draws.

Each test starts real processes (JAX compiles in each; the persistent compilation cache of
conftest.py shortens the later ones), so the kills are few and the settings tiny.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import teachermodel
from teachermodel import envs
from teachermodel.model import posterior

TINY = Path(teachermodel.__file__).parent / "data" / "tiny_study"
CATCH = envs.CATCH_SPHERO_ID
#: kills tried and files found corrupted, per command (the README quotes the totals)
KILLS = {"fit": 2, "sweep": 2, "simulate-study": 2}
RNG = np.random.default_rng(17)


def start(args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "teachermodel", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(args, timeout: float = 1200) -> tuple[str, float]:
    """Run to the end; return stderr and the seconds it took."""
    t = time.perf_counter()
    proc = start(args)
    _, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err
    return err, time.perf_counter() - t


def kill_after(args, seconds: float, until=None) -> None:
    """Start ``args``, wait for ``until()`` (when given) and ``seconds`` more, SIGKILL it."""
    proc = start(args)
    if until is not None:
        deadline = time.monotonic() + 900
        while not until() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    time.sleep(seconds)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)


def visible(root: Path) -> list[str]:
    """Files under ``root`` but the hidden temporary ones of atomic writes."""
    return sorted(
        str(p.relative_to(root))
        for p in root.rglob("*")
        if not any(part.startswith(".") for part in p.relative_to(root).parts)
    )


def blanked(path: Path, out: Path, drop=("created_at", "sampling_time")) -> bytes:
    """The posterior file's bytes once rewritten by `posterior.save` with the attributes
    ``drop`` blanked in every group (ArviZ stamps each group with its own ``created_at``;
    the posterior group holds the fit's ``sampling_time``)."""
    tree = posterior.load(path)
    for node in tree.subtree:
        node.attrs = {k: ("" if k in drop else v) for k, v in node.attrs.items()}
    return posterior.save(tree, out).read_bytes()


#: the one fit of this file: the byte-for-byte test fits twice and the kill test kills it twice
#: (at moments up to the second, warm fit's time), all with these arguments, so that only the
#: first process compiles (the later ones read the persistent compilation cache of conftest.py)
FIT = ["fit", TINY, "--chains", 2, "--warmup", 20, "--draws", 20, "--seed", 3]


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """``fits(name)``: the posterior file of ``teachermodel fit`` with `FIT`, made once per
    name, and the seconds its process took."""
    root, made = tmp_path_factory.mktemp("fits"), {}

    def get(name: str) -> tuple[Path, float]:
        if name not in made:
            _, seconds = finish([*FIT, "--out", root / f"{name}.nc"])
            made[name] = root / f"{name}.nc", seconds
        return made[name]

    return get


@pytest.mark.slow
def test_same_data_and_seed_give_the_same_bytes_but_the_clock(fits, tmp_path):
    (one, _), (again, _) = fits("one"), fits("again")
    assert posterior.load(one).attrs["created_at"] != "" and one.read_bytes() != b""
    assert blanked(one, tmp_path / "a.nc") == blanked(again, tmp_path / "b.nc")


@pytest.mark.slow
def test_fit_killed_at_random_moments_leaves_no_file(fits, tmp_path):
    fits("one")  # the first process compiles; the second's time is that of the kills' runs
    _, seconds = fits("again")
    for k in range(KILLS["fit"]):
        out = tmp_path / f"killed{k}"
        out.mkdir()
        kill_after([*FIT, "--out", out / "fit.nc"], RNG.uniform(0.5, seconds))
        assert visible(out) in ([], ["fit.nc"])  # nothing, or the finished file
        if (out / "fit.nc").exists():
            posterior.load(out / "fit.nc")
        print(f"fit killed: {visible(out) or 'no file'}")


SWEEP = [
    "sweep",
    "--env",
    CATCH,
    "--attribute",
    "delay",
    "--values",
    "0.6,1.8",
    "--seeds",
    4,
    "--episodes",
    60,
]


def _runs(out: Path) -> dict[str, tuple[int, int]]:
    return (
        {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "runs").glob("*.parquet")}
        if (out / "runs").is_dir()
        else {}
    )


@pytest.mark.slow
def test_sweep_killed_then_resumed_equals_an_uninterrupted_sweep(tmp_path):
    whole = tmp_path / "whole"
    _, seconds = finish([*SWEEP, "--out", whole])
    expected = pd.read_parquet(whole / "curves.parquet")
    total = len(_runs(whole))
    for k in range(KILLS["sweep"]):
        out = tmp_path / f"killed{k}"
        # the first kill lands as soon as a run is stored, the others at random moments
        kill_after(
            [*SWEEP, "--out", out],
            0.0 if k == 0 else RNG.uniform(1.0, seconds),
            until=(lambda out=out: bool(_runs(out))) if k == 0 else None,
        )
        if (out / "curves.parquet").exists():  # finished before the kill: complete
            pd.testing.assert_frame_equal(pd.read_parquet(out / "curves.parquet"), expected)
        done = _runs(out)
        print(f"sweep killed with {len(done)} of {total} runs stored")
        for name in done:  # every stored run is complete and readable
            assert len(pd.read_parquet(out / "runs" / name)) == 60
        err, _ = finish([*SWEEP, "--out", out, "--resume"])
        assert f"{total - len(done)} runs" in err  # trained only the missing runs
        assert {n: v for n, v in _runs(out).items() if n in done} == done  # untouched
        pd.testing.assert_frame_equal(pd.read_parquet(out / "curves.parquet"), expected)


@pytest.mark.slow
def test_simulate_study_killed_leaves_nothing_or_the_whole_study(tmp_path):
    args = ["simulate-study", "--participants", 2, "--seed", 5]
    _, seconds = finish([*args, tmp_path / "whole"])
    whole = {p.name: p.read_bytes() for p in (tmp_path / "whole").iterdir()}
    for k in range(KILLS["simulate-study"]):
        out = tmp_path / f"killed{k}"
        kill_after([*args, out], RNG.uniform(0.3, seconds))
        if out.exists():
            assert {p.name: p.read_bytes() for p in out.iterdir()} == whole
        finish([*args, out] if not out.exists() else [*args, out, "--overwrite"])
        assert {p.name: p.read_bytes() for p in out.iterdir()} == whole
