"""``teachermodel demo``: the whole pipeline on the bundled study, as a subprocess (the
command a user types), with the ``--quick`` settings."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

#: everything the demo makes, relative to --fits (posterior files) and --out
FITS = ["catch_study_population.nc", "catch_study_calibrated.nc"]
OUT = [
    "extract.csv",
    "diagnostics_population.csv",
    "ppc_coverage_population.csv",
    "summary_population.csv",
    "diagnostics_calibrated.csv",
    "ppc_coverage_calibrated.csv",
    "summary_calibrated.csv",
    "compare/elpd.csv",
    "compare/shift.csv",
    "compare/spearman.csv",
    "compare/self_knowledge.csv",
    *(
        f"figures/{kind}_{prior}.png"
        for prior in ("population", "calibrated")
        for kind in ("trace", "rank", "ppc")
    ),
    "figures/forest.png",
    "figures/figure5.png",
    "figures/calibration.png",
    "training/curves.parquet",
    "training/summary.csv",
    "figures/learning_curves.png",
]


def test_demo_help(cli):
    code, out, _ = cli("demo", "--help")
    assert code == 0
    for option in ("--out", "--fits", "--quick"):
        assert option in out


def test_settings_are_stated():
    from teachermodel import demo

    assert demo.FULL.describe().startswith("NUTS 4 chains × 1000 warm-up × 1000 draws, auto")
    assert demo.QUICK.draws < demo.FULL.draws and demo.QUICK.episodes < demo.FULL.episodes


@pytest.mark.slow
def test_quick_demo_makes_every_listed_artifact(tmp_path):
    env = dict(os.environ, JAX_PLATFORMS="cpu", MPLBACKEND="Agg")
    # conftest.py's compilation cache folder and XLA flags (the lowest optimisation level):
    # the demo's compiled programs are kept between test sessions
    run = subprocess.run(
        [sys.executable, "-m", "teachermodel", "demo", "--quick", "--out", "out", "--fits", "fits"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-4000:]
    printed = [Path(line) for line in run.stdout.splitlines() if line.strip()]
    expected = [Path("fits") / f for f in FITS] + [Path("out") / f for f in OUT]
    assert sorted(map(str, printed)) == sorted(map(str, expected))
    for path in expected:
        assert (tmp_path / path).is_file() and (tmp_path / path).stat().st_size > 0, path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fits", "out"]  # nothing elsewhere
    assert "made (NUTS 2 chains" in run.stderr

    from teachermodel.model import posterior

    modes = {posterior.load(tmp_path / "fits" / f).attrs["prior_mode"] for f in FITS}
    assert modes == {"population", "calibrated"}
    import pandas as pd

    curves = pd.read_parquet(tmp_path / "out" / "training" / "curves.parquet")
    assert set(curves["condition"]) == {"perfect", "none", "fitted P01", "new person (population)"}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    import fitted

    return fitted.fit(tmp_path_factory)


def test_training_conditions_from_a_fit(tiny):
    from teachermodel import demo, feedback

    conditions = demo.training_conditions(tiny.tree)
    names = [c.name for c in conditions]
    first = str(tiny.tree["posterior"]["participant"].values[0])
    assert names == ["perfect", "none", f"fitted {first}", "new person (population)"]
    perfect, none, person, new = (c.teacher for c in conditions)
    assert none is None and perfect.attributes == feedback.PERFECT_TEACHER
    assert person.participant == first and new.participant is None  # one draw per run
    assert person.draw(3).name.startswith(f"{first}@") and new.draw(3).name.startswith("new@")
    assert person.draw(3) == demo.training_conditions(tiny.tree, first)[2].teacher_for(3)
    assert demo.training_conditions(tiny.tree, n_actions=6)[2].teacher.draw(0).n_actions == 6
