"""Fit speed: the default fit against ``--likelihood latest`` (and, optionally, a minimal
reference model), side by side in one run.

The study is the bundled simulated one (22 participants, seed 0, ``teachermodel/data/
catch_study``), population prior, ``--chains`` × (``--warmup`` + ``--draws``), progress bar
on, as ``teachermodel fit`` runs it.  Each fit runs in a fresh Python process of its own
(imports, compiling and everything `fit_study` does after sampling included; no
compilation cache), one after the other on the same machine:

- ``default``: the default likelihood (here `attribution`, by the assignment sampler);
- ``latest``: ``likelihood="latest"`` (NUTS on the `latest` statistics).

Reported per fit: the whole `fit_study` call, its ``sampling_time`` (the iterations without
compiling, from the first progress report), where the rest went (compiling; the log-likelihood;
the predictive checks, the prior's drawn in a second thread while MCMC compiles, so not all of
that time adds to the whole; assembling the file), min bulk ESS over mu, tau, theta, kappa and
delay_shape and its rate per second of sampling, max R-hat, divergences, and the posterior
predictive coverage. ``--reference PATH`` also runs a minimal NumPyro model of the same process
(a script outside the project, run as given with four host devices) and reports its compile and
full-run time.

Usage::

    python benchmarks/fit_speed.py [--chains 4 --warmup 1000 --draws 1000] [--seed 0]
        [--reference PATH/ref_fit.py] [--no-write]
"""

from __future__ import annotations

import argparse
import ast
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
FITS = ("default", "latest")
#: `fit_study`'s steps after sampling, timed by wrapping the functions that do them
#: label → (module, function) timed inside one fit
STEPS = {
    "log-likelihood": ("sampling", "_session_log_likelihood"),
    "predictive checks": ("predictive", "statistics"),
    "assembling the file": ("posterior", "assemble"),
}


def measure(which: str, chains: int, warmup: int, draws: int, seed: int) -> dict:
    """One fit of the bundled study in this process (see the module docstring)."""
    import functools
    import importlib

    import arviz_stats
    import numpy as np

    from teachermodel import model
    from teachermodel.analysis import diagnostics
    from teachermodel.model import fit_study, make_config
    from teachermodel.study import logs
    from teachermodel.study.simulate import bundled_study_path

    spent = dict.fromkeys(STEPS, 0.0)

    def timed(module, name, label):
        inner = getattr(module, name)

        @functools.wraps(inner)
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - start

        setattr(module, name, wrapper)

    for label, (module, name) in STEPS.items():
        timed(importlib.import_module(f"{model.__name__}.{module}"), name, label)
    study = logs.load(bundled_study_path())
    settings = {} if which == "default" else {"likelihood": "latest"}
    config = make_config(chains=chains, warmup=warmup, draws=draws, **settings)
    start = time.perf_counter()
    tree = fit_study(study, config, seed=seed)
    whole = time.perf_counter() - start
    post = tree["posterior"].to_dataset()
    names = ["mu", "tau", "theta", "kappa", "delay_shape"]
    ess = min(
        float(
            np.nanmin(arviz_stats.ess(post[v], sample_dims=("chain", "draw"), method="bulk").values)
        )
        for v in names
    )
    check = diagnostics.check(tree)
    coverage = model.coverage(tree, level=0.9).set_index("statistic")["share"]
    return {
        "fit": which,
        "likelihood": tree.attrs["likelihood"],
        "sampler": tree.attrs["sampler"],
        "whole_s": whole,
        "sampling_s": float(post.attrs["sampling_time"]),
        **spent,
        "ess_min": ess,
        "rhat_max": float(check.table["rhat"].max()),
        "divergences": check.divergences,
        "passed": check.passed,
        "coverage": float(coverage["all"]),
        "coverage_min": float(coverage.drop("all").min()),
    }


def _log_likelihood(row: dict) -> str:
    """The log-likelihood step's seconds (the assignment sampler computes it as it samples)."""
    return "in sampling" if row["sampler"] == "assignment-gibbs" else f"{row['log-likelihood']:.1f}"


def _subprocess(args: list[str], env: dict | None = None) -> str:
    return subprocess.run(
        [sys.executable, *args],
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
    ).stdout


def measure_reference(path: str) -> dict:
    """Compile and full-run time of the reference script (it prints them on one line)."""
    out = _subprocess([path, "22"], {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"})
    found = re.search(r"compile ([\d.]+)s sample ([\d.]+)s", out)
    return {"compile_s": float(found[1]), "full_s": float(found[2]), "line": out.strip()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--draws", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--reference",
        default=None,
        metavar="PATH",
        help="a reference fit script to time beside the project's",
    )
    parser.add_argument("--one", choices=FITS, help=argparse.SUPPRESS)  # the subprocess
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    size = [str(x) for x in (args.chains, args.warmup, args.draws, args.seed)]
    if args.one:
        import teachermodel

        teachermodel.configure(cpu_devices=max(4, os.cpu_count() or 1))
        print(measure(args.one, *map(int, size)), flush=True)
        return

    rows = []
    for which in FITS:
        out = _subprocess(
            [
                __file__,
                "--one",
                which,
                "--chains",
                size[0],
                "--warmup",
                size[1],
                "--draws",
                size[2],
                "--seed",
                size[3],
            ]
        )
        rows.append(
            ast.literal_eval(next(line for line in out.splitlines() if line.startswith("{")))
        )
        print(rows[-1], flush=True)
    reference = measure_reference(args.reference) if args.reference else None
    if reference:
        print(reference["line"], flush=True)

    lines = [
        f"Bundled simulated study (22 participants, 2,200 actions), population prior, "
        f"{args.chains} chains × ({args.warmup} warm-up + {args.draws} draws), seed "
        f"{args.seed}, progress bar on; each fit in a fresh process without the compilation "
        "cache. whole = the `fit_study` call; sampling = its `sampling_time` (iterations "
        "without compiling); the rest is compiling and the steps named; ESS over mu, tau, "
        "theta, kappa, delay_shape; PPC = share of participant × statistic inside the 90% "
        "posterior predictive interval (all, and the worst statistic); predictive checks = "
        "prior and posterior, the prior's in a second thread while MCMC compiles (it overlaps "
        "the rest); file = assembling the "
        "DataTree.\n",
        "| fit | likelihood, sampler | whole s | sampling s | log-likelihood s "
        "| predictive checks s | file s | ESS min | ESS/s | max R-hat | divergences "
        "| diagnose --strict "
        "| PPC all (worst) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['fit']} | {r['likelihood']}, {r['sampler']} | {r['whole_s']:.0f} | "
            f"{r['sampling_s']:.1f} | {_log_likelihood(r)} | {r['predictive checks']:.1f} | "
            f"{r['assembling the file']:.1f} | "
            f"{r['ess_min']:.0f} | "
            f"{r['ess_min'] / r['sampling_s']:.1f} | {r['rhat_max']:.4f} | "
            f"{r['divergences']} | {'passes' if r['passed'] else 'fails'} | "
            f"{r['coverage']:.2f} ({r['coverage_min']:.2f}) |"
        )
    default, latest = rows
    lines.append(
        f"\ndefault / latest: whole fit × {default['whole_s'] / latest['whole_s']:.2f}, "
        f"sampling × {default['sampling_s'] / latest['sampling_s']:.2f}; whole / "
        f"sampling: default × {default['whole_s'] / default['sampling_s']:.2f}, latest "
        f"× {latest['whole_s'] / latest['sampling_s']:.2f}."
    )
    if reference:
        lines.append(
            f"\nReference model (a minimal NumPyro model of the same process on a "
            f"simulated 22 × 220 study, 4 × (1000 + 1000)): compile "
            f"{reference['compile_s']:.1f} s, full MCMC run {reference['full_s']:.1f} s; "
            f"sampling time / reference run: latest × "
            f"{latest['sampling_s'] / reference['full_s']:.2f}, default × "
            f"{default['sampling_s'] / reference['full_s']:.2f}."
        )
    text = "\n".join(lines)
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section("Fit speed", text))


if __name__ == "__main__":
    main()
