"""One shared way for a benchmark to publish its numbers in ``benchmarks/RESULTS.md``.

RESULTS.md shows each benchmark's *current* numbers once: `write_section` replaces the
section whose heading starts with ``## <name>`` (or appends it), with the date, the machine,
the package versions and the command that produced it.  The history of experiments lives in
``docs/notes/`` and in git, not here.
"""

from __future__ import annotations

import os
import platform
import re
import sys
import time
from datetime import UTC, datetime
from importlib.metadata import version
from pathlib import Path

RESULTS = Path(__file__).parent / "RESULTS.md"
_VERSIONS = ("teachermodel", "jax", "numpyro", "arviz-stats")


def host_speed() -> float:
    """Seconds a fixed pure-Python loop of 10⁷ additions takes now: how fast this (shared,
    virtual) host runs at the time of the measurement, to compare sections across days."""
    start = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - start


def machine() -> str:
    """A one-line description of this machine and the stack."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    stack = ", ".join(f"{name} {version(name)}" for name in _VERSIONS)
    return (
        f"{os.cpu_count()} CPU cores, {platform.machine()}, Python "
        f"{platform.python_version()}; {stack}; load average {load:.1f} at the end; "
        f"a 10⁷-step Python loop took {host_speed():.2f} s"
    )


def write_section(name: str, body: str, *, path: Path = RESULTS) -> str:
    """Replace (or append) the section ``## name`` of RESULTS.md with ``body``.

    The heading gets the UTC date and time; a line under it the machine and the command
    (``sys.argv``).  Returns the section's text.
    """
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    command = (
        "python "
        + "/".join(Path(sys.argv[0]).as_posix().split("/")[-2:])
        + "".join(f" {a}" for a in sys.argv[1:])
    )
    section = (
        f"## {name} ({stamp})\n\n_Machine: {machine()}. Command: `{command}`._\n\n{body.strip()}\n"
    )
    text = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n"
    pattern = re.compile(rf"^## {re.escape(name)}\b.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text, count=1)
    else:
        text = text.rstrip() + "\n\n" + section
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text.rstrip() + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return section
