"""The README's Python example runs as printed, on the tests' tiny study and settings."""

from __future__ import annotations

import re
from pathlib import Path

import fitted
import numpy as np
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
#: what the test changes in the example (each must occur exactly once): the tiny study and
#: fit settings the other tests share (their compiled programs are cached), fewer episodes
SMALLER = {
    "simulate.bundled_study_path()": "STUDY",
    "make_config(warmup=500, draws=500)": "make_config(**SETTINGS)",
    "episodes=200": "episodes=3",
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def test_readme_python_example_runs(tiny, capsys):
    text = README.read_text(encoding="utf-8")
    code = re.search(r"^## In Python\n+```python\n(.*?)^```", text, re.S | re.M).group(1)
    assert len(code.strip().splitlines()) <= 16  # a short example
    for old, new in SMALLER.items():
        assert code.count(old) == 1, old
        code = code.replace(old, new)
    scope = {"STUDY": tiny.study.path, "SETTINGS": fitted.SETTINGS}
    exec(compile(code, str(README), "exec"), scope)
    assert list(scope["tree"].posterior.participant.values) == list(
        tiny.tree.posterior.participant.values
    )
    assert scope["teacher"].name.startswith("new@")
    assert scope["run"].returns.shape == (3,) and np.isfinite(scope["run"].returns).all()
    printed = capsys.readouterr().out
    assert "frequency" in printed and printed.strip().splitlines()[-1]
