"""Refresh ``constraints.txt``: the exact versions `make test`, `make demo` and CI install.

Run it as ``make lock``.  pip resolves ``-e '.[dev]'`` afresh, ignoring whatever is
installed and the old constraints (``pip install --dry-run --ignore-installed --report``:
nothing is installed, so it takes seconds, not minutes), and this script writes every
resolved distribution but teachermodel itself as ``name==version``, sorted, under a header
with the date, the Python and the platform.  The old file is replaced only once the new one
is complete.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "constraints.txt"


def resolve() -> dict[str, str]:
    """``{name: version}`` of everything ``pip install -e '.[dev]'`` would install now."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "--quiet", "--dry-run",
             "--ignore-installed", "--report", str(report), "-e", ".[dev]"],
            cwd=ROOT, check=True, env=os.environ | {"PIP_CONSTRAINT": ""},
        )
        items = json.loads(report.read_text())["install"]
    pins = {item["metadata"]["name"]: item["metadata"]["version"] for item in items}
    pins.pop("teachermodel", None)
    return pins


def main() -> int:
    pins = resolve()
    today = datetime.datetime.now(datetime.UTC).date().isoformat()
    lines = [
        "# Tested versions: `make test`, `make demo` and CI install with",
        "#   pip install -c constraints.txt -e '.[dev]'",
        f"# Resolved {today} for Python {platform.python_version()} on "
        f"{sys.platform}-{platform.machine()} by `make lock` (.ci/lock.py); do not edit.",
        *(f"{name}=={pins[name]}" for name in sorted(pins, key=str.lower)),
    ]
    tmp = TARGET.with_name(f".{TARGET.name}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, TARGET)
    print(f"{TARGET.name}: {len(pins)} pinned distributions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
