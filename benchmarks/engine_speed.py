"""Q-TAMER engine speed: the JAX engine against the reference loop over ``env.step``.

Same work for both: Taxi, four teachers (the perfect teacher, a delayed one, the ``typical``
preset, none) × seeds, the same episodes, the default Q-TAMER. Agent-steps per second of
each engine (the JAX one warm, its compile timed apart), their ratio (goal >= 200x); the
JAX engine again on a batch large enough to keep both cores busy; both again under the
teacher-aware rule (``aware``: the reference on the same work, JAX on the big batch); and
the wall time of the
whole Figure-3 sweep (``teachermodel sweep --figure3``: 27 conditions x 5 seeds x 2000
episodes, goal < 60 s on 2 cores), compile and writing the curves included.

With ``--baseline REV`` the engine of git revision ``REV`` (:func:`baseline_engine`) runs
the big batch too, alternating with the current one in this process:
their ratio per CPU-second is the before/after comparison, the least sensitive to load.

Timings are medians of ``--repeats`` runs (the machine may be shared). Prints a report and
replaces the section "Q-TAMER engine speed" of ``benchmarks/RESULTS.md``.
Run: ``.venv/bin/python benchmarks/engine_speed.py [--episodes N] [--baseline REV]
[--no-figure3] [--no-write]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import jax
import numpy as np

import teachermodel
from teachermodel import envs, feedback
from teachermodel.training import engine, reference
from teachermodel.training.qtamer import QTamerConfig
from teachermodel.training.teacher import SimulatedTeacher

CORES = teachermodel.configure(cpu_devices=os.cpu_count() or 1).cpu_devices  # before JAX starts

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
import report  # noqa: E402

DESIGN = HERE / "engine_design.md"  # the design table, shown under the numbers


def baseline_engine(rev: str):
    """The engine of git revision ``rev``, imported from a temporary folder as
    ``baseline_engine``; it uses today's other modules. Since 2026-12-17 the engine is the
    package ``training/engine/`` (all its modules are copied, their imports of each other
    renamed); before, it was ``engine.py`` and ``kernel.py``."""
    folder = Path(tempfile.mkdtemp(prefix="engine-baseline-"))

    def show(path: str):
        return subprocess.run(
            ["git", "show", f"{rev}:teachermodel/{path}"],
            capture_output=True,
            text=True,
            cwd=HERE.parent,
        )

    listed = subprocess.run(
        ["git", "ls-tree", "--name-only", f"{rev}:teachermodel/training/engine"],
        capture_output=True,
        text=True,
        cwd=HERE.parent,
    )
    if listed.returncode == 0:
        package = folder / "baseline_engine"
        package.mkdir()
        for name in listed.stdout.split():
            if name.endswith(".py"):
                text = show(f"training/engine/{name}").stdout
                (package / name).write_text(
                    text.replace("teachermodel.training.engine", "baseline_engine")
                )
    else:
        for name, path in {"engine": "engine.py", "kernel": "kernel.py"}.items():
            text = show(path).stdout
            for old, new in (
                (
                    "from teachermodel import feedback, kernel\n",
                    "from teachermodel import feedback\nimport baseline_kernel as kernel\n",
                ),
                (
                    "from teachermodel import feedback, philox\n",
                    "from teachermodel import feedback\n"
                    "from teachermodel.training.engine import philox\n",
                ),
                ("from teachermodel.qtamer ", "from teachermodel.training.qtamer "),
                ("from teachermodel.teacher ", "from teachermodel.training.teacher "),
            ):
                text = text.replace(old, new)
            (folder / f"baseline_{name}.py").write_text(text)
    sys.path.insert(0, str(folder))
    return importlib.import_module("baseline_engine")


def teachers(n_actions: int):
    perfect = SimulatedTeacher(
        attributes=feedback.PERFECT_TEACHER, n_actions=n_actions, name="perfect"
    )
    return [
        perfect,
        perfect.replace(delay=1.8, delay_shape=0.3),
        SimulatedTeacher.from_preset("typical", n_actions=n_actions),
        None,
    ]


def median_time(fn, repeats: int):
    """Median wall and CPU seconds (all of the process's threads) of ``repeats`` calls."""
    walls, cpus, result = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        result = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), result


def main(argv=None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--big-seeds", type=int, default=64)
    parser.add_argument("--baseline", help="git revision whose engine to compare with")
    parser.add_argument("--no-figure3", action="store_true")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]

    taxi = envs.taxi_id()
    task = engine.task(taxi)
    q = envs.q_star(taxi)
    who = [t for t in teachers(task.n_actions) for _ in range(args.seeds)]
    seeds = [s for _ in teachers(task.n_actions) for s in range(args.seeds)]

    def ref():
        return [
            reference.train(taxi, t, args.episodes, s, q=q) for t, s in zip(who, seeds, strict=True)
        ]

    ref_s, ref_cpu, ref_runs = median_time(ref, args.repeats)
    ref_steps = int(sum(r.steps.sum() for r in ref_runs))

    t0 = time.perf_counter()
    engine.train(task, who, seeds, args.episodes)
    first_s = time.perf_counter() - t0
    jax_s, jax_cpu, jax_runs = median_time(
        lambda: engine.train(task, who, seeds, args.episodes), args.repeats
    )
    jax_steps = int(jax_runs.steps.sum())

    big_who = [t for t in teachers(task.n_actions) for _ in range(args.big_seeds)]
    big_seeds = [s for _ in teachers(task.n_actions) for s in range(args.big_seeds)]
    engines = {"current": engine}
    if args.baseline:
        engines[f"`{args.baseline}`"] = baseline_engine(args.baseline)
    big = {name: [] for name in engines}
    for mod in engines.values():
        mod.train(task, big_who, big_seeds, args.episodes)  # compile this batch shape
    for _ in range(args.repeats):  # alternating, so that both see the same load
        for name, mod in engines.items():
            big[name].append(
                median_time(lambda mod=mod: mod.train(task, big_who, big_seeds, args.episodes), 1)
            )
    big_s = statistics.median(w for w, _, _ in big["current"])
    big_cpu = statistics.median(c for _, c, _ in big["current"])
    big_steps = int(big["current"][0][2].steps.sum())

    ref_rate, jax_rate, big_rate = ref_steps / ref_s, jax_steps / jax_s, big_steps / big_s

    # the teacher-aware rule on the same work and the same big batch
    aware = QTamerConfig(rule="aware")
    aware_ref_s, aware_ref_cpu, aware_ref_runs = median_time(
        lambda: [
            reference.train(taxi, t, args.episodes, s, aware, q=q)
            for t, s in zip(who, seeds, strict=True)
        ],
        args.repeats,
    )
    aware_ref_steps = int(sum(r.steps.sum() for r in aware_ref_runs))
    engine.train(task, big_who, big_seeds, args.episodes, aware)  # compile
    aware_s, aware_cpu, aware_runs = median_time(
        lambda: engine.train(task, big_who, big_seeds, args.episodes, aware), args.repeats
    )
    aware_steps = int(aware_runs.steps.sum())
    lines = [
        f"`benchmarks/engine_speed.py`: Python {platform.python_version()}, jax "
        f"{jax.__version__}, numpy {np.__version__}, gymnasium {gym.__version__}; "
        f"{CORES} CPU devices; medians of {args.repeats} runs.",
        "",
        f"Same work: {taxi}, teachers perfect / delayed (1.8 s, σ 0.3) / typical / none × "
        f"{args.seeds} seeds, {args.episodes} episodes each, default Q-TAMER.",
        "",
        "| engine | agent-steps | seconds | agent-steps/s | agent-steps per CPU-second |",
        "|---|---|---|---|---|",
        f"| reference loop over `env.step` + FeedbackWrapper | {ref_steps} | {ref_s:.2f} | "
        f"{ref_rate:,.0f} | {ref_steps / ref_cpu:,.0f} |",
        f"| JAX engine, warm | {jax_steps} | {jax_s:.3f} | {jax_rate:,.0f} | "
        f"{jax_steps / jax_cpu:,.0f} |",
        f"| JAX engine, first call (compiles 2 kernels) | {jax_steps} | {first_s:.2f} | "
        f"{jax_steps / first_s:,.0f} | |",
        f"| JAX engine, warm, {4 * args.big_seeds} runs | {big_steps} | {big_s:.2f} | "
        f"{big_rate:,.0f} | {big_steps / big_cpu:,.0f} |",
        f"| rule `aware`: reference loop, same work | {aware_ref_steps} | {aware_ref_s:.2f} | "
        f"{aware_ref_steps / aware_ref_s:,.0f} | {aware_ref_steps / aware_ref_cpu:,.0f} |",
        f"| rule `aware`: JAX engine, warm, {4 * args.big_seeds} runs | {aware_steps} | "
        f"{aware_s:.2f} | {aware_steps / aware_s:,.0f} | {aware_steps / aware_cpu:,.0f} |",
        "",
        f"Ratio on the same work (warm JAX / reference): **{jax_rate / ref_rate:,.0f}x** "
        f"(goal >= 200x); with a batch that fills both cores: "
        f"**{big_rate / ref_rate:,.0f}x**. Per CPU-second (less sensitive to other "
        f"processes on the machine): {(jax_steps / jax_cpu) / (ref_steps / ref_cpu):,.0f}x "
        f"and {(big_steps / big_cpu) / (ref_steps / ref_cpu):,.0f}x. Machine load average at "
        f"the start: {load:.1f} (2 cores).",
    ]
    if args.baseline:
        base = f"`{args.baseline}`"
        steps_base = int(big[base][0][2].steps.sum())
        rates = {name: [int(r[2].steps.sum()) / r[1] for r in big[name]] for name in big}
        ratios = [a / b for a, b in zip(rates["current"], rates[base], strict=True)]
        lines += [
            "",
            f"Before/after on the {4 * args.big_seeds}-run batch, alternating in one process "
            f"(agent-steps per CPU-second; the two draw different random numbers, so the "
            f"step counts differ: {big_steps:,} and {steps_base:,}): current "
            f"{statistics.median(rates['current']):,.0f}, engine of {base} "
            f"{statistics.median(rates[base]):,.0f}: **{statistics.median(ratios):.2f}x** "
            f"(median of {len(ratios)}; each: {', '.join(f'{r:.2f}' for r in ratios)}).",
        ]
    if not args.no_figure3:
        times, steps = [], 0
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as out:
                t0 = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "teachermodel", "sweep", "--figure3", "--out", out],
                    check=True,
                    capture_output=True,
                )
                times.append(time.perf_counter() - t0)
                import pandas as pd

                steps = int(pd.read_parquet(Path(out) / "curves.parquet")["steps"].sum())
        lines += [
            "",
            f"Full Figure-3 sweep, `teachermodel sweep --figure3` in a fresh process (27 "
            f"conditions × 5 seeds × 2000 episodes = {steps:,} agent-steps; imports, compiling, "
            f"the Parquet curves and the PNG included): median "
            f"**{statistics.median(times):.1f} s** (runs: "
            f"{', '.join(f'{t:.1f}' for t in times)} s; goal < 60 s on 2 cores).",
        ]
    lines += ["", DESIGN.read_text(encoding="utf-8")]
    body = "\n".join(lines) + "\n"
    print(body)
    if not args.no_write:
        report.write_section("Q-TAMER engine speed", body)
        print(f"wrote its section of {report.RESULTS}")
    return body


if __name__ == "__main__":
    main(sys.argv[1:])
