"""Robustness at scale, Ray's overhead, and the JAX compilation cache (issue 18).

1. ``teachermodel robustness FIT --teachers N --episodes E`` on Taxi (default 10,000 ×
   2000, the goal: ≤ 10 min on 2 cores), in a fresh process with the compilation cache
   warm: wall time and agent-steps/s (the sum of the ``agent_steps`` column over the wall
   time, references included).
2. The same run with ``--ray local`` (a throw-away local cluster, one worker per core): wall
   time and the overhead ratio Ray / local.  The tables of both are checked to be identical.
3. ``teachermodel sweep --figure3`` cold (an empty cache folder) and warm (the same folder
   again), and a small robustness run cold and warm (goal for the warm sweep: < 10 s).

``FIT`` is ``--fit`` (default ``fits/catch_study_population.nc``, which ``make demo`` writes);
publishes its own section of ``benchmarks/RESULTS.md`` (`report.write_section`).
Run: ``.venv/bin/python benchmarks/robustness.py [--fit FILE] [--teachers N] [--episodes E]
[--no-write]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

HERE = Path(__file__).parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import report  # noqa: E402

CLI = [sys.executable, "-m", "teachermodel"]


def timed(args: list[str], cache: Path | None) -> float:
    """Wall seconds of one CLI call in a fresh process (``cache``: its cache folder)."""
    env = dict(os.environ)
    if cache is not None:
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
    start = time.perf_counter()
    done = subprocess.run(CLI + args, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return seconds


def robustness_args(fit: str, teachers: int, episodes: int, out: Path, *extra) -> list[str]:
    return [
        "robustness",
        fit,
        "--teachers",
        str(teachers),
        "--episodes",
        str(episodes),
        "--out",
        str(out),
        *extra,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit", default=str(ROOT / "fits" / "catch_study_population.nc"))
    parser.add_argument("--teachers", type=int, default=10_000)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--no-write", action="store_true")
    a = parser.parse_args()
    if not Path(a.fit).is_file():
        raise SystemExit(f"error: {a.fit}: no posterior file (run `make demo` or --fit FILE)")
    load_start = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="robustness-bench-"))
    cache = tmp / "jax"
    lines = []

    # 3. the cache: cold, then warm
    fig_cold = timed(["sweep", "--figure3", "--out", str(tmp / "f3cold")], cache)
    fig_warm = timed(["sweep", "--figure3", "--out", str(tmp / "f3warm")], cache)
    small = (200, 200)
    small_cold = timed(robustness_args(a.fit, *small, tmp / "rcold"), tmp / "jax-small")
    small_warm = timed(robustness_args(a.fit, *small, tmp / "rwarm"), tmp / "jax-small")

    # 1. local, 2. Ray (both warm)
    local = timed(robustness_args(a.fit, a.teachers, a.episodes, tmp / "local"), cache)
    ray = timed(
        robustness_args(a.fit, a.teachers, a.episodes, tmp / "ray", "--ray", "local"), cache
    )
    tables = {}
    for name in ("local", "ray"):
        tables[name] = (
            pd.read_parquet(tmp / name / "teachers.parquet"),
            pd.read_parquet(tmp / name / "references.parquet"),
        )
    pd.testing.assert_frame_equal(tables["local"][0], tables["ray"][0])
    pd.testing.assert_frame_equal(tables["local"][1], tables["ray"][1])
    teachers, refs = tables["local"]
    steps = int(teachers["agent_steps"].sum() + refs["agent_steps"].sum())
    failed = teachers["failed"].mean()
    from teachermodel.model import posterior

    tree = posterior.load(a.fit)
    post = tree["posterior"]
    goal = ""
    if a.teachers != 10_000:
        per_teacher = local / a.teachers
        goal = (
            f" Not run at 10,000 teachers: at this run's rate 10,000 × {a.episodes} would "
            f"take about {per_teacher * 10_000:,.0f} s locally (extrapolated)."
        )
    lines += [
        f"Posterior `{Path(a.fit).name}` ({tree.attrs['prior_mode']} prior, "
        f"{post.sizes['chain']} chains × {post.sizes['draw']} draws, "
        f"{post.sizes['participant']} participants); "
        f"Taxi ({teachers['rule'].iloc[0]}), {a.teachers:,} new people × {a.episodes} "
        f"episodes + references: {steps:,} agent-steps; {failed:.1%} of the teachers fail.",
        "",
        "| run | wall s | agent-steps/s |",
        "|---|---|---|",
        f"| local (JAX, 2 devices) | {local:.1f} | {steps / local:,.0f} |",
        f"| `--ray local` (2 workers) | {ray:.1f} | {steps / ray:,.0f} |",
        "",
        f"Ray / local wall time: **{ray / local:.2f}** (the tables are identical). "
        f"Goal for the local run at 10,000 × 2000: ≤ 600 s.{goal} Wall times are whole "
        "CLI calls (imports, drawing the teachers, the report and figures included).",
        "",
        "Compilation cache (fresh processes; cold: an empty cache folder):",
        "",
        "| command | cold s | warm s |",
        "|---|---|---|",
        f"| `sweep --figure3` (27 conditions × 5 seeds × 2000) | {fig_cold:.1f} | {fig_warm:.1f} |",
        f"| `robustness --teachers {small[0]} --episodes {small[1]}` | {small_cold:.1f} | "
        f"{small_warm:.1f} |",
    ]
    verdict = "met" if fig_warm < 10 else "missed: the runs themselves, not compiling, take it"
    lines += ["", f"Goal for the warm `sweep --figure3`: < 10 s ({verdict})."]
    loads = (load_start, os.getloadavg()[0])
    if max(loads) > (os.cpu_count() or 1):
        lines += [
            "",
            f"Measured while other work ran on this machine (load average "
            f"{loads[0]:.1f} at the start, {loads[1]:.1f} at the end, on "
            f"{os.cpu_count()} cores): the times are upper bounds.",
        ]
    body = "\n".join(lines)
    print(body)
    if not a.no_write:
        report.write_section("Robustness at scale, Ray, the compilation cache", body)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
