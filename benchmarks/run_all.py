"""Run every benchmark script in this folder (``make bench``).

Each script measures one performance goal side by side with its baseline in the same run
and replaces its own section of ``benchmarks/RESULTS.md`` (`report.write_section`: the
latest numbers with the date, machine, versions and command).  ``run_all.py NAME …`` runs
only the named scripts.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main(names: list[str]) -> None:
    """Run the named benchmark scripts, or all of them; one that exits with an error does
    not stop the others."""
    scripts = sorted(
        p for p in HERE.glob("*.py") if p.name not in (Path(__file__).name, "report.py")
    )
    if names:
        scripts = [p for p in scripts if p.stem in names]
    failed = []
    for script in scripts:
        print(f"== {script.name}", flush=True)
        sys.argv = [str(script)]  # each script parses its own (default) arguments
        try:
            runpy.run_path(str(script), run_name="__main__")
        except SystemExit as stop:
            if stop.code not in (None, 0):
                print(stop.code, file=sys.stderr)
                failed.append(script.name)
    if failed:
        raise SystemExit(f"failed: {', '.join(failed)}")


if __name__ == "__main__":
    main(sys.argv[1:])
