"""The assignment sampler against NUTS on the exact marginal: the same posterior?

One study from ``models/population/long_delay_v1.toml`` (most presses arrive after the next
action has started) is fitted three times with the same seed and settings: by
`teachermodel.model.kernel.AssignmentGibbs` (``--sampler gibbs``, the default), by NUTS on
the `attribution` marginal (``--sampler nuts``) and with `latest`.  For every participant ×
attribute (the five attributes, κ and σ_δ) the posterior mean and the 5% and 95% quantiles of
each fit are compared with NUTS-on-the-marginal's, in units of its posterior sd; the mean's
Monte Carlo error (ArviZ's ``mcse``, both fits combined) says what agreement can be asked
for.  Also reported: R-hat, divergences, sampling time, whole fit time.

Prints a table and writes the section "Assignment sampler against NUTS on the marginal" of
``benchmarks/RESULTS.md``.  Usage::

    python benchmarks/assignment_sampler.py [--participants 8] [--trials 5]
        [--chains 4 --warmup 500 --draws 500] [--seed 0] [--no-write]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
VARS = ("attributes", "kappa", "delay_shape")
FITS = (
    ("gibbs", "attribution", "gibbs"),
    ("latest", "latest", "gibbs"),
    ("nuts on the marginal", "attribution", "nuts"),
)


def compare(tree, reference) -> dict:
    """Differences of ``tree`` from ``reference`` per element, in reference posterior sds:
    means, 5% and 95% quantiles, and the combined Monte Carlo error of the means."""
    import arviz_stats as azs
    import numpy as np

    out = {"mean": [], "q05": [], "q95": [], "mcse": []}
    for name in VARS:
        a, b = tree["posterior"][name], reference["posterior"][name]
        dims = ("chain", "draw")
        sd = b.std(dims).values.ravel()
        out["mean"].append((a.mean(dims) - b.mean(dims)).values.ravel() / sd)
        for q, key in ((0.05, "q05"), (0.95, "q95")):
            out[key].append((a.quantile(q, dims) - b.quantile(q, dims)).values.ravel() / sd)
        errors = [np.asarray(azs.mcse(x, sample_dims=dims, method="mean")).ravel() for x in (a, b)]
        out["mcse"].append(np.hypot(*errors) / sd)
    return {k: np.concatenate(v) for k, v in out.items()}


def main(argv=None) -> None:
    import numpy as np

    from teachermodel import zoo
    from teachermodel.analysis import diagnostics
    from teachermodel.model import fit_study, make_config
    from teachermodel.study import logs, simulate
    from teachermodel.study.population import load_population

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=8)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--draws", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    pop = load_population(zoo.path("population", "long_delay_v1.toml"))
    pop = pop.model_copy(update={"design": pop.design.model_copy(update={"trials": args.trials})})
    sim = simulate.simulate_study(args.participants, args.seed, pop)
    trees, rows = {}, []
    with tempfile.TemporaryDirectory() as tmp:
        study = logs.load(simulate.write_study(Path(tmp) / "study", sim, seed=args.seed))
        for label, likelihood, sampler in FITS:
            config = make_config(
                likelihood=likelihood,
                sampler=sampler,
                chains=args.chains,
                warmup=args.warmup,
                draws=args.draws,
            )
            start = time.perf_counter()
            tree = fit_study(study, config, seed=args.seed)
            whole = time.perf_counter() - start
            check = diagnostics.check(tree)
            trees[label] = tree
            rows.append(
                (
                    label,
                    float(check.table["rhat"].max()),
                    check.divergences,
                    tree["posterior"].attrs["sampling_time"],
                    whole,
                    tree.attrs["attribution_band"],
                )
            )
            print(label, rows[-1][1:], flush=True)

    reference = trees["nuts on the marginal"]
    lines = [
        "| fit | max R-hat | divergences | sampling s | fit s | \\|Δ mean\\| / sd: median, "
        "max | \\|Δ mean\\| / MC error: max | \\|Δ 5%\\|, \\|Δ 95%\\| / sd: max |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, rhat, div, sampling, whole, _ in rows:
        if label == "nuts on the marginal":
            cells = "— | — | —"
        else:
            d = compare(trees[label], reference)
            mean = np.abs(d["mean"])
            cells = (
                f"{np.median(mean):.2f}, {mean.max():.2f} | "
                f"{(mean / d['mcse']).max():.1f} | "
                f"{np.abs(d['q05']).max():.2f}, {np.abs(d['q95']).max():.2f}"
            )
        lines.append(f"| {label} | {rhat:.3f} | {div} | {sampling:.0f} | {whole:.0f} | {cells} |")
    elements = sum(np.asarray(reference["posterior"][v].isel(chain=0, draw=0)).size for v in VARS)
    text = (
        f"One study of population long_delay_v1 ({args.participants} people × {args.trials} "
        f"sessions, {len(sim.actions)} actions, {len(sim.presses)} presses; the attribution "
        f"band is {rows[0][5]} actions), fitted with the population prior, {args.chains} × "
        f"({args.warmup} + {args.draws}), seed {args.seed}, by the assignment sampler "
        "(`--sampler gibbs`, the default), with `latest`, and by NUTS on the exact marginal "
        "(`--sampler nuts`), the reference. Each row compares the posterior of "
        f"{elements} person-level quantities (five attributes, κ, σ_δ per person) with the "
        "reference's: differences of means and of the 5% and 95% quantiles in reference "
        "posterior sds, and of the means in units of their combined Monte Carlo error (ArviZ "
        "`mcse`; values up to about 3.5 are what chance gives over that many quantities).\n\n"
        + "\n".join(lines)
    )
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section("Assignment sampler against NUTS on the marginal", text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
