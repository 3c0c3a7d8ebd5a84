"""Branch mixing: does the bundled study pass ``diagnose --strict`` with and without the
pseudo-prior on logit F (``answers_all.pseudo_prior``), seed after seed?

The bundled simulated study (22 participants, ``teachermodel/data/catch_study``) is fitted
with `teachermodel.fit.run` (population prior, latest, ``--chains`` × (``--warmup`` +
``--draws``)) once per seed and variant, the fit spec otherwise the default
(``models/fit/teacher_v1.toml``):

- ``off``: logit F sampled under its conditional prior in the F = 1 branch;
- ``on``: the pseudo-prior near the F < 1 posterior there (`teachermodel.branches`).

Both variants complete the draws the same way (`teachermodel.model.complete_posterior`).
Each fit is checked by `teachermodel.diagnostics.check`, the rules of ``teachermodel
diagnose``: R-hat ≤ 1.01, bulk and tail ESS ≥ 100 per chain, no divergences, E-BFMI ≥ 0.3,
every posterior variable.  Reported per fit: the worst R-hat, bulk and tail ESS with their
variables, divergences, mean leapfrog steps and the fit's wall time; per variant the medians
and the number of seeds that pass.  Appends a dated section to ``benchmarks/RESULTS.md``.

Usage::

    python benchmarks/branch_mixing.py [--seeds 0 1 2 3 4 5] [--chains 4 --warmup 1000
                                        --draws 1000] [--no-write]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

from teachermodel import fit  # first: host devices for parallel chains

HERE = Path(__file__).parent
VARIANTS = {"off": False, "on": True}


def _measure(study, seed: int, pseudo_prior: bool, args) -> dict:
    import numpy as np

    from teachermodel import diagnostics

    config = fit.make_config(chains=args.chains, warmup=args.warmup, draws=args.draws)
    spec = config.model.model_copy(update={"answers_all": config.model.answers_all.model_copy(
        update={"pseudo_prior": pseudo_prior})})
    start = time.perf_counter()
    tree = fit.run(study, config.model_copy(update={"model": spec}), seed=seed,
                   progress_bar=False)
    wall = time.perf_counter() - start
    result = diagnostics.check(tree)
    table = result.table[result.table["size"] > 0].set_index("variable")
    stats = tree["sample_stats"].to_dataset()
    return {
        "seed": seed, "wall_s": wall, "passed": result.passed,
        "rhat": table["rhat"].max(), "rhat_var": table["rhat"].idxmax(),
        "bulk": table["ess_bulk"].min(), "bulk_var": table["ess_bulk"].idxmin(),
        "tail": table["ess_tail"].min(), "tail_var": table["ess_tail"].idxmin(),
        "divergences": result.divergences,
        "steps": float(np.asarray(stats["n_steps"]).mean()),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--draws", type=int, default=1000)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    import numpy as np

    from teachermodel import logs
    from teachermodel.simulate import bundled_study_path

    study = logs.load(bundled_study_path())
    rows = {name: [] for name in VARIANTS}
    for seed in args.seeds:
        for name, on in VARIANTS.items():
            r = _measure(study, seed, on, args)
            print(name, r, flush=True)
            rows[name].append(r)

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        f"\n## Branch mixing: the pseudo-prior on logit F "
        f"({datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} CPU cores, "
        f"{platform.machine()})\n",
        f"`benchmarks/branch_mixing.py`: bundled study ({len(study.participants)} "
        f"participants), `fit.run` (population prior, latest, {args.chains} chains × "
        f"({args.warmup} + {args.draws})) at seeds {', '.join(map(str, args.seeds))}, "
        f"each checked by `diagnostics.check` (the rules of `diagnose --strict`, every "
        f"posterior variable). `off`: logit F under its conditional prior in the F = 1 "
        f"branch; `on`: the pseudo-prior (`answers_all.pseudo_prior`). Wall = the whole "
        f"`fit.run` (compile, NUTS, predictive checks). Load average at the end {load:.1f}.\n",
        "| pseudo-prior | seed | passes | max R-hat (variable) | min bulk ESS (variable) | "
        "min tail ESS (variable) | divergences | mean leapfrog steps | wall s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, results in rows.items():
        for r in results:
            lines.append(
                f"| {name} | {r['seed']} | {'yes' if r['passed'] else 'no'} | "
                f"{r['rhat']:.4f} ({r['rhat_var']}) | {r['bulk']:.0f} ({r['bulk_var']}) | "
                f"{r['tail']:.0f} ({r['tail_var']}) | {r['divergences']} | "
                f"{r['steps']:.0f} | {r['wall_s']:.0f} |")
    lines += ["", "| pseudo-prior | seeds passing | median max R-hat | median min bulk ESS | "
              "median min tail ESS | divergences (all seeds) | median wall s |",
              "|---|---|---|---|---|---|---|"]
    for name, results in rows.items():
        def median(key, results=results):
            return float(np.median([r[key] for r in results]))
        lines.append(
            f"| {name} | {sum(r['passed'] for r in results)} of {len(results)} | "
            f"{median('rhat'):.4f} | {median('bulk'):.0f} | {median('tail'):.0f} | "
            f"{sum(r['divergences'] for r in results)} | {median('wall_s'):.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        with (HERE / "RESULTS.md").open("a", encoding="utf-8") as f:
            f.write(text)


if __name__ == "__main__":
    main()
