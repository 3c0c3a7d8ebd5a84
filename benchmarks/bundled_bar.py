"""The bundled study's convergence bar, seed after seed: does a 4 × 1000 fit pass
``diagnose --strict``, and would it by chance alone?

The bundled simulated study (22 participants, ``teachermodel/data/catch_study``) is fitted
with `teachermodel.fit.run` (population prior, latest, ``--chains`` × ``--draws``) once per
seed and variant.  Variants (``--variants``; each changes the default fit spec
``models/fit/teacher_v1.toml`` and `FitConfig` in one respect):

- ``pseudo-prior off``: logit F under its conditional prior in the F = 1 branch (session 5's
  baseline, ``answers_all.pseudo_prior = false``), warm-up 1000;
- ``warm-up 1000``: the fit spec as it is, warm-up 1000 (the defaults but for the draws,
  which ``--draws`` sets: 1000 by default, the issue's bar, where `FitConfig` now has 2000);
- ``warm-up 2000``: the same with 2000 warm-up iterations;
- ``sign summed out, bias centred``: ``bias_sign.summed_out`` with ``hierarchy.
  centred_attributes = ["bias"]`` for everyone, warm-up 1000.

Each fit is checked by `teachermodel.diagnostics.check`, the rules of ``teachermodel
diagnose``: R-hat ≤ 1.01, bulk and tail ESS ≥ 100 per chain, no divergences, E-BFMI ≥ 0.3,
every posterior variable.  The max R-hat over ≈ 230 elements exceeds 1.01 by chance when
their ESS is too low, so each fit also gets **P(chance)**: the share of ``--replicates``
sets of independent AR(1) chains, one per element with that element's bulk ESS
(`diagnostics.elements`), same chains and draws, whose max rank R-hat is ≤ 1.01.  It
assumes independent elements that mix like AR(1) chains; the fits' elements are
correlated and their slow modes are not AR(1), so P(chance) did not predict which variants
pass (``benchmarks/RESULTS.md``, session 6): read it as how far the ESS is from the bar.
Reported per fit: the worst R-hat and
bulk and tail ESS with their elements, P(chance), divergences, mean leapfrog steps and the
fit's wall time (compile, NUTS, predictive checks); per variant the medians and the number
of seeds that pass.  Appends a dated section to ``benchmarks/RESULTS.md``.

Usage::

    python benchmarks/bundled_bar.py [--seeds 0 1 2 3 4 5] [--variants "warm-up 1000" ...]
                                     [--chains 4 --draws 1000] [--replicates 40] [--no-write]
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
#: variant → (FitConfig settings, fit-spec section → updates)
VARIANTS = {
    "pseudo-prior off": ({"warmup": 1000}, {"answers_all": {"pseudo_prior": False}}),
    "warm-up 1000": ({"warmup": 1000}, {}),
    "warm-up 2000": ({"warmup": 2000}, {}),
    "sign summed out, bias centred": (
        {"warmup": 1000}, {"bias_sign": {"summed_out": True},
                           "hierarchy": {"centred_attributes": ("bias",),
                                         "centred_silent_share": 1.0}}),
}


def chance_of_passing(ess, chains: int, draws: int, replicates: int, seed: int = 0,
                      rhat_max: float = 1.01) -> float:
    """P(max rank R-hat ≤ ``rhat_max``) for independent AR(1) chains with bulk ESS ``ess``
    (one per element; stationary starts), estimated from ``replicates`` simulations."""
    import arviz_stats as azs
    import numpy as np
    import xarray as xr

    rng = np.random.default_rng(seed)
    n = chains * draws
    ess = np.asarray(ess, dtype=float)
    # an AR(1) chain's ESS is n (1 − ρ) / (1 + ρ); antithetic (ρ < 0) above n
    rho = np.clip((n - ess) / (n + ess), -0.6, 0.995)
    passed = 0
    for _ in range(replicates):
        noise = rng.standard_normal((chains, draws, ess.size))
        x = np.empty_like(noise)
        x[:, 0] = noise[:, 0]
        for t in range(1, draws):
            x[:, t] = rho * x[:, t - 1] + np.sqrt(1.0 - rho**2) * noise[:, t]
        da = xr.DataArray(x, dims=("chain", "draw", "element"))
        rhat = azs.rhat(da, sample_dims=("chain", "draw"), method="rank")
        passed += bool(np.max(np.asarray(rhat)) <= rhat_max)
    return passed / replicates


def _spec(config, updates: dict):
    spec = config.model
    for section, values in updates.items():
        spec = spec.model_copy(update={section: getattr(spec, section).model_copy(
            update=values)})
    return spec


def _measure(study, seed: int, variant: str, args) -> dict:
    import numpy as np

    from teachermodel import diagnostics

    settings, updates = VARIANTS[variant]
    config = fit.make_config(chains=args.chains, draws=args.draws, **settings)
    config = config.model_copy(update={"model": _spec(config, updates)})
    start = time.perf_counter()
    tree = fit.run(study, config, seed=seed, progress_bar=False)
    wall = time.perf_counter() - start
    result = diagnostics.check(tree)
    elements = diagnostics.elements(tree)
    labels = elements["variable"] + elements["element"].map(lambda e: f" [{e}]" if e else "")

    def worst(column, pick):
        i = getattr(elements[column], pick)()
        return elements.loc[i, column], labels[i]

    stats = tree["sample_stats"].to_dataset()
    row = {"seed": seed, "wall_s": wall, "passed": result.passed,
           "divergences": result.divergences,
           "steps": float(np.asarray(stats["n_steps"]).mean()),
           "chance": chance_of_passing(elements["ess_bulk"], args.chains, args.draws,
                                       args.replicates, seed=seed)}
    row["rhat"], row["rhat_at"] = worst("rhat", "idxmax")
    row["bulk"], row["bulk_at"] = worst("ess_bulk", "idxmin")
    row["tail"], row["tail_at"] = worst("ess_tail", "idxmin")
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS),
                        default=["warm-up 1000", "warm-up 2000",
                                 "sign summed out, bias centred"])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--draws", type=int, default=1000)
    parser.add_argument("--replicates", type=int, default=40,
                        help="AR(1) simulations per fit for P(chance)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    import numpy as np

    from teachermodel import logs
    from teachermodel.simulate import bundled_study_path

    study = logs.load(bundled_study_path())
    rows = {name: [] for name in args.variants}
    for seed in args.seeds:
        for name in args.variants:
            r = _measure(study, seed, name, args)
            print(name, r, flush=True)
            rows[name].append(r)

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        f"\n## The bundled study's bar, seed after seed "
        f"({datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} CPU cores, "
        f"{platform.machine()})\n",
        f"`benchmarks/bundled_bar.py`: bundled study ({len(study.participants)} "
        f"participants), `fit.run` (population prior, latest, {args.chains} chains × "
        f"{args.draws} draws) at seeds {', '.join(map(str, args.seeds))}, each checked by "
        f"`diagnostics.check` (the rules of `diagnose --strict`, every posterior variable). "
        f"P(chance): share of {args.replicates} simulations of independent AR(1) chains with "
        f"the fit's per-element bulk ESS whose max R-hat is ≤ 1.01. Wall = the whole "
        f"`fit.run`. Load average at the end {load:.1f}.\n",
        "| variant | seed | passes | max R-hat (element) | min bulk ESS (element) | "
        "min tail ESS (element) | P(chance) | divergences | mean leapfrog steps | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, results in rows.items():
        for r in results:
            lines.append(
                f"| {name} | {r['seed']} | {'yes' if r['passed'] else 'no'} | "
                f"{r['rhat']:.4f} ({r['rhat_at']}) | {r['bulk']:.0f} ({r['bulk_at']}) | "
                f"{r['tail']:.0f} ({r['tail_at']}) | {r['chance']:.2f} | "
                f"{r['divergences']} | {r['steps']:.0f} | {r['wall_s']:.0f} |")
    lines += ["", "| variant | seeds passing | median max R-hat | median min bulk ESS | "
              "median min tail ESS | median P(chance) | divergences (all seeds) | "
              "median wall s |",
              "|---|---|---|---|---|---|---|---|"]
    for name, results in rows.items():
        def median(key, results=results):
            return float(np.median([r[key] for r in results]))
        lines.append(
            f"| {name} | {sum(r['passed'] for r in results)} of {len(results)} | "
            f"{median('rhat'):.4f} | {median('bulk'):.0f} | {median('tail'):.0f} | "
            f"{median('chance'):.2f} | {sum(r['divergences'] for r in results)} | "
            f"{median('wall_s'):.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        with (HERE / "RESULTS.md").open("a", encoding="utf-8") as f:
            f.write(text)


if __name__ == "__main__":
    main()
