"""Packaging: pyproject's explicit package list covers the package, the model zoo is found."""

from __future__ import annotations

import tomllib
from pathlib import Path

from teachermodel import zoo

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "teachermodel").rglob("__init__.py")
    }
    assert set(setuptools["packages"]) == found | {"teachermodel.models"}
    assert setuptools["package-dir"] == {"teachermodel.models": "models"}


def test_the_zoo_is_the_checkouts_models_folder():
    assert zoo.path() == ROOT / "models"
    assert zoo.path("fit", "teacher_v2.toml").is_file()
    assert sorted(p.name for p in zoo.path("teachers").glob("*.toml"))
