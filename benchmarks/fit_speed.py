"""Fit speed: teacher_v2 NUTS against the teacher_v1 baseline, side by side in one run.

The study is the bundled simulated one (22 participants, seed 0, ``teachermodel/data/
catch_study``), population prior, ``--chains`` × (``--warmup`` + ``--draws``).  For each
model, one after the other on the same machine:

1. a 1-warm-up, 1-draw NUTS run measures the compile time (NumPyro recompiles per run);
2. the full run is timed; sampling time = full − compile;
3. the iterations' own wall time: from the first to the last iteration report of the fit's
   progress callback (`teachermodel.model.progress.ReportingNUTS`, as in ``teachermodel fit``), a
   direct measure that does not depend on the two runs compiling alike (the baseline's
   script does not have it);
4. ESS (bulk, and the min tail; ArviZ) over ``mu``, ``tau``, every participant's ``theta``,
   ``kappa`` and ``delay_shape``, its minimum per second of sampling, the max R-hat,
   divergences and mean leapfrog steps per draw.

teacher_v1 is the model this project fitted until 0.1 (point mass at F = 1, bias with a
corner at B = ½).  It no longer exists in the package, so it is measured by the
``benchmarks/fit_speed.py`` of the baseline commit (``--baseline``), checked out in a
temporary git worktree and run in a subprocess with the same settings.

Usage::

    python benchmarks/fit_speed.py [--chains 4 --warmup 1000 --draws 1000] [--seed 0]
                                   [--baseline f3db2c7 | --baseline none] [--no-write]
"""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from teachermodel.model import fit

HERE = Path(__file__).parent
BASELINE = "f3db2c7"  # the last teacher_v1 commit


def measure(study, chains: int, warmup: int, draws: int, seed: int) -> dict:
    """Compile and sampling time, ESS and R-hat of a teacher_v2 fit (see the module doc)."""
    import arviz_base
    import arviz_stats
    import jax
    import numpy as np
    from numpyro.infer import MCMC, init_to_uniform

    from teachermodel.attributes import ATTRIBUTES
    from teachermodel.model.progress import ReportingNUTS
    from teachermodel.model.teacher_v2 import DIMS, teacher_v2
    from teachermodel.study import arrays

    config = fit.make_config(chains=chains, warmup=warmup, draws=draws)
    data = arrays.from_study(study)
    model = partial(teacher_v2, config=config.model, prior="population", likelihood="latest")
    method = "parallel" if jax.local_device_count() >= chains else "sequential"

    stamps = []  # host time of every iteration report (the fit's progress callback)

    def run(n_warmup, n_draws):
        stamps.clear()
        kernel = ReportingNUTS(model, init_strategy=init_to_uniform(radius=2.0),
                               target_accept_prob=config.target_accept,
                               report=lambda *_: stamps.append(time.perf_counter()))
        mcmc = MCMC(kernel, num_warmup=n_warmup, num_samples=n_draws, num_chains=chains,
                    chain_method=method, progress_bar=False)
        start = time.perf_counter()
        mcmc.run(jax.random.key(seed), data.design, data.latest,
                 extra_fields=("num_steps", "diverging"))
        jax.block_until_ready(mcmc.get_samples())
        return mcmc, time.perf_counter() - start

    _, compile_s = run(1, 1)
    mcmc, full_s = run(warmup, draws)
    samples = mcmc.get_samples(group_by_chain=True)
    names = ("mu", "tau", "theta", "kappa", "delay_shape")
    post = arviz_base.dict_to_dataset(
        {v: np.asarray(samples[v]) for v in names}, dims=DIMS,
        coords={"participant": list(data.design.participants), "attribute": list(ATTRIBUTES)})
    flat = {k: np.concatenate([f(post)[v].values.ravel() for v in names]) for k, f in (
        ("ess", partial(arviz_stats.ess, method="bulk")),
        ("tail", partial(arviz_stats.ess, method="tail")), ("rhat", arviz_stats.rhat))}
    extra = mcmc.get_extra_fields()
    sampling_s = max(full_s - compile_s, 1e-9)
    return {"model": "teacher_v2", "chain_method": method, "compile_s": compile_s,
            "sampling_s": sampling_s, "iterations_s": stamps[-1] - stamps[0],
            "ess_min": float(flat["ess"].min()),
            "ess_median": float(np.median(flat["ess"])),
            "tail_min": float(np.nanmin(flat["tail"])), "rhat_max": float(flat["rhat"].max()),
            "divergences": int(np.asarray(extra["diverging"]).sum()),
            "steps_mean": float(np.asarray(extra["num_steps"]).mean())}


def measure_baseline(commit: str, chains: int, warmup: int, draws: int, seed: int) -> dict:
    """teacher_v1 at ``commit``: its own fit_speed.py in a temporary worktree."""
    repo = HERE.parent
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(tree),
                        commit], check=True, capture_output=True)
        try:
            out = subprocess.run(
                [sys.executable, "benchmarks/fit_speed.py", "--no-write", "--chains",
                 str(chains), "--warmup", str(warmup), "--draws", str(draws), "--seed",
                 str(seed)], cwd=tree, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
                check=True, capture_output=True, text=True).stdout
        finally:
            subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force",
                            str(tree)], check=False, capture_output=True)
    row = next(ast.literal_eval(line) for line in out.splitlines() if line.startswith("{"))
    return {**row, "model": f"teacher_v1 ({commit})"}


def _seconds(value) -> str:
    return "—" if value is None else f"{value:.1f}"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=fit.FitConfig().warmup)
    parser.add_argument("--draws", type=int, default=fit.FitConfig().draws)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", default=BASELINE,
                        help="commit of the teacher_v1 baseline, or 'none'")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    from teachermodel.study import logs
    from teachermodel.study.simulate import bundled_study_path

    study = logs.load(bundled_study_path())
    size = (args.chains, args.warmup, args.draws, args.seed)
    rows = [measure(study, *size)]
    print(rows[-1], flush=True)
    if args.baseline != "none":
        rows.append(measure_baseline(args.baseline, *size))
        print(rows[-1], flush=True)
    lines = [
        f"Bundled simulated study ({len(study.participants)} participants, "
        f"{len(study.actions)} actions), population prior, `latest`, {args.chains} chains × "
        f"({args.warmup} warm-up + {args.draws} draws), seed {args.seed}. Compile = a "
        "1 + 1-iteration run; sampling = full run − compile; iterations = first to last "
        "iteration report (teacher_v2 only, under the progress callback); ESS over mu, tau, "
        "theta, kappa, delay_shape.\n",
        "| model | chains | compile s | sampling s | iterations s | ESS min | ESS median | "
        "tail ESS min | min ESS/s | max R-hat | divergences | leapfrog steps per draw |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['model']} | {r['chain_method']} | {r['compile_s']:.1f} | "
            f"{r['sampling_s']:.1f} | {_seconds(r.get('iterations_s'))} | "
            f"{r['ess_min']:.0f} | {r['ess_median']:.0f} | "
            f"{r['tail_min']:.0f} | {r['ess_min'] / r['sampling_s']:.1f} | "
            f"{r['rhat_max']:.4f} | {r['divergences']} | {r['steps_mean']:.1f} |")
    if len(rows) == 2:
        new, old = rows
        speed = (new["ess_min"] / new["sampling_s"]) / (old["ess_min"] / old["sampling_s"])
        lines.append(f"\nteacher_v2 / teacher_v1: sampling time × "
                     f"{new['sampling_s'] / old['sampling_s']:.2f}, min ESS per second × "
                     f"{speed:.1f}, leapfrog steps per draw × "
                     f"{new['steps_mean'] / old['steps_mean']:.2f}.")
    text = "\n".join(lines)
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section("Fit speed", text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
