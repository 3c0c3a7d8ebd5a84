"""A griffe extension for the API reference (mkdocs.yml): it shows the names a lazy face loads
on first use.

A subpackage whose ``__init__`` would otherwise import heavy modules (``teachermodel.model``,
``teachermodel.app``) maps each exported name to its module in a literal dict ``_HOME``
(``{"fit_study": "fit"}``) and imports it in a module ``__getattr__`` (PEP 562). griffe reads
the source without running it, so it cannot see such names; this extension adds each as an
alias of ``<package>.<module>.<name>``, documented like an eager re-export.
"""

from __future__ import annotations

import ast

import griffe


class LazyFaces(griffe.Extension):
    """Add the names of a face's ``_HOME`` dict as aliases to their modules' objects."""

    def on_module_members(self, *, mod: griffe.Module, **kwargs) -> None:
        """Read ``_HOME`` (a literal ``{name: submodule}``) and alias each name."""
        home = mod.members.get("_HOME")
        if home is None or not mod.is_init_module or home.value is None:
            return
        for name, module in ast.literal_eval(str(home.value)).items():
            if name not in mod.members:
                mod.set_member(name, griffe.Alias(name, f"{mod.path}.{module}.{name}", parent=mod))
