"""Robustness batches as Ray tasks on a local two-CPU cluster: the same tables as a local run,
a lost worker's batch run again, and ``resume`` across local and Ray runs."""

from __future__ import annotations

import os
import warnings

import fitted
import pandas as pd
import pytest

from teachermodel import envs
from teachermodel.training import batches, robustness

ray = pytest.importorskip("ray")

PLAN = robustness.Plan(
    envs.CATCH_SPHERO_ID,
    teachers=6,
    episodes=12,
    rules=("shaping",),
    seed=5,
    batch=3,
    baselines=2,
    curves=2,
)


@pytest.fixture(scope="module")
def cluster():
    with warnings.catch_warnings():
        # JAX warns that Ray's raylet is started by fork from a multithreaded process; the
        # raylet execs at once, nothing of JAX runs in it
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def local(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return out, robustness.train_population(tiny.tree, PLAN, out, progress=False)


def _same(a, b) -> None:
    for name in ("teachers", "baselines", "curves"):
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name))


def test_ray_gives_the_local_tables_and_retries_a_lost_worker(cluster, tiny, local, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()

    def dies_once(task, batch):  # a local function: Ray ships it by value
        mark = marks / f"{batch.condition}{batch.rule}{batch.start}"
        if batch.condition == "teacher" and batch.start == 3 and not mark.exists():
            mark.touch()
            os._exit(1)  # the worker process is lost mid-batch
        (marks / f"trained-{mark.name}-{os.getpid()}").touch()
        return batches.train_batch(task, batch)

    out = tmp_path / "ray"
    paths = robustness.train_population(
        tiny.tree, PLAN, out, ray="local", progress=False, batch_fn=dies_once
    )
    _same(local[1], paths)
    assert (marks / "teachershaping3").exists()  # the first try died; the retry finished
    assert len(list(marks.glob("trained-teachershaping3-*"))) == 1


def test_resume_across_local_and_ray(cluster, tiny, local, tmp_path):
    import shutil

    out = tmp_path / "mixed"
    shutil.copytree(local[0], out)
    for path in (out / "runs").glob("shaping__batch00000*"):
        path.unlink()
    marks = tmp_path / "marks"
    marks.mkdir()

    def counting(task, batch):
        (marks / f"{batch.condition}-{batch.start}").touch()
        return batches.train_batch(task, batch)

    paths = robustness.train_population(
        tiny.tree, PLAN, out, ray="local", resume=True, progress=False, batch_fn=counting
    )
    assert sorted(p.name for p in marks.iterdir()) == ["teacher-0"]
    _same(local[1], paths)
