"""Run every benchmark script in this folder (``make bench``).

Each script measures one performance goal side by side with its baseline in the same run
and writes its section of ``benchmarks/RESULTS.md`` (replaced on every run by the scripts
that use `report.write_section`; the older scripts still append one).
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main(names: list[str]) -> None:
    """Run the named benchmark scripts, or all of them."""
    scripts = sorted(p for p in HERE.glob("*.py") if p.name != Path(__file__).name)
    if names:
        scripts = [p for p in scripts if p.stem in names]
    for script in scripts:
        print(f"== {script.name}", flush=True)
        runpy.run_path(str(script), run_name="__main__")


if __name__ == "__main__":
    main(sys.argv[1:])
