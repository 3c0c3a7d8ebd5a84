"""The package's shape: dependencies run one way, no module reaches into another's private
names, the README's module map names every subpackage, public names have docstrings, and
importing changes no global JAX setting."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "teachermodel"
#: lowest first: a module may import its own layer and the layers below it
LAYERS = ("base", "envs", "feedback", "study", "model", "analysis", "training", "plots", "top")
BASE = {"attributes", "errors", "outputs", "runtime", "zoo"}
TOP = {"app", "cli", "demo", "__main__"}


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _layer(module: str) -> str:
    head = module.split(".")[1] if "." in module else ""
    if head in TOP:
        return "top"
    if head in BASE or head == "" or head.startswith("__") or head == "configure":
        return "base"
    return head


def _imports(path: Path):
    """(line, imported module or ``module.name``) of every teachermodel import, lazy ones too."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("teachermodel"):
            for alias in node.names:
                yield node.lineno, node.module, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("teachermodel"):
                    yield node.lineno, alias.name, None


def test_every_layer_is_known():
    assert {_layer(m) for m in _modules()} <= set(LAYERS)


def test_dependencies_run_one_way():
    """study → feedback → model → analysis → training → plots → cli, never back."""
    wrong = []
    for module, path in _modules().items():
        for line, target, name in _imports(path):
            full = f"{target}.{name}" if target == "teachermodel" and name else target
            if LAYERS.index(_layer(full)) > LAYERS.index(_layer(module)):
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {full}")
    assert wrong == []


def test_no_module_imports_private_names():
    wrong = []
    for path in _modules().values():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        bound = set()
        for line, target, name in _imports(path):
            if name and name.startswith("_") and not name.startswith("__"):
                wrong.append(f"{path.relative_to(ROOT)}:{line} from {target} import {name}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("teachermodel"):
                bound |= {a.asname or a.name for a in node.names}
            elif isinstance(node, ast.Import):
                bound |= {(a.asname or a.name).split(".")[0] for a in node.names
                          if a.name.startswith("teachermodel")}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.value.id}.{node.attr}")
    assert wrong == []


def test_readme_module_map_names_every_subpackage_and_points_at_the_reference():
    """The module map is a short paragraph: every subpackage and top-level module, in the
    order of `LAYERS`, each name real; the details live in the generated reference."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = re.search(r"^## Module map\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert section, "README.md has no '## Module map' section"
    assert "make docs" in section.group(1)
    assert len(section.group(1).strip().splitlines()) <= 20
    listed = re.findall(r"`(teachermodel(?:\.\w+)+)`", section.group(1))
    faces = {m for m in _modules() if m.count(".") == 1 and not m.endswith("__main__")}
    assert sorted(faces - set(listed)) == [], "modules missing from the README's module map"
    assert sorted(set(listed) - set(_modules()) - {"teachermodel.configure"}) == []
    order = [LAYERS.index(_layer(name)) for name in listed]
    assert order == sorted(order), "the module map lists the layers out of order"


def test_public_functions_and_classes_have_docstrings():
    missing = []
    for path in _modules().values():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        if path.name != "__main__.py" and not ast.get_docstring(tree):
            missing.append(f"{path.relative_to(ROOT)} (module)")
        for node in tree.body:
            if not isinstance(node, ast.FunctionDef | ast.ClassDef) or node.name.startswith("_"):
                continue
            if not ast.get_docstring(node):
                missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
            if isinstance(node, ast.ClassDef):
                missing += [f"{path.relative_to(ROOT)}:{sub.lineno} {node.name}.{sub.name}"
                            for sub in node.body if isinstance(sub, ast.FunctionDef)
                            and not sub.name.startswith("_") and not ast.get_docstring(sub)]
    assert missing == []


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_ENABLE_X64")}
    return env | {"JAX_PLATFORMS": "cpu"}


@pytest.mark.slow
def test_importing_every_module_changes_no_jax_setting():
    code = """
import importlib, pkgutil, teachermodel, jax
from jax._src.xla_bridge import backends_are_initialized
names = [m.name for m in pkgutil.walk_packages(teachermodel.__path__, 'teachermodel.')
         if not m.name.endswith('__main__')]
for name in names:
    importlib.import_module(name)
print(len(names), jax.config.jax_enable_x64, backends_are_initialized())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env=_clean_env())
    count, x64, started = out.stdout.split()
    assert int(count) == len(_modules()) - 2  # all but the package itself and __main__
    assert (x64, started) == ("False", "False")


def test_configure_sets_what_it_says():
    code = """
import teachermodel, jax
settings = teachermodel.configure(cpu_devices=3)
print(settings.x64, settings.cpu_devices, jax.numpy.zeros(1).dtype)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env=_clean_env())
    assert out.stdout.split() == ["True", "3", "float64"]


def test_library_entry_points_apply_the_defaults_when_nobody_configured():
    code = """
import jax
from teachermodel import feedback
from teachermodel.training.teacher import SimulatedTeacher
before = jax.config.jax_enable_x64
SimulatedTeacher(attributes=feedback.PERFECT_ORACLE, n_actions=5)
print(before, jax.config.jax_enable_x64)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env=_clean_env())
    assert out.stdout.split() == ["False", "True"]
