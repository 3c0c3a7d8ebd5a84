"""The engine's bit-exact replay of the reference loop at XLA's default optimisation level.

The suite compiles at the lowest level (``conftest.py``: it halves compile time), where
LLVM fuses less; users run the default, where XLA:CPU would fuse ``a * b + c`` into one
rounding if the engine let it.  So the exactness test runs once more, in a process of its
own with XLA's defaults.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent


@pytest.mark.slow
def test_replay_is_exact_at_the_default_optimisation_level():
    flags = [
        f
        for f in os.environ.get("XLA_FLAGS", "").split()
        if not f.startswith("--xla_backend_optimization_level")
    ]
    env = dict(os.environ, TEACHERMODEL_TEST_XLA_DEFAULTS="1", XLA_FLAGS=" ".join(flags))
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:xdist",
            "-p",
            "no:cacheprovider",
            "-k",
            "replay_reproduces",
            str(HERE / "test_engine.py"),
        ],
        cwd=HERE.parent.parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "12 passed" in run.stdout, run.stdout[-2000:]
