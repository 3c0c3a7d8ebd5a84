"""The process-wide JAX settings, made in one explicit call: `configure`.

Importing a teachermodel module changes nothing global.  JAX's settings belong to the
process, so the program that owns it decides them — the CLI and the demo call `configure`
first thing, a notebook or script should too:

- ``x64``: 64-bit floats.  The likelihoods and the tests against their NumPy references
  assume it (a delay density far in its tail underflows in 32 bits).
- ``cpu_devices``: how many CPU devices XLA exposes.  NumPyro runs chains in parallel only
  on separate devices (``fit`` asks for ``max(4, cores)``), and the training engine deals its
  runs out to one device per core.  It takes effect only before JAX's first computation; a
  count already set in ``XLA_FLAGS`` is respected.
- ``compilation_cache``: JAX's persistent compilation cache, so the next process skips most
  compilation (a tiny fit: ≈ 12 s with the cache, ≈ 75 s without).  The folder is
  ``$JAX_COMPILATION_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/teachermodel/jax``
  (``~/.cache/teachermodel/jax``); delete it to start cold.

`ensure_configured` is what library entry points (`teachermodel.model.fit.fit_study`, the
teacher samplers, the simulator) call: it applies the defaults when nobody called
`configure`, so library code never silently runs in 32 bits.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

__all__ = [
    "Settings",
    "configure",
    "default_cache_path",
    "ensure_configured",
    "use_compilation_cache",
    "use_cpu_devices",
]

_DEVICE_FLAG = "xla_force_host_platform_device_count"
_settings: Settings | None = None


class Settings(NamedTuple):
    """What `configure` set: 64-bit floats, the CPU device count JAX uses, the cache folder."""

    x64: bool
    cpu_devices: int
    compilation_cache: Path | None


def configure(
    *,
    x64: bool = True,
    cpu_devices: int | None = None,
    compilation_cache: bool | str | Path = False,
) -> Settings:
    """Set JAX up for teachermodel: call it first, before any computation.

    Parameters
    ----------
    x64
        Enable 64-bit floats (default; the model's numerics assume them).
    cpu_devices
        Ask XLA for this many CPU devices (`use_cpu_devices`); ``None`` leaves the count.
    compilation_cache
        ``True`` for the default folder (`default_cache_path`), a path for another, ``False``
        to leave the cache off.

    Returns
    -------
    Settings
        What is in effect afterwards.
    """
    import jax

    global _settings
    jax.config.update("jax_enable_x64", bool(x64))
    if cpu_devices is not None:
        use_cpu_devices(cpu_devices)
    cache = None
    if compilation_cache is not False:
        cache = use_compilation_cache(None if compilation_cache is True else compilation_cache)
    _settings = Settings(bool(x64), len(jax.devices("cpu")), cache)
    return _settings


def ensure_configured() -> None:
    """Apply `configure`'s defaults unless it was called in this process."""
    if _settings is None:
        configure()


def use_cpu_devices(n: int) -> bool:
    """Ask XLA for ``n`` CPU devices; returns whether the request was made.

    Effective only before JAX initialises its backends; a count already set in
    ``XLA_FLAGS`` is respected.
    """
    import jax
    from jax._src.xla_bridge import backends_are_initialized

    if backends_are_initialized() or _DEVICE_FLAG in os.environ.get("XLA_FLAGS", ""):
        return False
    jax.config.update("jax_num_cpu_devices", int(n))
    return True


def default_cache_path() -> Path:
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
        The cache folder (created); default `default_cache_path`.

    Returns
    -------
    Path or None
        The folder, or ``None`` when JAX refused (it has compiled already in this process
        with another setting) or the folder cannot be made.  Every program is cached,
        however short its compilation.
    """
    import jax

    path = default_cache_path() if path is None else Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except (OSError, RuntimeError, ValueError):
        return None
    return path
