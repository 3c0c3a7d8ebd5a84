"""Shared fixtures: CPU-only JAX, seeded generators, and a CLI runner."""

from __future__ import annotations

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MPLBACKEND", "Agg")
# Many tests compile the same NUTS and engine programs in different processes (xdist workers,
# CLI calls); JAX's persistent cache lets later ones reuse the first compilation.
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR",
    os.path.join(os.path.dirname(os.path.dirname(__file__)), ".pytest_cache", "jax"),
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
# Most of the suite's time is XLA compiling (each test fits or trains a little).  LLVM's
# lowest optimisation level halves that (a cold `make test`: 16 min against 21 on the same
# host) and changes only which floating-point rounding the programs use; what the tests
# check is unaffected.  Subprocesses inherit it.  The engine's bit-exact replay is also run
# at XLA's default level (tests/training/test_engine_default_level.py), which sets
# TEACHERMODEL_TEST_XLA_DEFAULTS=1 to keep this out.
if os.environ.get("TEACHERMODEL_TEST_XLA_DEFAULTS") != "1":
    os.environ["XLA_FLAGS"] = " ".join(
        [os.environ.get("XLA_FLAGS", ""), "--xla_backend_optimization_level=0"]
    ).strip()

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import teachermodel  # noqa: E402

# what the CLI's fit asks for: 64-bit floats and four CPU devices (chains in parallel)
teachermodel.configure(cpu_devices=4)

#: the test files that take longest in a cold run (``make test``'s ``--durations``), longest
#: first.  ``--dist loadfile`` runs each file on one xdist worker and hands the files out in
#: collection order, so these start first and the short files fill in around them: a long
#: file handed out last would otherwise keep one worker busy while the other sits idle.
#: (Test files are found by name: tests/ mirrors the package, one folder per subpackage.)
LONGEST_FIRST = (
    "test_killed.py",
    "test_fit.py",
    "test_demo.py",
    "test_model.py",
    "test_app_browser.py",
    "test_notebooks.py",
    "test_hostile_input.py",
    "test_unusual_studies.py",
    "test_feedback.py",
    "test_sweep.py",
    "test_hostile_files.py",
    "test_engine_default_level.py",
    "test_robustness_ray.py",
    "test_app_kill.py",
    "test_engine.py",
    "test_robustness.py",
)


def pytest_configure(config):
    # keep the collection order below: xdist's default reorders files by their test count
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    """Run the files of `LONGEST_FIRST` first, in that order (the others alphabetically, as
    collected; the tests of a file keep their order)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture
def rng():
    """A seeded NumPy generator."""
    return np.random.default_rng(12345)


@pytest.fixture
def cli(capsys):
    """Run the CLI in-process; returns (exit status, stdout, stderr)."""
    from teachermodel.cli import main

    def invoke(*args):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return invoke
