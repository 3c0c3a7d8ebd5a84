"""The API reference (`make docs`, mkdocs.yml) builds in strict mode, offline, and documents
every name each subpackage's face exports; a docstring griffe cannot read fails the build."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "mkdocs.yml"
SUBPACKAGES = ("study", "feedback", "model", "analysis", "plots", "training", "envs", "app", "cli")


def _build(config: Path, site: Path, cwd: Path) -> subprocess.CompletedProcess:
    # not -q: mkdocs counts the warnings strict mode fails on only at its normal log level
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(config),
            "--site-dir",
            str(site),
        ],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def _exports(subpackage: str) -> list[str]:
    """The literal ``__all__`` of ``teachermodel.<subpackage>`` (read, not imported)."""
    tree = ast.parse((ROOT / "teachermodel" / subpackage / "__init__.py").read_text("utf-8"))
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return list(ast.literal_eval(node.value))
    return []


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    done = _build(CONFIG, out, ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_every_subpackage_has_a_page_in_the_nav():
    config = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    pages = {next(iter(item.values())) for item in config["nav"]}
    assert pages == {"index.md", *(f"{name}.md" for name in SUBPACKAGES)}
    for name in SUBPACKAGES:
        page = ROOT / config["docs_dir"] / f"{name}.md"
        assert f"::: teachermodel.{name}" in page.read_text(encoding="utf-8"), page


@pytest.mark.parametrize("subpackage", SUBPACKAGES)
def test_the_page_documents_every_exported_name(site, subpackage):
    html = (site / f"{subpackage}.html").read_text(encoding="utf-8")
    anchors = set(re.findall(r'id="(teachermodel\.[\w.]+)"', html))
    missing = [
        name for name in _exports(subpackage) if f"teachermodel.{subpackage}.{name}" not in anchors
    ]
    assert missing == []


def test_every_docstring_in_the_package_reads_as_numpydoc():
    """Not only the faces' names: every docstring griffe finds, parsed numpy-style as the
    reference would, without a warning."""
    import logging

    import griffe

    class Collect(logging.Handler):
        def __init__(self):
            super().__init__(logging.WARNING)
            self.messages = []

        def emit(self, record):
            self.messages.append(record.getMessage())

    collect, logger = Collect(), logging.getLogger("griffe")
    logger.addHandler(collect)
    unreadable = {}
    try:
        package = griffe.load("teachermodel", search_paths=[str(ROOT)], resolve_aliases=False)
        todo = [package]
        while todo:
            obj = todo.pop()
            if obj.is_alias:
                continue
            if obj.docstring:
                before = len(collect.messages)
                obj.docstring.parse("numpy")
                if len(collect.messages) > before:
                    unreadable[obj.path] = collect.messages[before:]
            todo.extend(obj.members.values())
    finally:
        logger.removeHandler(collect)
    assert unreadable == {}


def test_a_docstring_griffe_cannot_read_fails_the_build(tmp_path):
    """The same settings on a one-function package whose docstring names a parameter the
    function does not have: strict mode must refuse it (so the real build would too)."""
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text(
        '"""A package."""\n\n__all__ = ["f"]\n\n\ndef f(a):\n    """Do it.\n\n'
        '    Parameters\n    ----------\n    b : int\n        Not a parameter.\n    """\n'
    )
    (tmp_path / "pages").mkdir()
    (tmp_path / "pages" / "index.md").write_text("::: pkg\n")
    config = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    config |= {"docs_dir": "pages", "nav": ["index.md"]}
    python = config["plugins"][0]["mkdocstrings"]["handlers"]["python"]
    python["options"]["extensions"] = [str(ROOT / e) for e in python["options"]["extensions"]]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config))
    done = _build(tmp_path / "mkdocs.yml", tmp_path / "site", tmp_path)
    assert done.returncode != 0
    assert "Parameter 'b' does not appear in the function signature" in done.stderr
