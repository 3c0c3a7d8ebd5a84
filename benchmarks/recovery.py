"""Parameter recovery: fit simulated studies and compare the posterior with the truth.

For each seed: `teachermodel.study.simulate.simulate_study` (``--population``: default
``models/population/study_v1.toml``, the paper-like study; ``recovery_v1.toml`` draws every
attribute from the fit model's own families, so it checks the inference alone), written to
a temporary directory with `teachermodel.study.simulate.write_study` (through
`teachermodel.study.logs.write`), loaded back with `teachermodel.study.logs.load`, fitted with
`teachermodel.model.fit_study` (population prior), and
`teachermodel.analysis.summary.participants`
(posterior mean, 90% equal-tailed interval) compared with ``truth``:

- coverage: share of (participant, attribute) pairs whose true value lies in the 90% interval,
  overall and per attribute (nominal 0.90; acceptable 0.85–0.95). A true F = 1 (half the
  paper-like population answers every action) counts as covered when the interval reaches
  0.99: teacher_v2 has no point mass at 1, so "answers every action" is F > 0.99; frequency
  coverage is also reported over the participants with a true F < 1 alone;
- Pearson correlation of the posterior means with the truth, per attribute (NaN when the
  truth is constant);
- max rank-normalised R-hat and min bulk ESS over mu, tau, theta, kappa and delay_shape,
  divergences and mean leapfrog steps per draw, per fit.

Prints a table and writes the section "Parameter recovery: <population>, <likelihood>" of
``benchmarks/RESULTS.md`` with a figure.  Usage::

    python benchmarks/recovery.py [--seeds 3] [--participants 22]
        [--chains 4 --warmup 500 --draws 500] [--likelihood latest]
        [--centred delay ...] [--trials 10] [--population study_v1.toml] [--no-write]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from teachermodel import zoo
from teachermodel.model import fit_study, make_config

HERE = Path(__file__).parent
ATTRS = ("frequency", "delay", "strictness", "bias", "accuracy")


def recover(
    seed: int,
    participants: int,
    *,
    population=None,
    likelihood: str = "latest",
    chains: int = 4,
    warmup: int = 500,
    draws: int = 500,
    trials: int | None = None,
    centred: tuple[str, ...] | None = None,
) -> dict:
    """Simulate one study (``population``: a population file, None for study_v1), fit it and
    compare with the truth: coverage, correlation and mean error (posterior mean − truth) per
    attribute, max R-hat, divergences, fit time, plus the fitted σ_δ (mean over people, and
    the coverage of each person's σ_δ), the mean P(F > 0.99) against the true share with
    F = 1, the stray rate, the min bulk ESS and the mean leapfrog steps. ``trials`` replaces
    the design's sessions per person, ``centred`` the fit spec's ``hierarchy.centred`` (None
    keeps it)."""
    import arviz_stats as azs
    import numpy as np

    from teachermodel.analysis import summary
    from teachermodel.study import logs, simulate
    from teachermodel.study.population import load_population

    pop = load_population(population)
    if trials is not None:
        pop = pop.model_copy(update={"design": pop.design.model_copy(update={"trials": trials})})
    sim = simulate.simulate_study(participants, seed, pop)
    with tempfile.TemporaryDirectory() as tmp:
        path = simulate.write_study(Path(tmp) / "study", sim, seed=seed)
        study = logs.load(path)
        config = make_config(chains=chains, warmup=warmup, draws=draws, likelihood=likelihood)
        if centred is not None:
            spec = config.model.model_copy(
                update={
                    "hierarchy": config.model.hierarchy.model_copy(
                        update={"centred": tuple(centred)}
                    )
                }
            )
            config = config.model_copy(update={"model": spec})
        start = time.perf_counter()
        tree = fit_study(study, config, seed=seed, progress_bar=False)
        fit_s = time.perf_counter() - start
    table = summary.participants(tree).set_index("participant")
    truth = sim.truth.set_index("participant")
    table = table.loc[truth.index]
    covered, corr, error, points = {}, {}, {}, {}
    for a in ATTRS:
        t = truth[a].to_numpy(float)
        lo, hi = table[f"{a}_lo"].to_numpy(float), table[f"{a}_hi"].to_numpy(float)
        covered[a] = (t >= lo - 1e-6) & (t <= hi + 1e-6)
        if a == "frequency":  # "answers every action" is F > 0.99 (no point mass at 1)
            covered[a] |= (t == 1.0) & (hi >= summary.ANSWERS_ALL)
        m = table[a].to_numpy(float)
        error[a] = m - t
        points[a] = np.stack([t, m, lo, hi])
        corr[a] = (
            float(np.corrcoef(m, t)[0, 1]) if np.std(t) > 0 and np.std(m) > 0 else float("nan")
        )
    post = tree["posterior"].to_dataset()
    checked = ["mu", "tau", "theta", "kappa", "delay_shape"]
    rhat = max(
        float(
            np.nanmax(np.asarray(azs.rhat(post[v], sample_dims=("chain", "draw"), method="rank")))
        )
        for v in checked
    )
    ess = min(
        float(np.nanmin(np.asarray(azs.ess(post[v], sample_dims=("chain", "draw"), method="bulk"))))
        for v in checked
    )
    shape = post["delay_shape"].sel(participant=list(truth.index))
    shape_eti = azs.eti(shape, prob=summary.PROB, dim=["chain", "draw"])
    true_shape = truth["delay_shape"].to_numpy(float)
    covered_shape = (true_shape >= shape_eti.sel(ci_bound="lower").values) & (
        true_shape <= shape_eti.sel(ci_bound="upper").values
    )
    inner = truth["frequency"].to_numpy(float) < 1.0
    covered_f_inner = covered["frequency"][inner]
    return {
        "seed": seed,
        "covered": covered,
        "covered_f_inner": covered_f_inner,
        "corr": corr,
        "error": error,
        "points": points,
        "rhat": rhat,
        "divergences": int(tree.attrs["divergences"]),
        "fit_s": fit_s,
        "ess": ess,
        "steps": float(tree["sample_stats"]["n_steps"].mean()),
        "n_actions": len(sim.actions),
        "n_presses": len(sim.presses),
        "chain_method": tree.attrs["chain_method"],
        "delay_shape": float(post["delay_shape"].mean()),
        "true_delay_shape": float(truth["delay_shape"].mean()),
        "covered_delay_shape": covered_shape,
        "answers_all_share": float(table["answers_all"].mean()),
        "true_answers_all_share": float(np.mean(truth["frequency"] == 1.0)),
        "stray_rate": float(post["stray_rate"].mean()),
    }


def draw(results: dict, path: Path, title: str) -> Path:
    """Posterior mean and 90% interval against the truth, one panel per attribute, one colour
    per entry of ``results`` (label -> list of `recover` results); written to ``path``."""
    import numpy as np

    from teachermodel import plots

    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(ATTRS), figsize=(3.2 * len(ATTRS), 3.4))
    for (label, rs), color in zip(
        results.items(), ("tab:orange", "tab:blue", "tab:green"), strict=False
    ):
        for ax, a in zip(axes, ATTRS, strict=True):
            t, m, lo, hi = np.concatenate([r["points"][a] for r in rs], axis=1)
            # segments, not error bars: an interval need not be symmetric about the mean
            ax.vlines(t, lo, hi, lw=0.8, alpha=0.5, color=color)
            ax.plot(t, m, "o", ms=3, alpha=0.7, color=color, label=label)
    for ax, a in zip(axes, ATTRS, strict=True):
        lim = [min(ax.get_xlim()[0], ax.get_ylim()[0]), max(ax.get_xlim()[1], ax.get_ylim()[1])]
        ax.plot(lim, lim, color="0.5", lw=0.8, ls="--")
        ax.set(title=a, xlabel="true", xlim=lim, ylim=lim)
    axes[0].set_ylabel("posterior mean, 90% interval")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return plots.save_figure(fig, path)


def main(argv=None) -> None:
    import numpy as np

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--participants", type=int, default=22)
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--draws", type=int, default=500)
    parser.add_argument("--likelihood", default="auto", choices=["auto", "latest", "attribution"])
    parser.add_argument(
        "--centred",
        nargs="*",
        default=None,
        metavar="ATTRIBUTE",
        help="attributes sampled centred (default: the fit spec's hierarchy.centred)",
    )
    parser.add_argument(
        "--population",
        default=None,
        help="population file, or a name in models/population (default study_v1.toml)",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=None,
        help="sessions per participant (default: the design's 10)",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    population = args.population
    if population is not None and not Path(population).exists():
        population = zoo.path("population", population)

    from teachermodel.runtime import use_compilation_cache

    use_compilation_cache()  # the seeds' fits share their programs (same shapes)
    start = time.perf_counter()
    results = []
    for seed in range(args.seeds):
        r = recover(
            seed,
            args.participants,
            population=population,
            likelihood=args.likelihood,
            chains=args.chains,
            warmup=args.warmup,
            draws=args.draws,
            trials=args.trials,
            centred=args.centred,
        )
        arrays = ("points", "error")
        print(
            {k: v for k, v in r.items() if not k.startswith("covered") and k not in arrays},
            "F<1 coverage",
            float(r["covered_f_inner"].mean()),
            {a: float(c.mean()) for a, c in r["covered"].items()},
            flush=True,
        )
        results.append(r)
    wall = time.perf_counter() - start

    head = (
        "| seed | actions | presses | coverage all | "
        + " | ".join(f"cov {a}" for a in ATTRS)
        + " | "
        + "cov frequency (true F < 1) | cov σ_δ | "
        + " | ".join(f"r {a}" for a in ATTRS)
        + " | mean P(F > 0.99) (true share F = 1) | max R-hat | min bulk ESS | divergences "
        "| leapfrog steps | fit s |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]

    def row(label, cov, inner, shape, corr, share, rhat, ess, div, steps, fit_s, na, npr):
        allc = np.concatenate([cov[a] for a in ATTRS]).mean()
        return (
            f"| {label} | {na} | {npr} | {allc:.3f} | "
            + " | ".join(f"{cov[a].mean():.2f}" for a in ATTRS)
            + " | "
            + f"{inner.mean():.2f} ({inner.size}) | {shape.mean():.2f} | "
            + " | ".join(f"{corr[a]:.2f}" for a in ATTRS)
            + f" | {share} | {rhat} | {ess} | {div} | {steps} | {fit_s} |"
        )

    for r in results:
        lines.append(
            row(
                r["seed"],
                r["covered"],
                r["covered_f_inner"],
                r["covered_delay_shape"],
                r["corr"],
                f"{r['answers_all_share']:.2f} ({r['true_answers_all_share']:.2f})",
                f"{r['rhat']:.3f}",
                f"{r['ess']:.0f}",
                r["divergences"],
                f"{r['steps']:.0f}",
                f"{r['fit_s']:.0f}",
                r["n_actions"],
                r["n_presses"],
            )
        )
    pooled = {a: np.concatenate([r["covered"][a] for r in results]) for a in ATTRS}
    mean_corr = {a: float(np.nanmean([r["corr"][a] for r in results])) for a in ATTRS}
    inner = np.concatenate([r["covered_f_inner"] for r in results])
    shapes = np.concatenate([r["covered_delay_shape"] for r in results])
    lines.append(
        row(
            "**all**",
            pooled,
            inner,
            shapes,
            mean_corr,
            "",
            f"{max(r['rhat'] for r in results):.3f}",
            f"{min(r['ess'] for r in results):.0f}",
            sum(r["divergences"] for r in results),
            "",
            f"{sum(r['fit_s'] for r in results):.0f}",
            "",
            "",
        )
    )
    table = "\n".join(lines)
    name = Path(population).stem if population else "study_v1"
    figure = draw(
        {args.likelihood: results},
        HERE / "figures" / f"recovery_{name}_{args.likelihood}.png",
        f"recovery: {name}, {args.likelihood}, {args.seeds} seed(s) × {args.participants} people",
    )
    text = (
        f"Per seed `simulate_study` (population {name}), written and re-loaded through "
        f"`logs.write`/`logs.load`, `fit_study` (population prior, {args.likelihood}, "
        f"{args.chains} × ({args.warmup} + {args.draws}), chain method "
        f"{results[0]['chain_method']}), `summary.participants` vs `truth`. Coverage = share "
        "of true per-participant values inside the 90% equal-tailed interval (target "
        "0.85–0.95; a true F = 1 is covered when the interval reaches 0.99; the extra column "
        "is over the participants with true F < 1, their count in brackets; cov σ_δ: each "
        "person's delay shape); R-hat and bulk ESS over mu, tau, theta, kappa, delay_shape; "
        "r = Pearson correlation of posterior means with the truth (**all** row: coverage "
        f"pooled over seeds, r averaged). Wall time {wall:.0f} s in all. Figure: "
        f"`{figure.relative_to(HERE)}`.\n\n" + table
    )
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section(f"Parameter recovery: {name}, {args.likelihood}", text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
