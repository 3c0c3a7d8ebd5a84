"""The bundled study's convergence bar, seed after seed: does a default fit pass
``diagnose --strict``?

The bundled simulated study (22 participants, ``teachermodel/data/catch_study``) is fitted
with `teachermodel.model.fit_study` (``--prior``, default population; the default likelihood,
exact attribution on this study; ``--chains`` × (``--warmup`` + ``--draws``), the defaults
4 × (1000 + 1000)) once per seed and variant.  Variants
(``--variants``) change the default fit spec ``models/fit/teacher_v2.toml`` in one respect:

- ``defaults``: the fit spec as it is;
- ``delay centred``: ``hierarchy.centred = ["delay"]``;
- ``frequency, delay centred``: ``hierarchy.centred = ["frequency", "delay"]``;
- ``kappa max 100``: ``kappa.max = 100`` (teacher_v1's cap).

Each fit is checked by `teachermodel.analysis.diagnostics.check`, the rules of ``teachermodel
diagnose``: R-hat ≤ 1.01, bulk and tail ESS ≥ 100 per chain, no divergences, E-BFMI ≥ 0.3,
every posterior variable, no chain in a minor mode. Reported per fit: the worst R-hat and bulk
and tail ESS with their elements, divergences, mean leapfrog steps, the posterior predictive
check (share of participant × statistic inside the 90% interval, and the worst statistic's
share), the sampling time and the wall time of `fit_study` (compile, sampling, predictive
checks); per variant the number of seeds that pass. Writes the section "The bundled study's
bar" (population prior) or "Calibrated prior: the bundled study's bar" of
``benchmarks/RESULTS.md``.

Usage::

    python benchmarks/bundled_bar.py [--seeds 0 1 2 3 4 5] [--variants defaults ...]
                                     [--prior population|calibrated]
                                     [--chains 4 --warmup 1000 --draws 1000] [--no-write]
"""

from __future__ import annotations

import argparse
import time

from teachermodel.model import FitConfig, fit_study, make_config

#: variant → fit-spec section → updates
VARIANTS = {
    "defaults": {},
    "delay centred": {"hierarchy": {"centred": ("delay",)}},
    "frequency, delay centred": {"hierarchy": {"centred": ("frequency", "delay")}},
    "kappa max 100": {"kappa": {"max": 100.0}},
}


def configure(variant: str, **settings):
    """The `FitConfig` of ``variant`` with ``settings`` (chains, warmup, draws)."""
    config = make_config(**settings)
    spec = config.model
    updates = {
        section: getattr(spec, section).model_copy(update=values)
        for section, values in VARIANTS[variant].items()
    }
    return config.model_copy(update={"model": spec.model_copy(update=updates)})


def one_fit(study, variant: str, seed: int, **settings) -> dict:
    """Fit, check and time one variant at one seed."""
    import numpy as np

    from teachermodel.analysis import diagnostics
    from teachermodel.model import coverage

    start = time.perf_counter()
    tree = fit_study(study, configure(variant, **settings), seed=seed, progress_bar=False)
    wall = time.perf_counter() - start
    result = diagnostics.check(tree)
    table = diagnostics.elements(tree)
    ppc = coverage(tree, level=0.9).set_index("statistic")["share"]

    def worst(column, largest):
        row = table.loc[table[column].idxmax() if largest else table[column].idxmin()]
        return f"{row[column]:.4g} ({row['variable']} [{row['element']}])"

    return {
        "variant": variant,
        "seed": seed,
        "ok": result.passed,
        "rhat": worst("rhat", True),
        "ess_bulk": worst("ess_bulk", False),
        "ess_tail": worst("ess_tail", False),
        "divergences": result.divergences,
        "steps": float(np.asarray(tree["sample_stats"]["n_steps"]).mean()),
        "ppc": float(ppc["all"]),
        "ppc_worst": f"{ppc.drop('all').min():.2f} ({ppc.drop('all').idxmin()})",
        "problems": list(result.problems),
        "sampling": float(tree["posterior"].attrs["sampling_time"]),
        "wall": wall,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--variants", nargs="+", default=["defaults"], choices=list(VARIANTS))
    parser.add_argument("--prior", default="population", choices=["population", "calibrated"])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=FitConfig().warmup)
    parser.add_argument("--draws", type=int, default=FitConfig().draws)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    from teachermodel.study import logs
    from teachermodel.study.simulate import bundled_study_path

    study = logs.load(bundled_study_path())
    settings = dict(prior=args.prior, chains=args.chains, warmup=args.warmup, draws=args.draws)
    rows = []
    for variant in args.variants:
        for seed in args.seeds:
            rows.append(one_fit(study, variant, seed, **settings))
            print(rows[-1], flush=True)
    lines = [
        f"Bundled study ({len(study.participants)} participants), `fit_study` ({args.prior} "
        f"prior, default likelihood, {args.chains} × ({args.warmup} + {args.draws})), each fit "
        "checked by the `diagnose --strict` rules (R-hat ≤ 1.01, ESS ≥ 100 per chain, 0 "
        "divergences, E-BFMI ≥ 0.3, no chain in a minor mode). PPC = share of participant × "
        "statistic inside the 90% posterior predictive interval (worst statistic). Sampling = "
        "the file's `sampling_time`; wall = the whole `fit_study` (compile, sampling, "
        "predictive checks).\n",
        "| variant | seed | passes | max R-hat | min bulk ESS | min tail ESS | divergences "
        "| leapfrog steps | PPC (worst) | sampling s | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['seed']} | {'yes' if r['ok'] else 'no'} | "
            f"{r['rhat']} | {r['ess_bulk']} | {r['ess_tail']} | {r['divergences']} "
            f"| {r['steps']:.0f} | {r['ppc']:.2f} ({r['ppc_worst']}) "
            f"| {r['sampling']:.0f} | {r['wall']:.0f} |"
        )
    lines.append("")
    for variant in args.variants:
        mine = [r for r in rows if r["variant"] == variant]
        lines.append(f"- {variant}: passes on {sum(r['ok'] for r in mine)} of {len(mine)} seeds.")
    text = "\n".join(lines)
    if args.no_write:
        print(text)
    else:
        from report import write_section

        name = (
            "The bundled study's bar"
            if args.prior == "population"
            else f"{args.prior.capitalize()} prior: the bundled study's bar"
        )
        print(write_section(name, text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
