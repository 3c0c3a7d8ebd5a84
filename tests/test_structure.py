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
BASE = {"attributes", "errors", "faces", "outputs", "runtime", "terminal", "zoo"}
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
                bound |= {
                    (a.asname or a.name).split(".")[0]
                    for a in node.names
                    if a.name.startswith("teachermodel")
                }
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in bound
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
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
                missing += [
                    f"{path.relative_to(ROOT)}:{sub.lineno} {node.name}.{sub.name}"
                    for sub in node.body
                    if isinstance(sub, ast.FunctionDef)
                    and not sub.name.startswith("_")
                    and not ast.get_docstring(sub)
                ]
    assert missing == []


SUBPACKAGES = sorted(
    m for m, p in _modules().items() if p.name == "__init__.py" and m.count(".") == 1
)

#: issue 31: import cycles known when the cycle check was added, each being removed by its
#: owner (model/ by the lead, training/ by its owner); any other cycle fails the test, and so
#: does an entry here that is no longer a cycle (delete it then)
ISSUE_31_KNOWN_CYCLES: set[frozenset[str]] = set()


def _lazy_homes(path: Path) -> dict[str, str]:
    """A lazy face's ``_HOME`` (``{name: submodule}``, see teachermodel.model), or ``{}``."""
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if (
            isinstance(node, ast.Assign)
            and len(node.targets) == 1
            and isinstance(node.targets[0], ast.Name)
            and node.targets[0].id == "_HOME"
        ):
            return ast.literal_eval(node.value)
    return {}


def _import_graph() -> dict[str, set[str]]:
    """module → the teachermodel modules it imports, at module granularity, lazy imports
    (inside functions) included: ``from P import name`` is an edge to ``P.name`` when that is
    a module, to the module a lazy face loads ``name`` from (its ``_HOME``), else to ``P``; a
    lazy face has an edge to each module its ``_HOME`` names."""
    modules = _modules()
    homes = {m: _lazy_homes(p) for m, p in modules.items() if p.name == "__init__.py"}
    graph = {m: set() for m in modules}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        graph[module] |= {f"{module}.{home}" for home in homes.get(module, {}).values()}
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from .x import y
                    parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                    base = f"{parent}.{base}" if base else parent
                if base not in modules:
                    continue
                for alias in node.names:
                    if f"{base}.{alias.name}" in modules:
                        graph[module].add(f"{base}.{alias.name}")
                    elif alias.name in homes.get(base, {}):
                        graph[module].add(f"{base}.{homes[base][alias.name]}")
                    else:
                        graph[module].add(base)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    name = alias.name
                    while name and name not in modules:
                        name = name.rpartition(".")[0]
                    if name:
                        graph[module].add(name)
        graph[module].discard(module)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)


def test_no_import_cycles():
    cycles = {frozenset(c) for c in _cycles(_import_graph())}
    assert sorted(map(sorted, cycles - ISSUE_31_KNOWN_CYCLES)) == [], "import cycles"
    assert sorted(map(sorted, ISSUE_31_KNOWN_CYCLES - cycles)) == [], "fixed: drop from the list"


def test_the_cycle_check_sees_lazy_imports(tmp_path, monkeypatch):
    (tmp_path / "teachermodel" / "sub").mkdir(parents=True)
    files = {
        "__init__.py": '"""Root."""\n',
        "sub/__init__.py": '"""Face."""\n__all__ = ["f"]\n_HOME = {"f": "a"}\n',
        "sub/a.py": '"""A."""\nfrom teachermodel.sub.b import g\n\n\ndef f():\n    return g\n',
        "sub/b.py": '"""B."""\n\n\ndef g():\n    from teachermodel.sub import f\n',
    }
    for name, text in files.items():
        (tmp_path / "teachermodel" / name).write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", tmp_path / "teachermodel")
    assert _cycles(_import_graph()) == [["teachermodel.sub.a", "teachermodel.sub.b"]]


@pytest.mark.parametrize("subpackage", SUBPACKAGES)
def test_every_subpackage_face_has_an_all_whose_names_import(subpackage):
    """Each subpackage's ``__init__`` is its face: an ``__all__`` of what users call, each
    name importable from it; a lazy face (``_HOME``) loads exactly those names, and no name
    is also a submodule's (``from P import name`` would then depend on what was imported)."""
    import importlib

    face = importlib.import_module(subpackage)
    names = getattr(face, "__all__", None)
    assert names, f"{subpackage} has no __all__"
    assert len(set(names)) == len(names)
    assert [n for n in names if not hasattr(face, n)] == []
    homes = _lazy_homes(_modules()[subpackage])
    assert not homes or set(homes) == set(names)
    submodules = {m.rpartition(".")[2] for m in _modules() if m.startswith(f"{subpackage}.")}
    assert sorted(set(names) & submodules) == []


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
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env=_clean_env(),
    )
    count, x64, started = out.stdout.split()
    assert int(count) == len(_modules()) - 2  # all but the package itself and __main__
    assert (x64, started) == ("False", "False")


def test_configure_sets_what_it_says():
    code = """
import teachermodel, jax
settings = teachermodel.configure(cpu_devices=3)
print(settings.x64, settings.cpu_devices, jax.numpy.zeros(1).dtype)
"""
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env=_clean_env(),
    )
    assert out.stdout.split() == ["True", "3", "float64"]


def test_library_entry_points_apply_the_defaults_when_nobody_configured():
    code = """
import jax
from teachermodel import feedback
from teachermodel.training.teacher import SimulatedTeacher
before = jax.config.jax_enable_x64
SimulatedTeacher(attributes=feedback.PERFECT_TEACHER, n_actions=5)
print(before, jax.config.jax_enable_x64)
"""
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env=_clean_env(),
    )
    assert out.stdout.split() == ["False", "True"]


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]], ids=["check", "format"])
def test_the_code_passes_ruff(command):
    """`make lint`'s two checks: ruff's rules and ruff's formatting, on every Python file."""
    ruff = Path(sys.executable).with_name("ruff")
    done = subprocess.run(
        [str(ruff), *command, "teachermodel", "tests", "benchmarks", "docs"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_test_files_have_unique_names():
    """pytest imports test files by their basename (rootdir mode, no ``__init__``): two
    ``test_x.py`` in different folders fail to collect, so every name is used once."""
    names = [p.name for p in (ROOT / "tests").rglob("test_*.py")]
    assert sorted({n for n in names if names.count(n) > 1}) == []
