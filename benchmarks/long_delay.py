"""Delays longer than the spacing of actions: `attribution` against `latest` on the same data.

Each seed simulates one study from ``models/population/long_delay_v1.toml`` (study_v1 with
mean delays of 1.2–2.7 s while actions start 1.3 s apart, so most presses arrive after the
next action has started) and fits it twice with the same seed and settings, once per
likelihood (`recovery.recover`). `latest` gives each press to the latest action that started
before it, which here is usually the wrong one; `attribution` sums over the assignments.
Reported per likelihood, pooled over seeds: 90% coverage, Pearson r and mean error (posterior
mean − truth) per attribute, the fitted σ_δ against the true mean σ_δ, the fitted stray rate
(the truth is 0), max R-hat, divergences and fit time.

Prints a table and writes the section "Long delays" of ``benchmarks/RESULTS.md``.  Usage::

    python benchmarks/long_delay.py [--seeds 1] [--participants 12]
        [--chains 2 --warmup 400 --draws 300] [--no-write]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

from recovery import ATTRS, draw, recover  # noqa: E402  (benchmarks/ on the path first)

from teachermodel import zoo  # noqa: E402

LIKELIHOODS = ("latest", "attribution")


def main(argv=None) -> None:
    import numpy as np

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--participants", type=int, default=12)
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=400)
    parser.add_argument("--draws", type=int, default=300)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    population = zoo.path("population", "long_delay_v1.toml")

    start = time.perf_counter()
    results = {name: [] for name in LIKELIHOODS}
    for seed in range(args.seeds):
        for name in LIKELIHOODS:
            r = recover(
                seed,
                args.participants,
                population=population,
                likelihood=name,
                chains=args.chains,
                warmup=args.warmup,
                draws=args.draws,
            )
            results[name].append(r)
            print(
                name,
                seed,
                {a: float(r["covered"][a].mean()) for a in ATTRS},
                {a: round(float(np.mean(r["error"][a])), 3) for a in ATTRS},
                f"fit {r['fit_s']:.0f} s",
                flush=True,
            )
    wall = time.perf_counter() - start

    head = "| likelihood | attribute | coverage | r | mean error | RMSE |"
    lines = [head, "|---|---|---|---|---|---|"]
    for name, rs in results.items():
        for a in ATTRS:
            cov = np.concatenate([r["covered"][a] for r in rs]).mean()
            err = np.concatenate([r["error"][a] for r in rs])
            corr = np.nanmean([r["corr"][a] for r in rs])
            lines.append(
                f"| {name} | {a} | {cov:.2f} | {corr:.2f} | {err.mean():+.3f} | "
                f"{np.sqrt(np.mean(err**2)):.3f} |"
            )
    lines += [
        "",
        "| likelihood | coverage all | σ_δ fitted (true) | stray rate /s (true 0) | "
        "max R-hat | divergences | fit s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, rs in results.items():
        cov = np.concatenate([r["covered"][a] for r in rs for a in ATTRS]).mean()
        shapes = ", ".join(f"{r['delay_shape']:.3f} ({r['true_delay_shape']:.3f})" for r in rs)
        strays = ", ".join(f"{r['stray_rate']:.4f}" for r in rs)
        lines.append(
            f"| {name} | {cov:.3f} | {shapes} | {strays} | "
            f"{max(r['rhat'] for r in rs):.3f} | {sum(r['divergences'] for r in rs)} | "
            f"{sum(r['fit_s'] for r in rs):.0f} |"
        )
    table = "\n".join(lines)
    figure = draw(
        results,
        HERE / "figures" / "long_delay.png",
        f"long delays (long_delay_v1, {args.seeds} seed(s) × {args.participants} "
        f"people): latest vs attribution",
    )
    n_actions = sum(r["n_actions"] for r in results["latest"])
    n_presses = sum(r["n_presses"] for r in results["latest"])
    text = (
        f"Population long_delay_v1 (mean delays 1.2–2.7 s, actions 1.3 s apart), {n_actions} "
        f"actions and {n_presses} presses over the seeds; each study fitted with both "
        f"likelihoods (population prior, {args.chains} × ({args.warmup} + {args.draws}), same "
        "seed). Coverage of the 90% interval (target 0.85–0.95; a true F = 1 is covered when "
        "the interval reaches 0.99), r of the posterior means with the truth, mean error = "
        f"posterior mean − truth. Wall time {wall:.0f} s. Figure: "
        f"`{figure.relative_to(HERE)}`.\n\n" + table
    )
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section("Long delays", text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
