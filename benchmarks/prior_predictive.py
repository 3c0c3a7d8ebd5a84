"""Prior predictive of teacher_v2: do its coordinates still cover plausible teachers?

`teachermodel.model.predictive.prior` draws ``--draws`` people from the default fit spec's
population prior on the bundled study's design (22 participants' action sequences) and
simulates their presses with the §4b sampler; their §4a statistics (the paper's frequency,
delay, strictness, bias, accuracy) are compared with the bundled study's observed ones
(`teachermodel.study.extract`) and with the range real people span in the paper (§6.2).  Writes
``benchmarks/figures/prior_predictive.png`` (one histogram per statistic, observed values as
ticks) and the section "Prior predictive" of RESULTS.md (the 5–95% range of each statistic
and the share of observed values inside it).  Usage::

    python benchmarks/prior_predictive.py [--draws 500] [--seed 0] [--no-write]
"""

from __future__ import annotations

import argparse
from pathlib import Path

HERE = Path(__file__).parent


def main(argv=None) -> None:
    import numpy as np

    from teachermodel import plots
    from teachermodel.attributes import ATTRIBUTES
    from teachermodel.model import predictive
    from teachermodel.study import extract, logs
    from teachermodel.study.simulate import bundled_study_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    study = logs.load(bundled_study_path())
    draws, stats = predictive.prior(study, seed=args.seed, draws=args.draws)
    observed = extract.extract(study).set_index("participant")
    plt = plots.pyplot()
    fig, axes = plt.subplots(1, 5, figsize=(15, 3))
    lines = [
        "| §4a statistic | prior predictive 5% | 50% | 95% | observed inside 5–95% |",
        "|---|---|---|---|---|",
    ]
    for ax, name in zip(axes, ATTRIBUTES, strict=True):
        values = stats[name].values.ravel()
        values = values[np.isfinite(values)]
        lo, mid, hi = np.quantile(values, [0.05, 0.5, 0.95])
        seen = observed[name].to_numpy(float)
        inside = np.mean((seen >= lo) & (seen <= hi))
        lines.append(f"| {name} | {lo:.3g} | {mid:.3g} | {hi:.3g} | {inside:.2f} |")
        top = np.quantile(values, 0.99) if name == "delay" else values.max()
        ax.hist(
            values,
            bins=np.linspace(values.min(), top, 40),
            color="tab:blue",
            alpha=0.7,
            density=True,
            label="prior predictive",
        )
        ax.plot(
            seen, np.zeros_like(seen), "|", color="tab:red", ms=14, mew=1.5, label="bundled study"
        )
        ax.set(title=name + (" [s]" if name == "delay" else ""), yticks=[])
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"teacher_v2 prior predictive of the §4a statistics ({args.draws} draws × "
        f"{len(study.participants)} people on the bundled design)",
        fontsize=10,
    )
    fig.tight_layout()
    figure = plots.save_figure(fig, HERE / "figures" / "prior_predictive.png")
    f = np.asarray(draws["attributes"])[..., 0].ravel()
    text = (
        f"Default fit spec, population prior, {args.draws} prior draws of "
        f"{len(study.participants)} people on the bundled study's actions; presses "
        f"simulated with the §4b sampler. P(F > 0.99) under the prior: {np.mean(f > 0.99):.2f}."
        f" Figure: `{figure.relative_to(HERE)}`.\n\n" + "\n".join(lines)
    )
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section("Prior predictive", text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
