"""Lazy package faces: a subpackage exports names that load their module on first use.

A face (a subpackage's ``__init__``) lists its names in ``__all__`` and where each lives in a
literal dict ``_HOME`` (``{name: submodule}``; the API reference and the structure tests
read it), then ends with ``__getattr__, __dir__ = lazy(__name__, _HOME)``.  Importing the
face then imports none of its submodules (no JAX, no NumPyro), so ``teachermodel --help``
and plain-Python helpers stay instant.
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["lazy"]


def lazy(package: str, home: dict[str, str]):
    """Module ``__getattr__`` and ``__dir__`` for the face of ``package``.

    Parameters
    ----------
    package
        The face's ``__name__``.
    home
        ``{name: submodule}``: the submodule of ``package`` each exported name lives in.

    Returns
    -------
    (callable, callable)
        ``__getattr__(name)``, which imports ``package.home[name]`` and returns its ``name``
        (any other name raises `AttributeError`), and ``__dir__()``, the sorted names.
    """

    def __getattr__(name: str):
        if name in home:
            return getattr(import_module(f"{package}.{home[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(home)

    return __getattr__, __dir__
