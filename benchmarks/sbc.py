"""Simulation-based calibration (Talts et al. 2018) of the per-person attributes.

Each replication draws a population and ``--participants`` people from teacher_v2's own
prior (`numpyro.infer.Predictive`, population prior), simulates their presses with the one
§4b sampler (`teachermodel.feedback.sample_presses`) on a fixed design (one session of
``--actions`` actions per person, ranks drawn once on the 5-level grid), fits the `latest`
likelihood with NUTS (``--chains`` × (``--warmup`` + ``--draws``), compiled once for all
replications) and records the rank of each person's true attribute (F, D, S, B, A) among
``--thin`` evenly spaced posterior draws.  If the inference is right, the ranks are uniform
on 0..thin.  NumPyro compiles NUTS anew on every ``MCMC.run`` (≈ 30–70 s here); the
replications share one program through JAX's persistent compilation cache
(`teachermodel.runtime`), so only the first pays it.

`latest` is exact only while a delay stays shorter than the gap to the next action and no
stray press lands before an answer, so its design spaces actions ``--spacing`` seconds apart
(30 s: a delay that long has prior probability below 1e-3) and the stray rate λ is fixed
at 1e-6 per second in both the simulation and the fit (`numpyro.handlers.condition`): this
calibrates the posterior given λ, which is what the per-person attributes need.

``--likelihood attribution`` checks the default fit where it matters: actions 1.3 s apart
(``--spacing 1.3``), so that delays reach the next action, fitted by the assignment sampler
(`teachermodel.model.kernel.AssignmentGibbs`, the data as arguments of one compiled
program).  The simulator's delays are independent, so a later action is now and then
answered first, and a delay can exceed ``max_delay``; the FIFO likelihood leaves those out
(docs/model.md §8), which this calibration includes.

Writes ``benchmarks/figures/sbc.png`` (rank histograms per attribute with a 99% band of
uniform counts) and the section "Simulation-based calibration" of RESULTS.md (a χ² test of
uniformity per attribute over ``--bins`` bins).  Usage::

    python benchmarks/sbc.py [--replications 100] [--participants 8] [--actions 40]
        [--likelihood latest|attribution] [--spacing S]
        [--chains 2 --warmup 200 --draws 200] [--thin 99] [--seed 0] [--no-write]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

HERE = Path(__file__).parent
STRAY_RATE = 1e-6


def design(participants: int, actions: int, spacing: float, seed: int):
    """One session of ``actions`` actions per person, random ranks on the 5-level grid."""
    import jax.numpy as jnp
    import numpy as np

    from teachermodel.study.arrays import SessionActions

    rng = np.random.default_rng(seed)
    rank = rng.integers(0, 5, (participants, actions)) / 4.0
    t = np.broadcast_to(np.arange(actions) * spacing, rank.shape)
    return SessionActions(
        rank=jnp.asarray(rank),
        t_start=jnp.asarray(t),
        duration=jnp.full(rank.shape, 1.2),
        optimal=jnp.asarray(rank == 1.0),
        action_mask=jnp.ones(rank.shape, bool),
        session_participant=jnp.arange(participants),
        report_value=jnp.full((participants, 5), 0.5),
        report_observed=jnp.zeros((participants, 5), bool),
        participants=tuple(f"P{p}" for p in range(participants)),
        sessions=tuple(f"S{p}" for p in range(participants)),
        n_actions=5,
        has_reports=False,
    )


def ranks(args) -> tuple:
    """[replications, participants, 5] ranks of the true attributes, and the wall time."""
    import jax
    import numpy as np
    from numpyro.handlers import condition
    from numpyro.infer import MCMC, NUTS, Predictive, init_to_median

    from teachermodel import feedback
    from teachermodel.model.kernel import AssignmentGibbs
    from teachermodel.model.spec import load
    from teachermodel.model.teacher_v2 import teacher_v2
    from teachermodel.runtime import use_compilation_cache

    use_compilation_cache()
    d = design(args.participants, args.actions, args.spacing, args.seed)
    spec = load()
    model = condition(
        partial(teacher_v2, config=spec, likelihood=args.likelihood), {"stray_rate": STRAY_RATE}
    )
    prior = Predictive(model, num_samples=1)
    kernel = NUTS(model, init_strategy=init_to_median(num_samples=15), target_accept_prob=0.9)
    max_delay = spec.attribution.max_delay
    # the widest band any press could need on this design (a press just after an action)
    band = feedback.attribution_band(d.t_start, d.t_start + 1e-9, max_delay=max_delay)
    if args.likelihood == "attribution":
        kernel = AssignmentGibbs(kernel)
    mcmc = MCMC(
        kernel,
        num_warmup=args.warmup,
        num_samples=args.draws,
        num_chains=args.chains,
        chain_method="parallel" if jax.local_device_count() >= args.chains else "sequential",
        progress_bar=False,
        jit_model_args=True,
    )
    keep = np.linspace(0, args.chains * args.draws - 1, args.thin).round().astype(int)
    out = np.zeros((args.replications, args.participants, 5), dtype=int)
    start = time.perf_counter()
    for r in range(args.replications):
        k_prior, k_sim, k_fit = jax.random.split(
            jax.random.fold_in(jax.random.key(args.seed), r), 3
        )
        truth = prior(k_prior, d)
        attrs = np.asarray(truth["attributes"])[0]
        presses = feedback.sample_presses(
            k_sim,
            feedback.Attributes(*attrs.T),
            truth["kappa"][0],
            truth["delay_shape"][0],
            d.rank,
            d.t_start,
            5,
            0.0,
            mask=d.action_mask,
            duration=d.duration,
        )
        stats = feedback.latest_statistics(
            d.rank,
            d.t_start,
            presses.time,
            presses.value,
            5,
            action_mask=d.action_mask,
            press_mask=presses.mask,
        )
        extra = (
            ()
            if args.likelihood == "latest"
            else (
                feedback.prepare_attribution(
                    d.rank,
                    d.t_start,
                    presses.time,
                    presses.value,
                    action_mask=d.action_mask,
                    press_mask=presses.mask,
                    max_delay=max_delay,
                    band=band,
                ),
            )
        )
        mcmc.run(k_fit, d, stats, *extra)
        draws = np.asarray(mcmc.get_samples()["attributes"])[keep]
        out[r] = (draws < attrs[None]).sum(0)
        # every run leaves its compiled programs mapped in memory; after ≈ 45 runs LLVM could
        # not map more (vm.max_map_count) and the process died. The next run reloads them
        # from the persistent cache instead.
        jax.clear_caches()
        if (r + 1) % 10 == 0:
            print(
                f"replication {r + 1}/{args.replications}, {time.perf_counter() - start:.0f} s",
                flush=True,
            )
    return out, time.perf_counter() - start


def draw(ranks_, thin: int, bins: int, path: Path, likelihood: str) -> Path:
    """Rank histograms per attribute with the 99% band of uniform bin counts."""
    import numpy as np
    from scipy.stats import binom

    from teachermodel import plots
    from teachermodel.attributes import ATTRIBUTES

    plt = plots.pyplot()
    n = ranks_[..., 0].size
    lo, hi = binom.ppf([0.005, 0.995], n, 1 / bins)
    fig, axes = plt.subplots(1, 5, figsize=(15, 3))
    for k, (ax, name) in enumerate(zip(axes, ATTRIBUTES, strict=True)):
        ax.axhspan(lo, hi, color="0.85")
        ax.axhline(n / bins, color="0.5", lw=0.8)
        ax.hist(
            ranks_[..., k].ravel(),
            bins=np.linspace(0, thin + 1, bins + 1),
            color="tab:blue",
            edgecolor="white",
        )
        ax.set(title=name, xlabel=f"rank of the truth among {thin} draws")
    axes[0].set_ylabel("count")
    fig.suptitle(
        f"SBC of teacher_v2 ({likelihood}): {ranks_.shape[0]} replications × "
        f"{ranks_.shape[1]} people; grey: 99% band of uniform counts",
        fontsize=10,
    )
    fig.tight_layout()
    return plots.save_figure(fig, path)


def main(argv=None) -> None:
    import numpy as np
    from scipy.stats import chisquare

    from teachermodel.attributes import ATTRIBUTES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replications", type=int, default=100)
    parser.add_argument("--participants", type=int, default=8)
    parser.add_argument("--actions", type=int, default=40)
    parser.add_argument(
        "--spacing",
        type=float,
        default=None,
        help="seconds between actions (default: 30 for latest, 1.3 for attribution)",
    )
    parser.add_argument("--likelihood", default="latest", choices=["latest", "attribution"])
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--thin", type=int, default=99)
    parser.add_argument("--bins", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    if args.spacing is None:
        args.spacing = 30.0 if args.likelihood == "latest" else 1.3

    result, wall = ranks(args)
    suffix = "" if args.likelihood == "latest" else f"_{args.likelihood}"
    figure = draw(
        result, args.thin, args.bins, HERE / "figures" / f"sbc{suffix}.png", args.likelihood
    )
    edges = np.linspace(0, args.thin + 1, args.bins + 1)
    lines = [
        f"{args.replications} replications × {args.participants} people × {args.actions} "
        f"actions ({args.spacing:g} s apart, λ fixed at {STRAY_RATE:g}/s), "
        f"`{args.likelihood}`{' (the assignment sampler)' * (args.likelihood != 'latest')}, "
        f"{args.chains} × ({args.warmup} + {args.draws}), ranks among {args.thin} evenly "
        f"spaced draws; χ² test of uniform ranks over {args.bins} bins, pooled over people. "
        f"Wall time {wall:.0f} s. Figure: `{figure.relative_to(HERE)}`.\n",
        "| attribute | ranks | χ² | p |",
        "|---|---|---|---|",
    ]
    for k, name in enumerate(ATTRIBUTES):
        counts = np.histogram(result[..., k].ravel(), bins=edges)[0]
        test = chisquare(counts)
        lines.append(f"| {name} | {counts.sum()} | {test.statistic:.1f} | {test.pvalue:.3f} |")
    text = "\n".join(lines)
    if args.no_write:
        print(text)
    else:
        from report import write_section

        # a name that does not start with the other's (write_section matches prefixes)
        title = (
            "Simulation-based calibration"
            if args.likelihood == "latest"
            else "Calibration where delays reach the next action"
        )
        print(write_section(title, text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
