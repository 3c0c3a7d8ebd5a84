"""JAX's persistent compilation cache: compiled programs kept on disk between processes.

Most of a short command's time is XLA compiling (a tiny demo fit: ≈ 12 s with the cache,
≈ 75 s without; a Figure-3 sweep compiles its two engine kernels once).  `use_compilation_cache`
turns the cache on for the process; the CLI's ``fit``, ``sweep``, ``train``, ``robustness``
and ``demo`` call it unless given ``--no-cache``.  The folder is ``$JAX_COMPILATION_CACHE_DIR``
when set, else ``$XDG_CACHE_HOME/teachermodel/jax`` (``~/.cache/teachermodel/jax``); delete it
to start cold.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_path", "use_compilation_cache"]


def default_path() -> Path:
    """``$JAX_COMPILATION_CACHE_DIR``, else ``$XDG_CACHE_HOME/teachermodel/jax`` (default
    ``~/.cache/teachermodel/jax``)."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "teachermodel" / "jax"


def use_compilation_cache(path=None) -> Path | None:
    """Keep JAX's compiled programs on disk so the next run skips most compilation.

    Parameters
    ----------
    path
        The cache folder (created); default `default_path`.

    Returns
    -------
    Path or None
        The folder, or ``None`` when JAX refused (it has compiled already in this process
        with another setting) or the folder cannot be made.  Every program is cached,
        however short its compilation.
    """
    import jax

    path = default_path() if path is None else Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except (OSError, RuntimeError, ValueError):
        return None
    return path
