"""The notebooks run, top to bottom, on the shared tiny fit (`tests/fitted.py`).

Each notebook is executed with nbclient in a fresh kernel (kernel name ``python3``: the
ipykernel of the interpreter running the tests, i.e. the venv's) after a cell that
overrides its ``parameters`` cell, so it reads the tiny fit and writes under a temporary
folder.  A failing cell fails the test with the cell's traceback.  The notebooks are
committed without outputs; that is checked too.
"""

from __future__ import annotations

import os
from pathlib import Path

import fitted
import pytest

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
NAMES = (
    "01_fit_diagnostics",
    "02_posterior_predictive",
    "03_self_report_vs_behaviour",
    "04_training_with_fitted_teachers",
    "05_robustness",
)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def _parameters(name: str, tiny, out: Path) -> dict:
    fit = str(tiny.path)
    common = {"OUT": str(out)}
    return {
        "01_fit_diagnostics": {"FIT": fit},
        "02_posterior_predictive": {"FIT": fit},
        "03_self_report_vs_behaviour": {
            "FIT_POPULATION": fit,
            "FIT_CALIBRATED": fit,
            "STUDY": str(tiny.study.path),
        },
        "04_training_with_fitted_teachers": {"FIT": fit, "EPISODES": 12, "SEEDS": 1},
        "05_robustness": {"FIT": fit, "TEACHERS": 8, "EPISODES": 12, "FIGURE3_SEEDS": 1},
    }[name] | common


def _read(name: str):
    import nbformat

    return nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)


def test_every_notebook_is_listed():
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_committed_without_outputs_and_with_a_parameters_cell(name):
    nb = _read(name)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), name
    tagged = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1
    assert nb.metadata.kernelspec.name == "python3"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs_on_a_tiny_fit(name, tiny, tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = _read(name)
    index = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    overrides = _parameters(name, tiny, tmp_path / "out")
    source = "\n".join(f"{key} = {value!r}" for key, value in overrides.items())
    nb.cells.insert(
        index + 1, nbformat.v4.new_code_cell(source, metadata={"tags": ["injected-parameters"]})
    )
    # the kernel inherits the environment: CPU JAX, Agg backend (see conftest.py)
    monkeypatch.setenv("JAX_PLATFORMS", os.environ.get("JAX_PLATFORMS", "cpu"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    client = NotebookClient(
        nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(NOTEBOOKS)}}
    )
    try:
        client.execute()
    except CellExecutionError as err:
        pytest.fail(f"{name}.ipynb failed:\n{err}")
    pngs = sorted((tmp_path / "out").rglob("*.png"))
    assert pngs and all(p.stat().st_size > 0 for p in pngs)
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors
